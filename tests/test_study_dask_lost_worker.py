"""A study on a cluster of separate processes loses a worker mid-run and completes, equal to the local pool's.

The cluster is what a user starts by hand (docs/study.md, "Running a study
on a cluster of separate workers"): ``dask scheduler`` and two
``dask worker`` processes, each its own process group, on the loopback
address only.  The scheduler runs with ``distributed.scheduler.allowed-failures
= 0``, so the first worker that dies under a task makes it ``KilledWorker``
at once (by default Dask moves it to another worker up to 3 times first):
the study must take that for a lost worker and run the run again, which
resumes its record from the checkpoint the dead worker left.  One LAMMPS
rank is deterministic, so the study is then the local pool's study of the
same scene, record for record (wall times aside).
"""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from vane_dem import storage
from study_helpers import TINY, assert_same_one_packing_study, local_tiny_study

pytestmark = [pytest.mark.lammps, pytest.mark.slow]

#: seconds a process of the cluster gets to end after SIGTERM before its group is killed
GRACE = 10.0


def _spawn(args, log, **env):
    """A command in a process group of its own (so that it and its children end together), output to ``log``."""
    with open(log, "ab") as f:
        return subprocess.Popen(args, stdout=f, stderr=subprocess.STDOUT, start_new_session=True,
                                env={**os.environ, **env})


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # a process of that group exists, not ours to signal
        return True
    return True


def _stop(procs) -> list[int]:
    """End each process group (SIGTERM, then SIGKILL after :data:`GRACE` s); the groups still alive after (none)."""
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    deadline = time.monotonic() + GRACE
    for p in procs:
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            pass
    for p in procs:
        if _group_alive(p.pid):  # the leader, or a child left behind (a nanny's worker shares its group)
            os.killpg(p.pid, signal.SIGKILL)
        if p.poll() is None:
            p.wait(timeout=10)
    end = time.monotonic() + 5.0
    while time.monotonic() < end and any(_group_alive(p.pid) for p in procs):
        time.sleep(0.1)
    return [p.pid for p in procs if _group_alive(p.pid)]


def _wait_for(what, predicate, timeout, procs=()):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        dead = [p.args for p in procs if p.poll() is not None]
        assert not dead, f"ended while waiting for {what}: {dead}"
        time.sleep(0.1)
    raise AssertionError(f"no {what} within {timeout:g} s")


def _running_record(out, key):
    """The record path of the study task ``key`` if that record exists and is still running, else None."""
    # keys are vane-dem-<replica>-<run name>-<pid>-<ns> (execute._dask)
    rep, rest = key[len("vane-dem-"):].split("-", 1)
    name = rest.rsplit("-", 2)[0]
    path = out / "replicas" / rep / "runs" / f"{name}.h5"
    try:
        return path if storage.read_record(path).status == "running" else None
    except (OSError, ValueError, KeyError):
        return None


def test_separate_process_cluster_loses_a_worker_and_equals_the_local_study(tmp_path, tmp_path_factory):
    distributed = pytest.importorskip("distributed")
    local = local_tiny_study(tmp_path_factory)  # first, so that it does not share the cores with the cluster
    file, logs = tmp_path / "scheduler.json", tmp_path / "logs"
    logs.mkdir()
    dask = [sys.executable, "-m", "dask"]
    procs = []
    try:
        procs.append(_spawn([*dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                             "--scheduler-file", str(file)], logs / "scheduler.log",
                            DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES="0"))
        _wait_for("scheduler file", lambda: file.is_file() and file.stat().st_size > 0, 60, procs)
        address = json.loads(file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:"), address
        for i in range(2):
            procs.append(_spawn([*dask, "worker", "--nthreads", "1", "--nworkers", "1", "--host", "127.0.0.1",
                                 "--no-dashboard", "--name", f"w{i}", "--scheduler-file", str(file)],
                                logs / f"worker{i}.log"))
        with distributed.Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
            out = tmp_path / "study"
            study = _spawn([sys.executable, "-c", "import sys; from vane_dem.cli import main; sys.exit(main())",
                            "study", "tiny", "--out", str(out), "--scheduler", address, "--quiet", *TINY],
                           logs / "study.log")
            procs.append(study)

            def running():  # a worker with a run under way, its record begun
                # a lambda: pickled by value, the workers cannot import this module
                for addr, keys in client.run(lambda dask_worker: [ts.key for ts in dask_worker.state.executing]).items():
                    for k in keys:
                        if str(k).startswith("vane-dem-") and _running_record(out, str(k)):
                            return addr, str(k)
                return None

            addr, key = _wait_for("run under way", running, 240, procs[:1] + [study])
            pid = client.run(os.getpid, workers=[addr])[addr]
            os.kill(pid, signal.SIGKILL)  # the worker process itself, as the OOM killer would (its nanny starts another)
            killed = key[len("vane-dem-"):].rsplit("-", 2)[0].replace("-", "/", 1)
            assert study.wait(timeout=300) == 0, (logs / "study.log").read_text()
        err = (logs / "study.log").read_text()
        # the study said it lost the worker under that run and ran it again
        assert f"vane-dem study: {killed}: worker lost" in err and "running it again (1 of 1)" in err, err
        assert "Traceback" not in err, err
    finally:
        left = _stop(procs)
    assert left == [], f"process groups left behind: {left}"
    assert_same_one_packing_study(local, out)
