"""A lost worker is a failed run, not a failed study (issue 40, item 4): the local pool.

A pool worker killed outright (SIGKILL, as the OOM killer does) used to
break the :class:`~concurrent.futures.ProcessPoolExecutor` and end the
study with a ``BrokenProcessPool`` traceback, rc 1, the other worker's run
cut and no summary or report.  Now the run whose worker died is started
once more in a fresh pool, the runs the broken pool cut start again beside
it, and the study writes its products as usual; a run whose worker dies
every time ends ``failed: worker lost`` and the study still completes.
Through the runner hook (no LAMMPS): :class:`losing_runner.LosingRunner`
kills its own worker mid-run, a record begun and left ``running``; and, on
the real DEM (slow), a worker of the tiny study SIGKILLed from outside.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import vane_dem.study
from vane_dem import cli, storage
from vane_dem.study.running.execute import WORKER_LOST
from losing_runner import LosingRunner
from study_helpers import TINY, assert_same_one_packing_study, local_tiny_study, summary_differences
from synthetic_runner import DEMO_PLAIN_SET

# one replica at relative stresses: its ramp (one wave), then its hold and its modulated run side by side (the next)
BASE = [*DEMO_PLAIN_SET, "--set", "study.sigma0_fraction=[0.4]", "--set", "study.points=[[0.04, 100.0]]",
        "--set", "study.delta_fraction=true", "--set", "study.replicas=1", "--set", "study.sigma_D_probes=0",
        "--set", "study.threshold_sigma_max=40.0", "--workers", "2", "--quiet"]

PRODUCTS = ("summary.json", "report.md", "study.h5", "points.csv")

#: the run whose worker dies: the modulated run, which shares its wave with the hold
VICTIM = "r00/runs/mod_"
#: the hold, going when the victim's worker dies (it waits for the victim's first attempt)
BESIDE = "r00/runs/creep_"


@pytest.fixture
def with_runner(monkeypatch):
    """``vane-dem study`` with a given runner instead of LAMMPS: call the fixture with the runner."""
    real = vane_dem.study.run_study
    chosen = {}

    def run_study(*args, **kwargs):
        return real(*args, runner=chosen["runner"], **kwargs)

    monkeypatch.setattr(vane_dem.study, "run_study", run_study)
    return lambda runner: chosen.update(runner=runner)


def _study(capsys, out):
    rc = cli.main(["study", "demo", "--out", str(out), *BASE])
    cap = capsys.readouterr()
    return rc, [ln for ln in cap.err.splitlines() if ln.strip()]


def _victim_key(summary):
    (key,) = [k for k in summary["runs"] if k.startswith("r00/mod_")]
    return key


def test_a_worker_killed_mid_run_is_retried_and_the_study_completes(with_runner, no_lammps, capsys, tmp_path):
    # the reference: the same runner, no worker lost
    with_runner(LosingRunner(pause=1.0))
    rc, err = _study(capsys, tmp_path / "reference")
    assert rc == 0 and err == [], err
    with_runner(LosingRunner(lose=VICTIM, times=1, marks=str(tmp_path / "marks"), pause=1.0, beside=BESIDE))
    out = tmp_path / "study"
    rc, err = _study(capsys, out)
    assert rc == 0, err
    assert all((out / f).is_file() for f in PRODUCTS)
    summary = json.loads((out / "summary.json").read_text())
    key = _victim_key(summary)
    # the retry said, in one line naming the run; the broken pool cut the other worker's run, started again too
    assert len(err) == 1, err
    assert err[0].startswith(f"vane-dem study: {key}: worker lost") and "running it again (1 of 1)" in err[0], err
    assert "in a fresh pool, with the 1 other run the broken pool held" in err[0], err
    assert len(list((tmp_path / "marks").glob("attempt.*"))) == 2  # killed once, run once
    assert all(v["ok"] and v["error"] is None for v in summary["runs"].values()), summary["runs"]
    for k in summary["runs"]:
        rep, name = k.split("/")
        assert storage.read_record(out / "replicas" / rep / "runs" / f"{name}.h5").status.startswith("complete"), k
    # the retried study is the study that lost no worker
    assert summary_differences(json.loads((tmp_path / "reference" / "summary.json").read_text()), summary) == []
    assert not no_lammps


def test_a_run_whose_worker_always_dies_fails_and_the_study_still_writes(with_runner, no_lammps, capsys, tmp_path):
    with_runner(LosingRunner(lose=VICTIM, times=99, marks=str(tmp_path / "marks"), pause=1.0, beside=BESIDE))
    out = tmp_path / "study"
    rc, err = _study(capsys, out)
    assert rc == 1, err  # a run failed, as any failed run makes it
    assert all((out / f).is_file() for f in PRODUCTS)
    summary = json.loads((out / "summary.json").read_text())
    key = _victim_key(summary)
    assert summary["runs"][key] == {**summary["runs"][key], "ok": False, "error": WORKER_LOST}
    assert WORKER_LOST == "failed: worker lost"
    assert all(v["ok"] for k, v in summary["runs"].items() if k != key), summary["runs"]
    assert len(list((tmp_path / "marks").glob("attempt.*"))) == 2  # started twice, never again
    # said once when it ran again and once when it was given up; then the CLI's line on the failed run
    lost = [ln for ln in err if WORKER_LOST in ln]
    assert len(lost) == 1 and lost[0].startswith(f"vane-dem study: {key}: {WORKER_LOST} (its worker process died 2 "
                                                  f"times"), err
    assert "the study goes on without it" in lost[0]
    assert sum("running it again" in ln for ln in err) == 1, err
    assert err[-1].startswith("vane-dem study: runs failed:") and key in err[-1], err
    # the replica's own summary and report say the run failed, and why
    rep = json.loads((out / "replicas" / "r00" / "summary.json").read_text())
    assert rep["runs"][key.split("/")[1]]["error"] == WORKER_LOST
    assert not no_lammps


def _pool_workers(parent: int) -> list[int]:
    """The pids of ``parent``'s spawned pool workers (its children running ``spawn_main``, not the resource tracker)."""
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            cmd = (stat.parent / "cmdline").read_bytes()
        except (OSError, IndexError, ValueError):
            continue  # gone meanwhile
        if ppid == parent and b"spawn_main" in cmd:
            pids.append(int(stat.parent.name))
    return pids


