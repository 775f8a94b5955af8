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
from pathlib import Path
from typing import Any, Callable

from .. import scene as scene_mod
from .. import storage
from ..progress import progress as progress_bar
from .plan import RunSpec
from .results import RunInfo
from .runner import Runner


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


def _dask(todo: list[RunSpec], run_dir: Path, runner: Runner, packing, scheduler: str, done: Callable) -> None:
    from dask.distributed import Client, as_completed as dask_completed

    with Client(scheduler) as client:
        futs = {client.submit(run_one, runner, r.scene, str(record_path(run_dir, r)), packing, pure=False,
                              key=f"vane-dem-{r.name}-{os.getpid()}-{time.time_ns()}"): r.name for r in todo}
        for fut in dask_completed(futs):
            done(futs[fut], fut.result())


def _local(todo: list[RunSpec], run_dir: Path, runner: Runner, packing, workers: int | None, done: Callable) -> None:
    n = max(1, min(workers or os.cpu_count() or 1, len(todo)))
    # spawn: a forked child would inherit the parent's initialised MPI/LAMMPS state
    with ProcessPoolExecutor(max_workers=n, mp_context=get_context("spawn"), max_tasks_per_child=1) as ex:
        futs = {ex.submit(run_one, runner, r.scene, str(record_path(run_dir, r)), packing): r.name for r in todo}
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
        A tqdm bar of the runs on stderr.

    Returns
    -------
    dict
        ``{name: RunInfo}`` in the order of ``runs``.
    """
    run_dir.mkdir(parents=True, exist_ok=True)
    info: dict[str, RunInfo] = {}
    todo = []
    for r in runs:
        if reusable(record_path(run_dir, r), r.scene):
            info[r.name] = RunInfo(True, True, 0.0, None)
        else:
            todo.append(r)
    if progress:
        sys.stderr.write(f"vane-dem study: {len(runs)} runs, {len(runs) - len(todo)} reused, {len(todo)} to run\n")
    if todo:
        bar = progress_bar(total=len(todo), desc="runs", unit="runs", enabled=progress, fmt="g")

        def done(name: str, res: RunInfo) -> None:
            info[name] = res
            bar.update(1)
            bar.set_postfix_str(f"{name} {'ok' if res.ok else 'FAILED'} ({res.wall_s:.0f} s)")

        try:
            if scheduler:
                _dask(todo, run_dir, runner, packing, scheduler, done)
            else:
                _local(todo, run_dir, runner, packing, workers, done)
        finally:
            bar.close()
    return {r.name: info[r.name] for r in runs}
