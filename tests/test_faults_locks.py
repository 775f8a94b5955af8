"""One writer per record and per study folder: a second is refused in one line naming the first; stale locks heal.

Two ``vane-dem run --overwrite --out X.h5`` 5 s apart both exited 0 and left
the second run's metadata over the first run's samples, marked complete;
two studies into one folder mixed their runs (G = 234 Pa where the study
alone gives 13,157 Pa).
"""

import os
import signal
import subprocess
import sys
import time

import pytest

from vane_dem import cli, storage, study
from vane_dem.errors import LockedError

HOLD = """
import sys, time
from vane_dem import storage
with storage.writer_lock(sys.argv[1]):
    print("held", flush=True)
    time.sleep(120)
"""


@pytest.fixture
def holder():
    """Start a process that holds the writer lock of a path; yields a function that starts it; killed at the end."""
    procs = []

    def start(target):
        p = subprocess.Popen([sys.executable, "-c", HOLD, str(target)], stdout=subprocess.PIPE, text=True)
        assert p.stdout.readline().strip() == "held"
        procs.append(p)
        return p

    yield start
    for p in procs:
        if p.poll() is None:
            p.kill()
            p.wait()


def test_a_second_run_into_a_record_being_written_is_refused(tmp_path, holder, capsys, no_lammps):
    out = tmp_path / "X.h5"
    p = holder(out)
    assert cli.main(["run", "tiny", "--out", str(out), "--overwrite", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and f"pid {p.pid}" in err and "X.h5" in err
    assert not out.exists()  # nothing written, LAMMPS never started (no_lammps)


def test_a_second_study_into_one_folder_is_refused(tmp_path, holder, capsys):
    from synthetic_runner import DEMO_PLAIN, SyntheticRunner

    out = tmp_path / "study"
    out.mkdir()
    p = holder(out)
    sc, spec = study.load_study("demo", {**DEMO_PLAIN, "study.sigma0": [4.0], "study.points": [[0.5, 100.0]],
                                         "study.delta_fraction": False})
    with pytest.raises(LockedError, match=f"pid {p.pid}"):
        study.run_study(sc, spec, out, runner=SyntheticRunner(), workers=1, progress=False)
    assert sorted(x.name for x in out.iterdir()) == [".vane-dem.lock"]  # nothing of the study was written
    assert cli.main(["study", "demo", "--out", str(out)]) == 2
    assert f"pid {p.pid}" in capsys.readouterr().err


def test_a_lock_left_by_a_killed_writer_is_taken_over(tmp_path, holder, capsys):
    out = tmp_path / "X.h5"
    p = holder(out)
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert storage.lock_path(out).exists()  # the file stays; the OS lock went with the process
    with storage.writer_lock(out):
        err = capsys.readouterr().err
        assert "taking over the lock" in err and f"pid {p.pid}" in err
        assert f'"pid": {os.getpid()}' in storage.lock_path(out).read_text()
    assert not storage.lock_path(out).exists()


def test_a_lock_is_released_at_the_end_and_on_failure(tmp_path):
    out = tmp_path / "X.h5"
    with pytest.raises(RuntimeError):
        with storage.writer_lock(out):
            raise RuntimeError("the run failed")
    with storage.writer_lock(out):  # free again at once
        with pytest.raises(LockedError):
            with storage.writer_lock(out):  # and held while in the block, also against this process
                pass
    assert not storage.lock_path(out).exists()


def test_two_runs_racing_for_one_record_one_wins(tmp_path):
    """Started together, one run writes the record and the other is refused: never both, never a mix."""
    exe = os.path.join(os.path.dirname(sys.executable), "vane-dem")
    out = tmp_path / "X.h5"
    cmd = [exe, "run", "tiny", "--out", str(out), "--overwrite", "--quiet", "--set", "protocol.t_w=1.0"]
    procs = [subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    deadline = time.time() + 120
    while all(p.poll() is None for p in procs) and time.time() < deadline:
        time.sleep(0.1)
    loser = next(p for p in procs if p.poll() is not None)
    winner = next(p for p in procs if p is not loser)
    assert loser.returncode == 2 and "is being written by pid" in loser.stderr.read()
    while not out.exists() and time.time() < deadline:
        time.sleep(0.1)
    time.sleep(0.5)
    winner.send_signal(signal.SIGTERM)  # the winner's record is its own, whole
    assert winner.wait(timeout=60) == 143
    assert storage.read_record(out).status == "failed: interrupted"
