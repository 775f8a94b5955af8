"""A study over independent packings: each replica its own packing, sigma_Y and runs; one verdict.

Replica ``k`` is the study's scene with the seed :func:`replica_seed` (replica
0 keeps the scene's own), so it has its own cached packing.  The study runs in
three waves, each over every replica at once (local pool or Dask):

1. the packings are prepared;
2. every replica's threshold ramp runs, and each replica's holds and
   modulated runs are planned from its own sigma_Y
   (:func:`vane_dem.study.spec.resolve`: sigma0 = fraction x sigma_Y);
3. every hold and modulated run;
4. with ``max_periods`` (a segmented study), waves that lengthen the
   undecided runs and their holds (:mod:`vane_dem.study.lengths`).

Each replica is then analysed as a single-packing study and written to
``replicas/rNN/`` (its own summary.json, report.md, study.h5, figures and
CSVs, with records in ``replicas/rNN/runs/``); the top level holds the
replica-level summary and the verdict (:mod:`vane_dem.study.aggregate`).  A
rerun reuses every complete record.
"""

from __future__ import annotations

import hashlib
import os
import sys
import time
from pathlib import Path

from .. import scene as scene_mod
from .. import storage
from ..errors import InputError
from . import lengths
from .aggregate import ReplicaOutcome, aggregate, inphase_modulus
from .analyse import analyse, measure_threshold, read_records
from .execute import Job, execute_jobs, local_pool, prepare_all, record_path
from .plan import RunSpec, plan_runs, ramp_run
from .products import write_all
from .replicated_products import write_replicated
from .results import RunInfo
from .runner import Runner
from .schema import StudySummary
from .spec import StudySpec, resolve

REPLICA_DIR = "replicas"


def replica_seed(seed: int, k: int) -> int:
    """Replica ``k``'s seed: the scene's own for ``k = 0``, else one derived from it (deterministic, in [1, 2^31))."""
    if k == 0:
        return seed
    digest = hashlib.sha256(f"vane_dem replica {seed} {k}".encode()).digest()
    return int.from_bytes(digest[:4], "big") % (2**31 - 2) + 1


def replica_folder(out: Path, k: int) -> Path:
    """Where replica ``k`` writes its products (``replicas/rNN``)."""
    return out / REPLICA_DIR / f"r{k:02d}"


def _plan_replica(sc: scene_mod.Scene, spec: StudySpec, ramp: RunSpec,
                  runs_dir: Path) -> tuple[StudySpec | None, list[RunSpec], str | None]:
    """This replica's resolved spec and full plan from its own ramp, or why it has none."""
    if not spec.relative:
        return spec, plan_runs(sc, spec), None
    thr = measure_threshold(sc, spec, read_records([ramp], runs_dir))
    if thr.sigma_Y.value is None:
        return None, [ramp], f"no sigma_Y: {thr.sigma_Y.reason}"
    try:
        mine = resolve(spec, thr.sigma_Y.value)
        return mine, plan_runs(sc, mine), None
    except InputError as exc:
        return None, [ramp], str(exc)


def adopt_one_packing_folder(out: Path, *, progress: bool = True) -> bool:
    """A study folder in the one-packing layout of vane_dem < 0.2 (records in ``DIR/runs``) moved into ``replicas/r00``.

    That layout had replica 0's products at the top; moving them (no copy,
    nothing deleted) lets the rerun reuse every complete record, as any
    rerun does.  True if the folder was moved.
    """
    if not (out / "runs").is_dir() or (out / REPLICA_DIR).exists():
        return False
    dest = replica_folder(out, 0)
    dest.mkdir(parents=True)
    for p in sorted(out.iterdir()):
        if p.name != REPLICA_DIR:
            os.replace(p, dest / p.name)
    if progress:
        _say(f"{out} had the one-packing layout of vane_dem < 0.2: its files are now in {dest} (records reused)")
    return True


def _say(line: str) -> None:
    sys.stderr.write(f"vane-dem study: {line}\n")


