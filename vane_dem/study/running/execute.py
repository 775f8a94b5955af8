"""Run what is not already complete: on local worker processes or on a Dask cluster.

Every run is its own process (LAMMPS and MPI are initialised per process):
a :class:`concurrent.futures.ProcessPoolExecutor` of *spawned* processes, one
task each, or, with ``scheduler``, ``dask.distributed.Client(address)``; the
Dask workers must see the same filesystem (output folder and packing cache
``$VANE_DEM_CACHE``).  Both paths call the same worker body,
:func:`run_one`, with the study's runner.

A record is reused when it is complete and of exactly the scene asked for
(:func:`vane_dem.scene.differences`), so an interrupted study resumes.

A worker that dies under its run (SIGKILL, the OOM killer, a Dask worker
whose machine is gone) loses that run, not the study: the run is started
once more (:data:`WORKER_LOST_RETRIES`; on the local pool in a fresh pool,
the runs the broken pool cut started again beside it from their
checkpoints), and a run whose worker is lost again ends
:data:`WORKER_LOST`, said in one line on stderr, while the study goes on.
On Dask the scheduler itself moves a dead worker's tasks to another worker
up to ``distributed.scheduler.allowed-failures`` times and raises
``KilledWorker`` past that: the study takes ``KilledWorker`` for a lost
worker too.

:func:`check_scheduler` refuses, in a few seconds, a scheduler address that
dask.distributed cannot parse or where no scheduler answers: callers run it
before the packing is prepared, so a typo costs no LAMMPS time.
"""

from __future__ import annotations

import asyncio
import os
import socket
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import get_context
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ... import scene as scene_mod
from ... import signals, storage
from ... import status
from ...errors import DamagedFileError, InputError, NewerLayoutError
from ...progress import progress as progress_bar
from ..specify.plan import RunSpec
from ..per_replica.results import RunInfo
from .runner import Runner, costly_prepare, forks, fresh_process, stops_early


#: seconds :func:`check_scheduler` waits for a scheduler to answer
SCHEDULER_TIMEOUT = 5.0

#: schemes whose location is HOST:PORT, which a plain socket can try first
_HOST_PORT_SCHEMES = ("tcp", "tls", "ws", "wss")

#: the error (:attr:`RunInfo.error`) of a run whose worker process died under it every time it was started
WORKER_LOST = status.FAILED_PREFIX + status.WORKER_LOST

#: how many times a run whose worker was lost is started again
WORKER_LOST_RETRIES = 1


def check_scheduler(address: str, *, timeout: float = SCHEDULER_TIMEOUT) -> str:
    """Refuse a Dask scheduler address that cannot be used, before any work starts.

    The address is parsed as dask.distributed parses it (``tcp://HOST:PORT``,
    ``tls://``, ``ws://``, ``wss://``, ``inproc://``, ``ucx://``; no scheme
    means tcp), then a scheduler must answer an ``identity`` request there
    within ``timeout``.

    Parameters
    ----------
    address : str
        The scheduler address (``--scheduler``).
    timeout : float
        Seconds to wait for the scheduler, > 0.

    Returns
    -------
    str
        The address with its scheme (``tcp://`` added where there was none).

    Raises
    ------
    InputError
        dask.distributed is not installed, the address does not parse, its
        scheme is unknown, or no scheduler answers there in time.
    """
    try:
        from distributed.comm import parse_address, registry
    except ImportError:
        raise InputError("--scheduler", address, "needs dask.distributed, which is not installed: "
                                                 "pip install 'vane_dem[dask]'") from None
    if not isinstance(address, str) or not address.strip():
        raise InputError("--scheduler", address, "must be a Dask scheduler address such as tcp://HOST:8786")
    try:
        scheme, loc = parse_address(address.strip())
        registry.get_backend(scheme)
    except ValueError:
        known = ", ".join(f"{k}://" for k in sorted(registry.backends))
        raise InputError("--scheduler", address, f"unknown address scheme; dask.distributed accepts {known} "
                                                 f"(e.g. tcp://HOST:8786)") from None
    full = f"{scheme}://{loc}"
    if scheme in _HOST_PORT_SCHEMES:
        _check_reachable(address, loc, timeout)
    # in a thread of its own: asyncio.run cannot nest in a caller's running loop (Jupyter)
    with ThreadPoolExecutor(max_workers=1) as pool:
        problem = pool.submit(asyncio.run, _identity_problem(full, timeout)).result()
    if problem:
        raise InputError("--scheduler", address, problem)
    return full


