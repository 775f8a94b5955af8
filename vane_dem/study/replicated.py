"""A study over independent packings: each replica its own packing, sigma_Y and runs; one verdict.

Replica ``k`` is the study's scene with the seed :func:`replica_seed` (replica
0 keeps the scene's own), so it has its own cached packing.  A study of one
packing is the case ``replicas = 1``.  The study runs in waves, each over
every replica at once (local pool or Dask):

1. the packings are prepared;
2. at relative stresses, every replica's threshold ramp runs, and each
   replica's holds and modulated runs are planned from its own sigma_Y
   (:func:`vane_dem.study.specify.spec.resolve`: sigma0 = fraction x sigma_Y); at
   absolute stresses the ramp joins the next wave;
3. every hold and modulated run (with ``decide_every``, the holds a wave
   before the modulated runs, which then end once decided:
   :mod:`vane_dem.study.running.early_stop`);
4. with ``sigma_D_probes``, waves of flow-threshold probes, one per replica
   each (:func:`measure_flow_thresholds`), the first beside the modulated
   runs of step 3 (the probes need only the holds); with ``arrest_probes``,
   then the flows and their drops (:mod:`vane_dem.study.running.arrest`).  With
   ``sigma0_reference = "sigma_D"`` both come before step 3 instead, and
   each replica's levels are fractions of its own sigma_D_arrest;
5. with ``max_periods`` (a segmented study), waves that lengthen the
   undecided runs and their holds (:mod:`vane_dem.study.running.lengths`).

Each replica is then analysed as a single-packing study and written to
``replicas/rNN/`` (its own summary.json, report.md, study.h5, figures and
CSVs, with records in ``replicas/rNN/runs/``); the top level holds the
replica-level summary and the verdict (:mod:`vane_dem.study.over_replicas.aggregate`).  A
rerun reuses every complete record.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from .. import scene as scene_mod
from .. import storage
from ..errors import InputError
from .over_replicas import cost
from .running import lengths
from . import schema
from .running.lengths import Replica
from .over_replicas.aggregate import ReplicaOutcome, aggregate, inphase_modulus
from ..measure.arrest import ArrestThreshold
from ..measure.flow_threshold import Bracket, FlowThreshold, Probe
from .running.arrest import measure_arrest_thresholds, probe_fate
from .per_replica.analyse import analyse, measure_threshold, read_records
from .running.execute import execute_jobs, local_pool, prepare_all
from .specify.plan import CREEP, RunSpec, plan_runs, probe_run, ramp_run
from .products.per_replica import write_all
from .products.over_replicas import write_replicated
from .per_replica.results import RunInfo
from .running.runner import Runner
from .schema import StudySummary
from .specify.spec import StudySpec, resolve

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


def _bare(k: int, sc: scene_mod.Scene, ramp: RunSpec, folder: Path, packing: Any, why: str | None = None) -> Replica:
    """Replica ``k`` with its ramp alone (before its sigma_Y is known, or when it has no plan: ``why``)."""
    return Replica(sc, None, [ramp], folder / "runs", packing, f"r{k:02d}/", k, why)


def _plan_replica(bare: Replica, spec: StudySpec, arrest: ArrestThreshold | None = None) -> Replica:
    """The replica's resolved spec and full plan from its own ramp (or its ``arrest`` threshold), or why it has none."""
    if not spec.relative:
        return replace(bare, spec=spec, runs=plan_runs(bare.scene, spec))
    if spec.by_sigma_D:
        if arrest is None or not math.isfinite(arrest.value):
            reason = "no measurement" if arrest is None or arrest.main is None else arrest.main.reason
            return replace(bare, why=f"no sigma_D_arrest: {reason}")
        reference = arrest.value
    else:
        thr = measure_threshold(bare.scene, spec, read_records(bare.runs, bare.run_dir))
        if thr.sigma_Y.value is None:
            return replace(bare, why=f"no sigma_Y: {thr.sigma_Y.reason}")
        reference = thr.sigma_Y.value
    try:
        mine = resolve(spec, reference)
        return replace(bare, spec=mine, runs=plan_runs(bare.scene, mine,
                                                       full_length=bare.index < spec.full_length_replicas))
    except InputError as exc:
        return replace(bare, why=str(exc))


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
        if p.name != REPLICA_DIR and p != storage.lock_path(out):  # the lock stays with the folder it guards
            os.replace(p, dest / p.name)
    if progress:
        _say(f"{out} had the one-packing layout of vane_dem < 0.2: its files are now in {dest} (records reused)")
    return True


