"""One study from start to end: plan, prepare, run what is missing, analyse, write the products."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from .. import provenance
from .. import scene as scene_mod
from .analyse import analyse
from . import lengths
from .execute import check_scheduler, execute, execute_jobs
from .plan import plan_runs
from .products import write_all
from .aggregate import ReplicaOutcome, aggregate, inphase_modulus
from .replicated import check_out, is_replicated, run_replicated
from .replicated_products import verdict_json, verdict_markdown
from .runner import LammpsRunner, Runner
from .spec import StudySpec


def _one_packing(sc: scene_mod.Scene, spec: StudySpec, out: Path, runner: Runner, *, figure_formats: tuple[str, ...], **kw) -> dict:
    """The study of one packing; its summary and report gain the (unresolved, one-replica) verdict."""
    runs = plan_runs(sc, spec)
    t0 = time.perf_counter()
    packing = runner.prepare(sc, progress=kw["progress"])  # once, in this process: every run starts from it
    if spec.segmented:
        runs = lengths.adopt_lengths(runs, spec, out / "runs")
    info = execute(runs, out / "runs", runner, packing, **kw)
    if spec.segmented:
        rep = lengths.Replica(sc, spec, runs, out / "runs", packing)
        runs = lengths.lengthen_until_decided([rep], lambda js: execute_jobs(js, runner, **kw), info)[0].runs
    res = analyse(sc, spec, runs, out / "runs", info, runs_wall_s=time.perf_counter() - t0)
    agg = aggregate(spec, [ReplicaOutcome(0, sc.seed, res, inphase_modulus(res))])
    verdict = verdict_json(agg)
    # G_inphase is the summary's own (median over runs, with their interval)
    extra = {"replicas": 1, "verdict": verdict, "provenance": provenance.collect(scene=sc)}
    return write_all(res, out, extra=extra, preface="\n".join(verdict_markdown(verdict)) + "\n", figure_formats=figure_formats)


def run_study(sc: scene_mod.Scene, spec: StudySpec, out_dir: str | os.PathLike, *, runner: Runner | None = None,
              workers: int | None = None, scheduler: str | None = None, progress: bool = True,
              figure_formats: tuple[str, ...] = ("png",)) -> dict:
    """Run (or resume) a study and write every product into ``out_dir``.

    Parameters
    ----------
    sc : Scene
        The study's scene.
    spec : StudySpec
        Its ``[study]`` table.
    out_dir : path-like
        Output folder; complete records of the same scene already in
        ``out_dir/runs`` are reused.
    runner : Runner, optional
        What turns each run's scene into a record
        (:class:`~vane_dem.study.runner.Runner`); default
        :class:`~vane_dem.study.runner.LammpsRunner`.  Prepared once here,
        then run in worker processes: it must be picklable.
    workers : int, optional
        Local worker processes (default: the cores).
    scheduler : str, optional
        Dask scheduler address: the runs go there instead.
    progress : bool
        Progress on stderr.
    figure_formats : tuple of str
        Figure formats (``png``, ``svg``, ``pdf``); PNG is always written
        (:func:`vane_dem.study.products.write_figures`); ``()``: no figures
        (the numbers alone, quicker).

    Returns
    -------
    dict
        The summary, as written to summary.json.

    Raises
    ------
    InputError
        If ``out_dir`` cannot be written, or a point is impossible
        (before anything runs).
    """
    runner = runner if runner is not None else LammpsRunner()
    out = Path(out_dir)
    check_out(out)
    if scheduler is not None:  # before any packing: a wrong address must not cost a pour first
        scheduler = check_scheduler(scheduler)
    t0 = time.perf_counter()
    if is_replicated(spec):
        summary = run_replicated(sc, spec, out, runner, workers=workers, scheduler=scheduler, progress=progress,
                                 figure_formats=figure_formats)
    else:
        summary = _one_packing(sc, spec, out, runner, workers=workers, scheduler=scheduler, progress=progress,
                               figure_formats=figure_formats)
    if progress:
        sys.stderr.write(f"vane-dem study: wrote {out / 'report.md'} ({time.perf_counter() - t0:.0f} s)\n")
    return summary