def _check_reachable(address: str, loc: str, timeout: float) -> None:
    """A plain TCP connection first: a closed port or an unknown host is refused at once, not after the timeout."""
    from distributed.comm.addressing import parse_host_port

    try:
        host, port = parse_host_port(loc)
    except ValueError as exc:
        raise InputError("--scheduler", address, f"must be SCHEME://HOST:PORT, e.g. tcp://127.0.0.1:8786 ({exc})") from None
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except socket.gaierror:
        raise InputError("--scheduler", address, f"host {host!r} not found; give the scheduler's host name or IP") from None
    except (TimeoutError, socket.timeout):
        raise InputError("--scheduler", address, f"no answer within {timeout:g} s (firewall, or the wrong host?); "
                                                 f"check the address the scheduler printed") from None
    except OSError as exc:
        raise InputError("--scheduler", address, f"nothing accepts connections there ({exc.strerror or exc}); "
                                                 f"start the scheduler (dask scheduler) or check the address") from None


async def _identity_problem(address: str, timeout: float) -> str | None:
    """None if a Dask scheduler answers ``identity`` at ``address`` within ``timeout``, else what went wrong."""
    from distributed.comm import connect
    from distributed.core import send_recv
    from distributed.security import Security

    try:
        # our own deadline too: a listener that accepts and never speaks outlasts connect()'s timeout
        comm = await asyncio.wait_for(connect(address, timeout=timeout, **Security().get_connection_args("client")),
                                      timeout)
    except asyncio.TimeoutError:
        return f"no Dask scheduler answered within {timeout:g} s (is something else listening there?)"
    except (OSError, ValueError, TypeError) as exc:  # dask wraps refusals and timeouts in OSError
        return f"no Dask scheduler could be reached there ({' '.join(str(exc).split())})"
    try:
        reply = await asyncio.wait_for(send_recv(comm, op="identity"), timeout)
    except Exception as exc:  # noqa: BLE001 - whatever the peer does, it is not a scheduler
        return f"answers, but not as a Dask scheduler ({type(exc).__name__}: {' '.join(str(exc).split())})"
    finally:
        comm.abort()
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        kind = reply.get("type") if isinstance(reply, dict) else type(reply).__name__
        return f"answers as a {kind}, not a Dask scheduler; give the scheduler's address"
    return None


def record_path(run_dir: Path, run: RunSpec) -> Path:
    """Where ``run``'s record lives."""
    return run_dir / f"{run.name}.h5"


def reusable(path: Path, sc: scene_mod.Scene, packing: Any = None) -> bool:
    """True if ``path`` holds a complete record of exactly this scene, run on this scene's packing.

    ``packing`` (the cache entry the run would start from, a
    :class:`vane_dem.dem.Packing`): the record must have run on its very
    grains (the SHA-256 of its data file), not only on its recipe.  A record
    of other grains, or a damaged one (a failed checksum), is not reused: it
    is said in one line on stderr and run again, so that a replica never
    mixes packings nor keeps a damaged record.

    Raises
    ------
    NewerLayoutError
        A newer vane_dem wrote the record: the study refuses (exit 2) rather than overwrite it.
    """
    if not path.is_file():
        return False
    try:
        rec = storage.read_record(path)
    except NewerLayoutError:
        raise
    except DamagedFileError as exc:
        _say(f"{exc}: it is run again")
        return False
    except (OSError, ValueError, KeyError):
        return False
    if not rec.outcome.complete or scene_mod.differences(sc, rec.meta.get("scene") or {}):
        return False
    other = scene_mod.packing_mismatch(rec.meta, getattr(packing, "stats", None))
    if other is not None:
        _say(f"{path} {other}: it is run again")
    return other is None and scene_mod.same_packing(sc, rec.meta)


def _say(line: str) -> None:
    """One line on stderr, as the study's other messages."""
    sys.stderr.write(f"vane-dem study: {line}\n")


def run_one(runner: Runner, sc: scene_mod.Scene, out: str, packing: Any, stop: Any = None,
            start: Any = None) -> RunInfo:
    """Worker body: one run in this process.

    ``stop``: its stop rule, where the runner takes one; ``start``: its
    :class:`Start` (a fork and a branch sample), where the runner forks.
    Never raises but :class:`KeyboardInterrupt` (Ctrl-C, or a termination
    signal: :mod:`vane_dem.signals`): a failure is the returned error.
    """
    t0 = time.perf_counter()
    kw: dict[str, Any] = {}
    if stop is not None and stops_early(runner):
        kw["stop"] = stop
    if start is not None and forks(runner):
        kw.update(fork=start.fork, branch_at=start.branch_at)
    try:
        runner.run(sc, out, packing, **kw)
        return RunInfo(False, True, time.perf_counter() - t0, None)
    except Exception as exc:  # the record says "failed: ..." and the study goes on
        return RunInfo(False, False, time.perf_counter() - t0, f"{type(exc).__name__}: {exc}", status.outcome_of(exc))