def measure_flow_thresholds(plans: list[Replica], spec: StudySpec, run_jobs, info: dict[str, RunInfo], *,
                            log=None, alongside: list | None = None) -> dict[int, FlowThreshold]:
    """Each planned replica's flow threshold (Pa): ``spec.sigma_D_probes`` bisection holds, in waves over replicas.

    The bracket is ``spec.sigma_D_bracket`` times the replica's own sigma_Y;
    the replica's own creep holds (loaded and held as the probes are) count
    first where they fall inside it; each wave then runs one probe per
    replica still bisecting (:func:`~vane_dem.measure.flow_threshold.probe_state`
    on its record decides its fate), so a rerun finds the same loads and
    reuses their records.  Empty without probes.

    ``alongside``: jobs that do not depend on the probes (the modulated
    runs' first wave), run in the first probe wave's pool, so that neither
    waits for the other's last runs with a worker idle.
    """
    extra = list(alongside or [])
    if spec.sigma_D_probes <= 0:
        if extra:
            info.update(run_jobs(extra))
        return {}
    brackets: dict[int, Bracket] = {}
    for p in plans:
        if p.spec is None:
            continue
        ramp = ramp_run(p.scene, spec)
        sy = measure_threshold(p.scene, spec, read_records([ramp], p.run_dir)).sigma_Y.value
        lo, hi = spec.sigma_D_bracket
        if sy is None:
            brackets[p.index] = Bracket(math.nan, math.nan, stopped="no sigma_Y to set the bracket from")
            continue
        b = Bracket(lo * sy, hi * sy)
        for hold in sorted((r for r in p.runs if r.role == CREEP), key=lambda r: r.sigma0):
            if b.lo < hold.sigma0 < b.hi:
                b = b.after(Probe(hold.sigma0, probe_fate(p, hold, p.spec, info, hold.scene.ramp_time)))
        brackets[p.index] = b
    by_index = {p.index: p for p in plans}
    for wave in range(spec.sigma_D_probes):
        todo = {k: probe_run(by_index[k].scene, spec, b.next_sigma) for k, b in brackets.items() if b.stopped is None}
        if not todo:
            break
        if log is not None:
            log(f"measuring sigma_D: probe {wave + 1} of {spec.sigma_D_probes} on {len(todo)} replicas"
                + (f", beside {len(extra)} other runs" if extra else ""))
        info.update(run_jobs([by_index[k].job(r) for k, r in todo.items()] + extra))
        extra = []
        for k, r in todo.items():
            brackets[k] = brackets[k].after(Probe(r.sigma0, probe_fate(by_index[k], r, spec, info, r.scene.ramp_time)))
    if extra:  # no replica had a probe to run
        info.update(run_jobs(extra))
    return {k: b.result() for k, b in brackets.items()}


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

    def run_jobs(js):
        return execute_jobs(js, runner, workers=workers, scheduler=scheduler, progress=progress)

    bare = [_bare(k, scenes[k], ramps[k], folders[k], packings[k]) for k in range(spec.replicas)]
    if spec.relative:  # each replica's stresses come from its own ramp: the ramps first
        info.update(run_jobs([p.job(p.runs[0]) for p in bare]))
    rest: dict[int, FlowThreshold] = {}
    arrest: dict[int, ArrestThreshold] = {}
    log = _say if progress else None
    if spec.by_sigma_D:  # the levels are fractions of each replica's sigma_D_arrest: both thresholds first
        thresholds_first = [replace(p, spec=spec) for p in bare]
        rest = measure_flow_thresholds(thresholds_first, spec, run_jobs, info, log=log)
        arrest = measure_arrest_thresholds(thresholds_first, spec, rest, run_jobs, info, log=log)
    plans = [_plan_replica(p, spec, arrest.get(p.index)) for p in bare]
    for p in plans:
        if p.spec is None and progress:  # said now, not only in the report: the replica's other runs will not start
            _say(f"replica r{p.index:02d} has no plan: {p.why}")
    if spec.segmented:  # a rerun continues every record from the length it reached
        plans = [replace(p, runs=lengths.adopt_lengths(p.runs, p.spec, p.run_dir)) if p.spec is not None
                 else p for p in plans]
    planned = lengths.waves([(p, r) for p in plans for r in p.runs
                             if not (spec.relative and r.name == ramps[p.index].name)])
    # where runs stop once decided the holds go a wave first, and the probes, which need only the holds, run
    # their first wave beside the modulated runs; otherwise everything runs before the probes
    beside = planned.pop() if len(planned) > 1 else []
    for jobs in planned:
        info.update(run_jobs(jobs))
    if spec.by_sigma_D:
        if beside:
            info.update(run_jobs(beside))
    else:
        rest = measure_flow_thresholds(plans, spec, run_jobs, info, log=log, alongside=beside)
        arrest = measure_arrest_thresholds(plans, spec, rest, run_jobs, info, log=log)
    if spec.segmented:
        done = lengths.lengthen_until_decided([p for p in plans if p.spec is not None], run_jobs, info,
                                              log=_say if progress else None)
        for rep in done:
            plans[rep.index] = rep
    wall = time.perf_counter() - t0
    costs = [replica_cost(p, info) for p in plans]
    t_analysis = time.perf_counter()
    tasks = {p.index: AnalysisTask(p.scene, p.spec, p.runs, folders[p.index],
                                   {r.name: info[p.prefix + r.name] for r in p.runs}, wall, figure_formats,
                                   rest.get(p.index), arrest.get(p.index)) for p in plans if p.spec is not None}
    results = _analyse_all(tasks, workers=1 if scheduler else workers, progress=progress)
    analysis_wall = time.perf_counter() - t_analysis
    outcomes = [ReplicaOutcome(p.index, seeds[p.index], None, float("nan"), p.why) if p.spec is None
                else ReplicaOutcome(p.index, seeds[p.index], results[p.index], inphase_modulus(results[p.index]))
                for p in plans]
    agg = aggregate(spec, outcomes)
    # on a cluster the workers are the scheduler's, not ours to count
    timing = {"wall_s": time.perf_counter() - t0, "analysis_wall_s": analysis_wall,
              "workers": None if scheduler else max(1, workers or os.cpu_count() or 1)}
    return write_replicated(sc, agg, info, out, wall_s=wall, figure_formats=figure_formats, costs=costs,
                            timing=timing)