def _running(run_dir: Path) -> list[str]:
    names = []
    for p in run_dir.glob("*.h5"):
        try:
            if storage.read_record(p).status == "running":
                names.append(p.stem)
        except (OSError, ValueError, KeyError):
            pass  # still being created
    return names


@pytest.mark.lammps
@pytest.mark.slow
def test_a_lammps_worker_killed_mid_run_resumes_to_the_local_study(tmp_path, tmp_path_factory):
    # the real DEM on the local pool: one of two workers SIGKILLed under its run; the run and the one the broken
    # pool cut resume from their records in a fresh pool, and the study is the one that lost nothing
    local = local_tiny_study(tmp_path_factory)
    out = tmp_path / "study"
    cmd = [sys.executable, "-c", "import sys; from vane_dem.cli import main; sys.exit(main())",
           "study", "tiny", "--out", str(out), "--workers", "2", "--quiet", *TINY]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 240
        workers = []
        while time.monotonic() < deadline and proc.poll() is None:
            workers = _pool_workers(proc.pid)
            if len(workers) == 2 and _running(out / "replicas" / "r00" / "runs"):
                break
            time.sleep(0.1)
        assert proc.poll() is None and len(workers) == 2, "the study ended before its runs were under way"
        os.kill(workers[0], signal.SIGKILL)
        _, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    err = err.decode()
    assert proc.returncode == 0, err
    # one line on the lost worker; beside it only the record lock's own word on taking over the dead worker's lock
    lines = [ln for ln in err.splitlines() if ln.strip() and "taking over the lock left by pid" not in ln]
    assert len(lines) == 1 and ": worker lost" in lines[0] and "running it again (1 of 1) in a fresh pool" in lines[0], err
    assert all((out / f).is_file() for f in PRODUCTS)
    assert_same_one_packing_study(local, out)