#: what :func:`pool_run` tells the study of a run that a signal ended (the worker then exits)
_INTERRUPTED = "interrupted"
#: what the study reads for a run no worker told of
_NOT_STARTED = "not started"


def pool_run(key: str, runner: Runner, sc: scene_mod.Scene, out: str, packing: Any, stop: Any = None,
             start: Any = None) -> RunInfo:
    """Worker body of :func:`local_pool`: :func:`run_one`, told to the study as it starts and as it ends.

    Each run puts ``(key, None)`` on the pool's event queue
    (:func:`exit_with_parent`) before it starts and ``(key, RunInfo)`` when
    it ends, or ``(key, "interrupted")`` when a signal ends it (this worker
    then exits, taking no further run).  A worker killed outright (SIGKILL,
    the OOM killer) says nothing more, and that is how the study tells the
    run that lost its worker from the runs that the broken pool cut: a
    :class:`~concurrent.futures.process.BrokenProcessPool` fails every
    pending future alike, and SIGTERMs the other workers.
    """
    tell = _EVENTS[0].put if _EVENTS else (lambda event: None)
    tell((key, None))
    try:
        res = run_one(runner, sc, out, packing, stop, start)
    except KeyboardInterrupt as exc:  # the study is ending, or the broken pool ends us: take no further run
        tell((key, _INTERRUPTED))
        os._exit(exc.exit_code if isinstance(exc, signals.Interrupted) else 130)
    tell((key, res))
    return res


@dataclass(frozen=True)
class Start:
    """Where a job's run may start, and what it keeps for others (``[study] fork``, :mod:`vane_dem.dem.fork`).

    ``fork``: a :class:`vane_dem.dem.Fork` (a modulated run from its hold),
    or None; ``branch_at``: keep the state after this sample for other runs
    (a hold; 0: none).
    """

    fork: Any = None
    branch_at: int = 0


@dataclass(frozen=True)
class Job:
    """One run to do: its key (``<replica folder>/<name>`` or the name), plan entry, record path, packing, stop rule.

    ``start``: where it may start (:class:`Start`), or None: from t = 0.
    """

    key: str
    run: RunSpec
    path: Path
    packing: Any
    stop: Any = None
    start: Start | None = None


def _say_lost(line: str) -> None:
    """One line on stderr about a lost worker, with or without progress output: it changes what the study ran."""
    sys.stderr.write(f"vane-dem study: {line}\n")


def _lost(job: Job, losses: dict[str, int], wall_s: float, done: Callable, *, pool: bool = False,
          others: int = 0) -> bool:
    """Count one lost worker against ``job``: True if it runs again, else its run is done as :data:`WORKER_LOST`.

    ``pool``: on the local pool, where ``others`` runs that the broken pool
    held (cut, or not yet started) go to the fresh pool with it.
    """
    losses[job.key] = losses.get(job.key, 0) + 1
    if losses[job.key] > WORKER_LOST_RETRIES:
        _say_lost(f"{job.key}: {WORKER_LOST} (its worker process died {losses[job.key]} times: killed, e.g. "
                  f"SIGKILL or out of memory); the study goes on without it")
        done(job.key, RunInfo(False, False, wall_s, WORKER_LOST, status.Outcome.WORKER_LOST))
        return False
    held = (f" in a fresh pool, with the {others} other run{'s' * (others != 1)} the broken pool held (a run it cut "
            f"resumes from its record)" if others else " in a fresh pool" if pool else "")
    _say_lost(f"{job.key}: worker lost (its process died: killed, e.g. SIGKILL or out of memory); running it again "
              f"({losses[job.key]} of {WORKER_LOST_RETRIES}){held}")
    return True