def replica_cost(rep: Replica, info: dict[str, RunInfo]) -> cost.ReplicaCost:
    """The cost of every record this study ran (or reused) in one replica, probes included, from the records."""
    names = [k[len(rep.prefix):] for k in info if k.startswith(rep.prefix)]
    return cost.replica_cost(rep.index, rep.runs, names, rep.run_dir, planned=rep.spec is not None)


@dataclass(frozen=True)
class AnalysisTask:
    """What one replica's analysis needs (picklable: it goes to a worker process).

    ``info`` maps each run's own name to its :class:`RunInfo`; ``wall`` is the
    study's wall time so far (s); ``figure_formats`` as
    :func:`~vane_dem.study.products.per_replica.write_all` takes them; ``flow_threshold``
    the replica's measured sigma_D (None without probes), ``arrest_threshold``
    its sigma_D_arrest (None without drops).
    """

    scene: scene_mod.Scene
    spec: StudySpec
    runs: list[RunSpec]
    folder: Path
    info: dict[str, RunInfo]
    wall: float
    figure_formats: tuple[str, ...]
    flow_threshold: FlowThreshold | None = None
    arrest_threshold: ArrestThreshold | None = None


def analyse_replica(task: AnalysisTask):
    """One replica analysed as a one-packing study and its products written to its folder; its results."""
    res = analyse(task.scene, task.spec, task.runs, task.folder / "runs", task.info, runs_wall_s=task.wall,
                  flow_threshold=task.flow_threshold, arrest_threshold=task.arrest_threshold)
    write_all(res, task.folder, figure_formats=task.figure_formats)
    return res


def _analyse_all(tasks: dict[int, AnalysisTask], *, workers: int | None, progress: bool) -> dict:
    """:func:`analyse_replica` for every replica: on local processes when there are several cores and replicas.

    Each replica's fits are independent and take minutes on long records, so
    they go to spawned processes like the runs (results come back pickled);
    one worker, or a study on a Dask cluster, analyses here one after another.
    """
    n = max(1, min(workers or os.cpu_count() or 1, len(tasks)))
    if progress:
        _say(f"analysing {len(tasks)} replicas ({n} at a time)")
    if n == 1:
        return {k: analyse_replica(t) for k, t in tasks.items()}
    with local_pool(n, fresh=False) as ex:
        futs = {k: ex.submit(analyse_replica, t) for k, t in tasks.items()}
        return {k: f.result() for k, f in futs.items()}


def check_out(out: Path) -> None:
    """Refuse an output folder that cannot be written, or that a newer vane_dem wrote, before anything runs.

    Raises
    ------
    InputError
        The folder cannot be written.
    NewerLayoutError
        Its summary.json (or a replica's) has a newer major layout: it is left as it is.
    """
    try:
        storage.check_writable(out / "summary.json")
    except OSError as exc:
        raise InputError("--out", str(out), f"cannot write there ({exc})") from None
    for summary in [out / "summary.json", *sorted(out.glob("replicas/r*/summary.json"))]:
        try:
            version = json.loads(summary.read_text(encoding="utf-8")).get("layout_version")
        except (OSError, ValueError, AttributeError, RecursionError):
            continue  # absent or unreadable: written anew
        with contextlib.suppress(InputError):  # only a newer layout is refused here
            schema.check_version(summary.parent, version)
