"""A study killed by a signal it cannot handle takes its local worker processes with it (no LAMMPS needed)."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

# a study whose runs each take a minute (the synthetic runner, slowed): the workers are busy when the study dies
SCRIPT = """
import sys, time
from dataclasses import dataclass
from synthetic_runner import SyntheticRunner
from vane_dem import study

@dataclass(frozen=True)
class Slow(SyntheticRunner):
    def run(self, scene, out_path, packing):
        time.sleep(60)
        super().run(scene, out_path, packing)

if __name__ == "__main__":
    sc, spec = study.load_study("tiny", {"study.sigma0": [2.0], "study.points": [[0.2, 400.0]], "study.t_w": 0.005,
                                         "study.modulation_time": 0.03, "study.threshold_sigma_max": 40.0})
    study.run_study(sc, spec, sys.argv[1], runner=Slow(), workers=2, progress=False, figure_formats=())
"""


def _children(pid: int) -> list[int]:
    """Live processes whose parent is ``pid`` and that run a spawned multiprocessing worker."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            cmd = (d / "cmdline").read_bytes().decode(errors="replace")
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[1]) == pid and fields[0] != "Z" and "spawn_main" in cmd:
            out.append(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        return (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_workers_end_with_a_killed_study(tmp_path):
    script = tmp_path / "slow_study.py"
    script.write_text(SCRIPT)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE), *filter(None, [os.environ.get("PYTHONPATH")])])}
    proc = subprocess.Popen([sys.executable, str(script), str(tmp_path / "study")], stderr=subprocess.PIPE, env=env)
    deadline = time.monotonic() + 60
    workers = []
    while time.monotonic() < deadline and proc.poll() is None:
        workers = _children(proc.pid)
        if len(workers) == 2:
            break
        time.sleep(0.2)
    assert proc.poll() is None and len(workers) == 2, proc.stderr.read().decode() if proc.poll() is not None else workers
    time.sleep(3)  # both are inside a run now (imports done, sleeping in the runner)
    os.kill(proc.pid, signal.SIGKILL)  # the study only: its workers are left orphaned
    proc.wait()
    t0 = time.monotonic()
    while time.monotonic() - t0 < 10 and any(_alive(w) for w in workers):
        time.sleep(0.1)
    still = [w for w in workers if _alive(w)]
    for w in still:  # do not leave them to the next test
        os.kill(w, signal.SIGKILL)
    assert not still, "worker processes outlived their study by 10 s"
    assert not list((tmp_path / "study").rglob("mod_*.h5"))  # they stopped before writing a record
