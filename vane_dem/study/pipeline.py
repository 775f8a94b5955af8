"""One study from start to end: plan, prepare, run what is missing, analyse, write the products.

There is one orchestration path: a study of one packing is the study over
``replicas = 1`` (:mod:`vane_dem.study.replicated`), so every study folder
has the same files at its top and each packing's own in ``replicas/rNN/``.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import replace
from pathlib import Path

from .. import scene as scene_mod
from .. import storage
from .running.execute import check_scheduler
from .replicated import check_out, run_replicated
from .running.runner import LammpsRunner, Runner, stops_early
from .schema import StudySummary
from .specify.spec import StudySpec


def run_study(sc: scene_mod.Scene, spec: StudySpec, out_dir: str | os.PathLike, *, runner: Runner | None = None,
              workers: int | None = None, scheduler: str | None = None, progress: bool = True,
              figure_formats: tuple[str, ...] = ("png",)) -> StudySummary:
    """Run (or resume) a study and write every product into ``out_dir``.

    Parameters
    ----------
    sc : Scene
        The study's scene.
    spec : StudySpec
        Its ``[study]`` table.
    out_dir : path-like
        Output folder; complete records of the same scene already in
        ``out_dir/replicas/rNN/runs`` are reused.
    runner : Runner, optional
        What turns each run's scene into a record
        (:class:`~vane_dem.study.running.runner.Runner`); default
        :class:`~vane_dem.study.running.runner.LammpsRunner`.  Prepared once here,
        then run in worker processes: it must be picklable.
    workers : int, optional
        Local worker processes (default: the cores).
    scheduler : str, optional
        Dask scheduler address: the runs go there instead.
    progress : bool
        Progress on stderr.
    figure_formats : tuple of str
        Figure formats (``png``, ``svg``, ``pdf``); PNG is always written
        (:func:`vane_dem.study.products.per_replica.write_figures`); ``()``: no figures
        (the numbers alone, quicker).

    Returns
    -------
    StudySummary
        The study's summary tree, as written to summary.json
        (:class:`vane_dem.study.schema.StudySummary`; ``.as_json()`` is the
        file's data, ``.replica(k)`` replica ``k``'s own summary).

    Raises
    ------
    InputError
        If ``out_dir`` cannot be written, or a point is impossible
        (before anything runs).
    LockedError
        Another study is writing ``out_dir`` (its lock ``.vane-dem.lock``).
    """
    runner = runner if runner is not None else LammpsRunner()
    if spec.stops_early and not stops_early(runner):
        # said, and the spec the summary keeps is what ran: every segment to its end
        sys.stderr.write(f"vane-dem study: the runner {type(runner).__name__} cannot end a run once decided: "
                         f"study.decide_every = {spec.decide_every} does nothing, runs last their segments\n")
        spec = replace(spec, decide_every=0)
    out = Path(out_dir)
    check_out(out)
    if scheduler is not None:  # before any packing: a wrong address must not cost a pour first
        scheduler = check_scheduler(scheduler)
    t0 = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    with storage.writer_lock(out):  # one study per folder: two would mix their runs and their summaries
        summary = run_replicated(sc, spec, out, runner, workers=workers, scheduler=scheduler, progress=progress,
                                 figure_formats=figure_formats)
    summary._folder = out
    if progress:
        sys.stderr.write(f"vane-dem study: wrote {out / 'report.md'} ({time.perf_counter() - t0:.0f} s)\n")
    return summary
