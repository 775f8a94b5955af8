"""A 2-rank run killed with SIGKILL and resumed under 2 ranks gives the uninterrupted 2-rank series bit for bit.

Under MPI, ``write_restart``'s own init used to move atoms between ranks
after the last neighbour list was built, and fix neigh/history then filed the
contact history of the wrong pairs, in the restart file and in the running
instance alike (a 2-rank run left the serial one by 2e-3 one sample after a
checkpoint).  A checkpoint now sets the system up (``run 0``) and writes
``noinit`` (:func:`vane_dem.dem.checkpoint.write_checkpoint`): each rank's
chunk of the file is its atoms in the order a resumed run reads them back,
so a resume continues bit for bit.  Measured (analysis/mpi_resume): 5 of 5
SIGKILL-resumes under 2 ranks bit for bit, every series, every sample.
"""

import os
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from vane_dem import dem, scene, storage

pytestmark = [pytest.mark.lammps, pytest.mark.slow]

# a flowing packing (chaotic: a perturbation at a checkpoint would grow), a checkpoint every 4 samples
OVER = {"protocol.sigma0": 10.0, "protocol.t_w": 0.03, "numerics.checkpoint_interval": 0.002}
BIN = os.path.dirname(sys.executable)


def _command(out, *, resume=False):
    sets = [a for k, v in OVER.items() for a in ("--set", f"{k}={v!r}")]
    return [os.path.join(BIN, "mpiexec"), "-n", "2", os.path.join(BIN, "vane-dem"), "run", "tiny", "--out", str(out),
            "--quiet", *(["--resume"] if resume else []), *sets]


def _samples(out):
    try:
        return len(storage.read_record(out))
    except (OSError, KeyError, ValueError):
        return 0


def _kill_job_after(out, n_kill, timeout=300.0):
    """Start the 2-rank run in a session of its own; SIGKILL the whole job (launcher and ranks) at >= n_kill samples."""
    child = subprocess.Popen(_command(out), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             start_new_session=True)
    n = 0
    try:
        deadline = time.time() + timeout
        while time.time() < deadline and child.poll() is None:
            time.sleep(0.05)
            n = _samples(out)
            if n >= n_kill:
                break
        os.killpg(child.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    finally:
        child.wait(timeout=30)
    return n


def test_sigkill_and_resume_under_two_ranks_is_bit_for_bit(tmp_path):
    dem.prepare(scene.load_scene("tiny"))
    ref_path = tmp_path / "ref.h5"
    subprocess.run(_command(ref_path), check=True)
    ref = storage.read_record(ref_path)
    assert ref.status == "complete" and ref.meta["provenance"]["mpi_ranks"] == 2
    assert ref["gamma"][-1] > 1e-2  # the vane moved: equality is not trivial

    out = tmp_path / "killed.h5"
    n_kill = random.Random(5).randrange(6, len(ref) - 10)
    assert _kill_job_after(out, n_kill) >= n_kill, "the run never got there"
    rec = storage.read_record(out)
    assert rec.status == "running"
    state = dem.read_checkpoint(out)
    assert state is not None and 0 < state["n_samples"] <= len(rec)

    subprocess.run(_command(out, resume=True), check=True)
    res = storage.read_record(out)
    assert res.status == "complete" and len(res) == len(ref)
    assert res.meta["resumes"][-1]["from_sample"] == state["n_samples"]
    for k in ref.timeseries:
        if k != "wall_time":
            np.testing.assert_array_equal(res[k], ref[k], err_msg=k)