def _dask(todo: list[Job], runner: Runner, scheduler: str, done: Callable) -> None:
    try:
        from dask.distributed import Client, as_completed as dask_completed
        from distributed import KilledWorker
    except ImportError:  # callers that skipped check_scheduler still get one line
        raise InputError("--scheduler", scheduler, "needs dask.distributed, which is not installed: "
                                                   "pip install 'vane_dem[dask]'") from None

    losses: dict[str, int] = {}
    with Client(scheduler) as client:
        def submit(j: Job):
            # a key of its own per submission: the scheduler forgets a failed key only once no client holds it
            fut = client.submit(run_one, runner, j.run.scene, str(j.path), j.packing, j.stop, j.start, pure=False,
                                key=f"vane-dem-{j.key.replace('/', '-')}-{os.getpid()}-{time.time_ns()}")
            return fut, (j, time.perf_counter())

        futs = dict(submit(j) for j in todo)
        pending = dask_completed(list(futs))
        for fut in pending:
            j, t0 = futs.pop(fut)
            try:
                res = fut.result()
            except KilledWorker:
                # the scheduler moved the task past allowed-failures dead workers: a lost worker, retried as on
                # the local pool (the record resumes from its checkpoint)
                if _lost(j, losses, time.perf_counter() - t0, done):
                    new, entry = submit(j)
                    futs[new] = entry
                    pending.add(new)
                continue
            done(j.key, res)


#: in a worker process of :func:`local_pool`: the queue on which :func:`pool_run` tells the study of its runs
_EVENTS: list[Any] = []


def exit_with_parent(parent: int, every: float = 0.5, events: Any = None) -> None:
    """Worker initializer: end this process (within ``every`` s) once the process that started it is gone.

    A study killed by a signal it cannot handle (SIGKILL) would leave its
    pool's processes running LAMMPS to the end of their runs, on cores the
    user believes free.  A run cut short is resumable, like one killed with
    its study, so the workers stop.  A thread, because a LAMMPS run holds the
    main thread (and releases the GIL while in C++).  SIGTERM and SIGHUP,
    which the study passes on to its workers, end a worker's run as Ctrl-C
    does (:mod:`vane_dem.signals`): its record says ``failed: interrupted``.
    ``events``: the queue :func:`pool_run` tells the study on, or None.
    """
    signals.install()
    _EVENTS[:] = [events] if events is not None else []

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(every)
        os._exit(1)

    threading.Thread(target=watch, name="vane-dem-parent-watch", daemon=True).start()


def local_pool(n: int, *, fresh: bool, events: Any = None) -> ProcessPoolExecutor:
    """``n`` worker processes that end with this one; spawned: a forked child would inherit our MPI/LAMMPS state.

    ``fresh``: one task per process (LAMMPS is initialised once per process);
    ``events``: a queue of the spawn context that :func:`pool_run` tells the
    study on (:func:`_local`), or None.
    """
    return ProcessPoolExecutor(max_workers=n, mp_context=get_context("spawn"), max_tasks_per_child=1 if fresh else None,
                               initializer=exit_with_parent, initargs=(os.getpid(), 0.5, events))


def _local(todo: list[Job], runner: Runner, workers: int | None, done: Callable) -> None:
    """The jobs on local worker processes; a pool broken by a lost worker is replaced by a fresh one.

    A worker that dies breaks the whole :class:`ProcessPoolExecutor` (every
    pending future fails and the other workers are ended): the run whose
    worker died is counted lost (:func:`_lost`) and the jobs that had not
    ended go to a fresh pool, each cut run resuming from its record.
    """
    losses: dict[str, int] = {}
    left = list(todo)
    while left:
        left = _local_pool_once(left, runner, workers, done, losses)


def _drain(events: Any, said: dict[str, Any]) -> None:
    """What the workers told so far (:func:`pool_run`), each key's latest, into ``said``."""
    while not events.empty():
        key, what = events.get()
        said[key] = what


