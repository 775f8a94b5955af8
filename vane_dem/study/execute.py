"""Run what is not already complete: on local worker processes or on a Dask cluster.

Every run is its own process (LAMMPS and MPI are initialised per process):
a :class:`concurrent.futures.ProcessPoolExecutor` of *spawned* processes, one
task each, or, with ``scheduler``, ``dask.distributed.Client(address)``; the
Dask workers must see the same filesystem (output folder and packing cache
``$VANE_DEM_CACHE``).  Both paths call the same worker body,
:func:`run_one`, with the study's runner.

A record is reused when it is complete and of exactly the scene asked for
(:func:`vane_dem.scene.differences`), so an interrupted study resumes.
"""

from __future__ import annotations

import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from .. import scene as scene_mod
from .. import storage
from ..progress import progress as progress_bar
from .plan import RunSpec
from .results import RunInfo
from .runner import Runner, costly_prepare, fresh_process


def record_path(run_dir: Path, run: RunSpec) -> Path:
    """Where ``run``'s record lives."""
    return run_dir / f"{run.name}.h5"


def reusable(path: Path, sc: scene_mod.Scene) -> bool:
    """True if ``path`` holds a complete record of exactly this scene."""
    if not path.is_file():
        return False
    try:
        rec = storage.read_record(path)
    except (OSError, ValueError, KeyError):
        return False
    return rec.status.startswith("complete") and not scene_mod.differences(sc, rec.meta.get("scene") or {})


def run_one(runner: Runner, sc: scene_mod.Scene, out: str, packing: Any) -> RunInfo:
    """Worker body: one run in this process.  Never raises: a failure is the returned error."""
    t0 = time.perf_counter()
    try:
        runner.run(sc, out, packing)
        return RunInfo(False, True, time.perf_counter() - t0, None)
    except Exception as exc:  # the record says "failed: ..." and the study goes on
        return RunInfo(False, False, time.perf_counter() - t0, f"{type(exc).__name__}: {exc}")


@dataclass(frozen=True)
class Job:
    """One run to do: its key (``<replica folder>/<name>`` or the name), plan entry, record path and packing."""

    key: str
    run: RunSpec
    path: Path
    packing: Any


def _dask(todo: list[Job], runner: Runner, scheduler: str, done: Callable) -> None:
    from dask.distributed import Client, as_completed as dask_completed

    with Client(scheduler) as client:
        futs = {client.submit(run_one, runner, j.run.scene, str(j.path), j.packing, pure=False,
                              key=f"vane-dem-{j.key.replace('/', '-')}-{os.getpid()}-{time.time_ns()}"): j.key
                for j in todo}
        for fut in dask_completed(futs):
            done(futs[fut], fut.result())


def _local(todo: list[Job], runner: Runner, workers: int | None, done: Callable) -> None:
    n = max(1, min(workers or os.cpu_count() or 1, len(todo)))
    # spawn: a forked child would inherit the parent's initialised MPI/LAMMPS state
    with ProcessPoolExecutor(max_workers=n, mp_context=get_context("spawn"),
                             max_tasks_per_child=1 if fresh_process(runner) else None) as ex:
        futs = {ex.submit(run_one, runner, j.run.scene, str(j.path), j.packing): j.key for j in todo}
        for fut in as_completed(futs):
            done(futs[fut], fut.result())


def execute(runs: list[RunSpec], run_dir: Path, runner: Runner, packing, *, workers: int | None = None,
            scheduler: str | None = None, progress: bool = True) -> dict[str, RunInfo]:
    """Run what is not already complete.

    Parameters
    ----------
    runs : list of RunSpec
    run_dir : Path
        Folder of the records (created).
    runner : Runner
        Turns each run's scene into a record (picklable).
    packing
        What ``runner.prepare`` returned; passed to every run.
    workers : int, optional
        Local worker processes (default: the cores, at most one per run).
    scheduler : str, optional
        Dask scheduler address; the runs go there instead.
    progress : bool
        Progress of the runs on stderr.

    Returns
    -------
    dict
        ``{name: RunInfo}`` in the order of ``runs``.
    """
    jobs = [Job(r.name, r, record_path(run_dir, r), packing) for r in runs]
    return execute_jobs(jobs, runner, workers=workers, scheduler=scheduler, progress=progress)


def execute_jobs(jobs: list[Job], runner: Runner, *, workers: int | None = None, scheduler: str | None = None,
                 progress: bool = True) -> dict[str, RunInfo]:
    """Run the jobs whose record is not already complete, all in one pool (e.g. every replica's runs at once).

    Returns ``{job key: RunInfo}`` in the order of ``jobs``; see :func:`execute`.
    """
    info: dict[str, RunInfo] = {}
    todo = []
    for j in jobs:
        if reusable(j.path, j.run.scene):
            info[j.key] = RunInfo(True, True, 0.0, None)
        else:
            j.path.parent.mkdir(parents=True, exist_ok=True)
            todo.append(j)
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
    with ProcessPoolExecutor(max_workers=n, mp_context=get_context("spawn"), max_tasks_per_child=1) as ex:
        return list(ex.map(prepare_one, [runner] * len(scenes), scenes))
