"""SIGTERM and SIGHUP end a run as Ctrl-C does: ``failed: interrupted``, flushed, resumable, one line on stderr.

``timeout`` and batch schedulers send SIGTERM; a closed terminal SIGHUP.  A
run so ended was left ``running`` with no message and exit 143.
"""

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from vane_dem import dem, scene, storage

EXE = os.path.join(os.path.dirname(sys.executable), "vane-dem")
OVER = {"protocol.sigma0": 10.0, "protocol.t_w": 0.03, "numerics.checkpoint_interval": 0.002}
ARGS = ["--quiet"] + [a for k, v in OVER.items() for a in ("--set", f"{k}={v!r}")]


def _signal_after(cmd, out, n, sig, timeout=90.0):
    """Run ``cmd``, send ``sig`` once ``out`` holds >= n samples; (exit code, stderr)."""
    child = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + timeout
    try:
        while time.time() < deadline and child.poll() is None:
            time.sleep(0.05)
            try:
                if len(storage.read_record(out)) >= n:
                    break
            except (OSError, ValueError, KeyError):
                pass
        child.send_signal(sig)
        return child.wait(timeout=60), child.stderr.read()
    finally:
        if child.poll() is None:
            child.kill()


@pytest.mark.lammps
@pytest.mark.parametrize("sig,code", [(signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_a_signalled_run_ends_failed_interrupted_and_resumes(tmp_path, sig, code):
    out = tmp_path / "run.h5"
    rc, err = _signal_after([EXE, "run", "tiny", "--out", str(out), *ARGS], out, 10, sig)
    assert rc == code
    lines = [ln for ln in err.splitlines() if ln.startswith("vane-dem")]
    assert lines == [f"vane-dem: interrupted by {signal.Signals(sig).name}; what was recorded so far is on disk "
                     f"(--resume continues a run)"]
    rec = storage.read_record(out)
    assert rec.status == "failed: interrupted" and len(rec) >= 10 and rec.finished
    assert not storage.lock_path(out).exists()
    if sig == signal.SIGTERM:  # resumable, to the uninterrupted series bit for bit
        assert subprocess.run([EXE, "run", "tiny", "--out", str(out), "--resume", *ARGS]).returncode == 0
        ref = storage.read_record(dem.run(scene.load_scene("tiny", OVER), tmp_path / "ref.h5"))
        rec = storage.read_record(out)
        assert rec.status == "complete"
        for k in ref.timeseries:
            if k != "wall_time":
                np.testing.assert_array_equal(rec[k], ref[k], err_msg=k)


STUDY = textwrap.dedent("""
    import sys
    from vane_dem import signals, study
    from slow_runner import SlowRunner
    from synthetic_runner import DEMO_PLAIN
    signals.install()
    sc, spec = study.load_study("demo", {**DEMO_PLAIN, "study.sigma0": [4.0], "study.points": [[0.5, 100.0]],
                                         "study.delta_fraction": False})
    try:
        study.run_study(sc, spec, sys.argv[1], runner=SlowRunner(), workers=2, progress=False)
    except KeyboardInterrupt as exc:
        sys.exit(exc.exit_code)
""")


def test_a_signalled_study_passes_the_signal_to_its_workers(tmp_path):
    out = tmp_path / "study"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([os.path.dirname(__file__), os.environ.get("PYTHONPATH", "")])}
    child = subprocess.Popen([sys.executable, "-c", STUDY, str(out)], env=env, stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)
    runs = out / "replicas" / "r00" / "runs"
    deadline = time.time() + 120

    def busy():
        n = 0
        for p in runs.glob("*.h5") if runs.is_dir() else []:
            try:
                n += len(storage.read_record(p)) >= 5
            except (OSError, ValueError, KeyError):
                pass
        return n

    while busy() < 2 and time.time() < deadline and child.poll() is None:
        time.sleep(0.1)
    child.send_signal(signal.SIGTERM)
    assert child.wait(timeout=60) == 143, child.stderr.read()
    statuses = [storage.read_record(p).status for p in runs.glob("*.h5")]
    assert statuses.count("failed: interrupted") == 2, statuses  # both workers' runs ended as Ctrl-C ends them
    assert "running" not in statuses