def _local_pool_once(todo: list[Job], runner: Runner, workers: int | None, done: Callable,
                     losses: dict[str, int]) -> list[Job]:
    """One pool over ``todo``; the jobs to run again in a fresh pool (none unless a worker was lost)."""
    n = max(1, min(workers or os.cpu_count() or 1, len(todo)))
    # a SimpleQueue writes at once (no feeder thread), so a worker's last words are in the pipe before it exits;
    # a worker tells only as a run starts and ends, so one killed mid-run does not die holding the queue's lock
    events = get_context("spawn").SimpleQueue()
    said: dict[str, Any] = {}
    ended: set[str] = set()
    t0 = time.perf_counter()
    broken = False
    with local_pool(n, fresh=fresh_process(runner), events=events) as ex:
        futs = {ex.submit(pool_run, j.key, runner, j.run.scene, str(j.path), j.packing, j.stop, j.start): j
                for j in todo}
        try:
            for fut in as_completed(futs):
                # read as the runs end, so the pipe never fills (each run tells twice)
                _drain(events, said)
                try:
                    res = fut.result()
                except BrokenProcessPool:
                    broken = True
                    break
                done(futs[fut].key, res)
                ended.add(futs[fut].key)
        except BaseException:
            ex.shutdown(wait=False, cancel_futures=True)  # runs not started stay so; the pool's exit waits for the rest
            raise
    if not broken:
        return []
    wall = time.perf_counter() - t0
    _drain(events, said)  # the pool has exited: every worker is joined, all it said is in the pipe
    events.close()
    again: list[Job] = []
    for fut, j in futs.items():
        if j.key in ended:
            continue
        what = said.get(j.key, _NOT_STARTED)
        if isinstance(what, RunInfo):  # it ended before the pool broke, its result lost with the pool
            done(j.key, what)
        elif fut.done() and not fut.cancelled() and fut.exception() is None:
            done(j.key, fut.result())
        else:
            again.append(j)
    # the lost: started and never ended (its worker died without a word); where no run died so (a worker ended
    # by a signal from outside, or one dead between runs) every run that had started counts as lost, or every
    # run if none had: a pool that keeps breaking then ends
    lost = [j for j in again if said.get(j.key, _NOT_STARTED) is None]
    if not lost:
        lost = [j for j in again if j.key in said] or again
    cut = len(again) - len(lost)
    given_up = {j.key for j in lost if not _lost(j, losses, wall, done, pool=True, others=cut)}
    return [j for j in again if j.key not in given_up]


def execute_jobs(jobs: list[Job], runner: Runner, *, workers: int | None = None, scheduler: str | None = None,
                 progress: bool = True) -> dict[str, RunInfo]:
    """Run the jobs whose record is not already complete, all in one pool (e.g. every replica's runs at once).

    They start longest first (planned length), the order of ``jobs`` among equals.

    Returns ``{job key: RunInfo}`` in the order of ``jobs``; see :func:`execute`.
    """
    info: dict[str, RunInfo] = {}
    todo = []
    for j in jobs:
        if reusable(j.path, j.run.scene, j.packing):
            info[j.key] = RunInfo(True, True, 0.0, None)
        else:
            j.path.parent.mkdir(parents=True, exist_ok=True)
            todo.append(j)
    # longest first (planned samples; a run that stops early is shorter): the wave's last runs are then its
    # short ones, and no worker waits long for another's long run at the end of the wave
    todo.sort(key=lambda j: -scene_mod.sample_count(j.run.scene))
    if progress:
        sys.stderr.write(f"vane-dem study: {len(jobs)} runs, {len(jobs) - len(todo)} reused, {len(todo)} to run\n")
    if todo:
        bar = progress_bar(total=len(todo), desc="runs", unit="runs", enabled=progress, fmt="g")

        def done(key: str, res: RunInfo) -> None:
            info[key] = res
            bar.update(1)
            bar.set_postfix_str(f"{key} {'ok' if res.ok else 'FAILED'} ({res.wall_s:.0f} s)")

        try:
            if scheduler:
                _dask(todo, runner, scheduler, done)
            else:
                _local(todo, runner, workers, done)
        finally:
            bar.close()
    return {j.key: info[j.key] for j in jobs}


def prepare_one(runner: Runner, sc: scene_mod.Scene) -> Any:
    """Worker body: what every run of ``sc``'s replica starts from (a packing)."""
    return runner.prepare(sc, progress=False)


def prepare_all(runner: Runner, scenes: list[scene_mod.Scene], *, workers: int | None = None,
                scheduler: str | None = None, progress: bool = True) -> list[Any]:
    """Prepare every replica's packing, in parallel like the runs (one alone: here, with its progress)."""
    if len(scenes) == 1 or not costly_prepare(runner):
        return [runner.prepare(sc, progress=progress) for sc in scenes]
    if progress:
        sys.stderr.write(f"vane-dem study: preparing {len(scenes)} packings\n")
    if scheduler:
        from dask.distributed import Client

        with Client(scheduler) as client:
            return client.gather([client.submit(prepare_one, runner, sc, pure=False) for sc in scenes])
    n = max(1, min(workers or os.cpu_count() or 1, len(scenes)))
    with local_pool(n, fresh=True) as ex:
        return list(ex.map(prepare_one, [runner] * len(scenes), scenes))