def run_replicated(sc: scene_mod.Scene, spec: StudySpec, out: Path, runner: Runner, *, workers: int | None = None,
                   scheduler: str | None = None, progress: bool = True,
                   figure_formats: tuple[str, ...] = ("png",)) -> StudySummary:
    """Run (or resume) a study over ``spec.replicas`` packings and write every product; the top-level summary."""
    t0 = time.perf_counter()
    adopt_one_packing_folder(out, progress=progress)
    seeds = [replica_seed(sc.seed, k) for k in range(spec.replicas)]
    scenes = [scene_mod.with_overrides(sc, {"seed": s}) for s in seeds]
    if not spec.relative:
        plan_runs(sc, spec)  # absolute stresses: an impossible point is refused before any packing
    packings = prepare_all(runner, scenes, workers=workers, scheduler=scheduler, progress=progress)
    folders = [replica_folder(out, k) for k in range(spec.replicas)]
    ramps = [ramp_run(s, spec) for s in scenes]
    info: dict[str, RunInfo] = {}
    jobs = [Job(f"r{k:02d}/{r.name}", r, record_path(folders[k] / "runs", r), packings[k]) for k, r in enumerate(ramps)]
    info.update(execute_jobs(jobs, runner, workers=workers, scheduler=scheduler, progress=progress))
    plans = [_plan_replica(s, spec, r, f / "runs") for s, r, f in zip(scenes, ramps, folders)]
    for k, (mine, _, why) in enumerate(plans):
        if mine is None and progress:  # said now, not only in the report: the replica's other runs will not start
            _say(f"replica r{k:02d} has no plan: {why}")
    if spec.segmented:  # a rerun continues every record from the length it reached
        plans = [(m, lengths.adopt_lengths(runs, m, f / "runs") if m is not None else runs, why)
                 for (m, runs, why), f in zip(plans, folders)]
    jobs = [Job(f"r{k:02d}/{r.name}", r, record_path(folders[k] / "runs", r), packings[k])
            for k, (_, runs, _) in enumerate(plans) for r in runs if r.name != ramps[k].name]
    info.update(execute_jobs(jobs, runner, workers=workers, scheduler=scheduler, progress=progress))
    if spec.segmented:
        reps = {k: lengths.Replica(scenes[k], m, runs, folders[k] / "runs", packings[k], f"r{k:02d}/")
                for k, (m, runs, _) in enumerate(plans) if m is not None}
        done = lengths.lengthen_until_decided(
            list(reps.values()), lambda js: execute_jobs(js, runner, workers=workers, scheduler=scheduler,
                                                         progress=progress), info, log=_say if progress else None)
        for k, rep in zip(reps, done):
            plans[k] = (plans[k][0], rep.runs, plans[k][2])
    wall = time.perf_counter() - t0
    tasks = {k: (scenes[k], mine, runs, folders[k], {r.name: info[f"r{k:02d}/{r.name}"] for r in runs}, wall,
                 figure_formats) for k, (mine, runs, _) in enumerate(plans) if mine is not None}
    results = _analyse_all(tasks, workers=1 if scheduler else workers, progress=progress)
    outcomes = []
    for k, (mine, runs, reason) in enumerate(plans):
        if mine is None:
            outcomes.append(ReplicaOutcome(k, seeds[k], None, float("nan"), reason))
            continue
        outcomes.append(ReplicaOutcome(k, seeds[k], results[k], inphase_modulus(results[k])))
    agg = aggregate(spec, outcomes)
    return write_replicated(sc, agg, info, out, wall_s=wall, figure_formats=figure_formats)


def analyse_replica(sc: scene_mod.Scene, spec: StudySpec, runs: list[RunSpec], folder: Path, info: dict[str, RunInfo],
                    wall: float, figure_formats: tuple[str, ...]):
    """One replica analysed as a one-packing study and its products written to ``folder``; its results."""
    res = analyse(sc, spec, runs, folder / "runs", info, runs_wall_s=wall)
    write_all(res, folder, figure_formats=figure_formats)
    return res


def _analyse_all(tasks: dict, *, workers: int | None, progress: bool) -> dict:
    """:func:`analyse_replica` for every replica: on local processes when there are several cores and replicas.

    Each replica's fits are independent and take minutes on long records, so
    they go to spawned processes like the runs (results come back pickled);
    one worker, or a study on a Dask cluster, analyses here one after another.
    """
    n = max(1, min(workers or os.cpu_count() or 1, len(tasks)))
    if progress:
        _say(f"analysing {len(tasks)} replicas ({n} at a time)")
    if n == 1:
        return {k: analyse_replica(*t) for k, t in tasks.items()}
    with local_pool(n, fresh=False) as ex:
        futs = {k: ex.submit(analyse_replica, *t) for k, t in tasks.items()}
        return {k: f.result() for k, f in futs.items()}


def check_out(out: Path) -> None:
    """Refuse an output folder that cannot be written, before anything runs."""
    try:
        storage.check_writable(out / "summary.json")
    except OSError as exc:
        raise InputError("--out", str(out), f"cannot write there ({exc})") from None
