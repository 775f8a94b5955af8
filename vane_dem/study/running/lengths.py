"""Run length set by the state: lengthen undecided runs a segment at a time (``[study] max_periods`` > 0).

Every modulated run first modulates one segment
(:meth:`~vane_dem.study.specify.spec.StudySpec.segment`: ``modulation_time``, or
``segment_periods`` periods of its own frequency).  After
each wave its state is read against its replica's hold over the same window
(:func:`vane_dem.study.judging.judge.run_state`): ``arrested``, ``drifting``
(a steady linear creep whose excess over the hold is known to
``run_target_ci``), ``flowing``, or ``undecided``.  An undecided run whose next
segment keeps it within ``max_periods`` periods is lengthened by one segment
(:func:`vane_dem.study.specify.plan.lengthen`); the runner extends its record from
the kept final checkpoint, so the earlier segments are never run again.
Where runs stop once decided (``decide_every``), a lengthening wave runs
the holds first, then the runs (:func:`waves`): a run may stop within its
new segment, judged against its hold's new length.
The replica's hold at the same sigma0 is lengthened to the longest of its
modulated runs, so that every run is still compared with the hold over its
own window -- unless the hold ended at rest (:mod:`vane_dem.study.running.rest`):
its strain is then carried on.  The loop ends when nothing is left to lengthen.

A study that is run again picks every record up at the length it reached
(:func:`adopt_lengths`) and carries on from there.  Pure decisions (which
run becomes how long) are separated from the execution, which the caller
passes in (local pool or Dask, like every other wave).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable

from ... import scene as scene_mod
from ... import storage
from ..judging import judge
from ..per_replica.analyse import measure_points, read_records
from ...dem.fork import Fork
from .execute import Job, Start, record_path
from .early_stop import DecidedRule
from ..specify.plan import (ARREST, CREEP, FLOW, MODULATED, PROBE, RunSpec, creep_name, drop_sample, flow_name, fork_sample,
                   lengthen, run_length)
from .rest import RestRule, at_rest
from ..per_replica.results import RunInfo
from ..specify.spec import StudySpec

#: a lengthened run may hold at most max_periods periods, to this relative slack (a float's round-off)
_SLACK = 1e-9


@dataclass(frozen=True)
class Replica:
    """One replica's plan: what its runs and their lengthening need.

    Attributes
    ----------
    scene : Scene
        The replica's scene (its own seed).
    spec : StudySpec
        Resolved for this replica (absolute sigma0).
    runs : list of RunSpec
        Its plan, every run at its current length.
    run_dir : Path
        Folder of its records.
    packing
        What the runner prepared for it.
    prefix : str
        Its key prefix in the study's ``{key: RunInfo}`` (``"r03/"``).
    index : int
        Its index in the study.
    why : str or None
        Why it has no plan (``spec`` is then None and ``runs`` its ramp alone).
    """

    scene: scene_mod.Scene
    spec: StudySpec | None
    runs: list[RunSpec]
    run_dir: Path
    packing: Any
    prefix: str = ""
    index: int = 0
    why: str | None = None

    def job(self, run: RunSpec) -> Job:
        """The execution job of one of its runs, with its stop rule.

        A modulated run gets one where runs stop once decided
        (:class:`~vane_dem.study.running.early_stop.DecidedRule`), a hold or a probe
        where holds end at rest (:class:`~vane_dem.study.running.rest.RestRule`).
        """
        stop = None
        if run.role == MODULATED and self.spec is not None and self.spec.stops_early and not run.full_length:
            hold = self.run_dir / f"{creep_name(run.sigma0)}.h5"
            stop = DecidedRule(run, self.spec, str(hold), self.scene.atwood.waveform)
        elif run.role in (CREEP, PROBE, ARREST) and self.spec is not None and self.spec.rests:
            stop = RestRule.of(run, self.spec)
        return Job(self.prefix + run.name, run, record_path(self.run_dir, run), self.packing, stop, self._start(run))

    def _start(self, run: RunSpec) -> Start | None:
        """With ``[study] fork``: a hold keeps its state at the modulation's start, a modulated run starts there."""
        if self.spec is None or not self.spec.fork or run.role not in (CREEP, MODULATED, FLOW, ARREST):
            return None
        if run.role in (FLOW, ARREST):  # the drop probes of a flow start from its state at the drop
            n = drop_sample(run.scene, run.level)[0]
            return (Start(branch_at=n) if run.role == FLOW
                    else Start(fork=Fork(str(self.run_dir / f"{flow_name(run)}.h5"), n)))
        n = fork_sample(run, self.spec)
        if run.role == CREEP:
            return Start(branch_at=n)
        return Start(fork=Fork(str(self.run_dir / f"{creep_name(run.sigma0)}.h5"), n))


def waves(pairs: list[tuple[Replica, RunSpec]]) -> list[list[Job]]:
    """The jobs of ``(replica, run)`` pairs in the waves they run in.

    Where modulated runs stop once decided, every other run (holds, ramps)
    goes a wave before them, so that each run's stop rule reads its hold's
    complete record; otherwise all in one wave.
    """
    jobs = [rep.job(run) for rep, run in pairs]
    # a full-length run is not judged, but it forks from its hold's branch as the judged ones do
    judged = [isinstance(j.stop, DecidedRule) or run.full_length for j, (_, run) in zip(jobs, pairs)]
    first = [j for j, later in zip(jobs, judged) if not later]
    return [w for w in (first, [j for j, later in zip(jobs, judged) if later]) if w]


def periods(run: RunSpec) -> float:
    """Modulation periods a modulated run holds (0 for the others)."""
    return run.freq * run.scene.protocol.modulation_time if run.role == MODULATED else 0.0


def adopt_lengths(runs: list[RunSpec], spec: StudySpec, run_dir: Path) -> list[RunSpec]:
    """The plan with every hold and modulated run as long as the record already there, where that is longer.

    A record is adopted only when it is exactly the planned scene run longer
    (a study that lengthened it before); anything else is left to the runner.
    """
    out = []
    for run in runs:
        path = record_path(run_dir, run)
        if run.role in (MODULATED, CREEP) and path.is_file():
            run = _as_recorded(run, spec, path)
        out.append(run)
    return out


def _as_recorded(run: RunSpec, spec: StudySpec, path: Path) -> RunSpec:
    try:
        old = storage.read_record(path).meta.get("scene") or {}
        prot = old["protocol"]
        length = float(prot["modulation_time"]) if run.role == MODULATED else float(prot["t_w"]) - spec.t_w
    except (OSError, ValueError, KeyError, TypeError):
        return run
    if not length > run_length(run, spec) + 1e-12:
        return run
    longer = lengthen(run, spec, length)
    return longer if not scene_mod.differences(longer.scene, old) else run


def to_lengthen(rep: Replica, info: dict[str, RunInfo]) -> list[RunSpec]:
    """The runs of one replica that the next wave lengthens: the undecided ones, then their holds.

    Parameters
    ----------
    rep : Replica
    info : dict
        The study's ``{key: RunInfo}`` (a failed run's error explains its state).

    Returns
    -------
    list of RunSpec
        Lengthened copies of the runs to extend (holds included), in plan order.
    """
    spec = rep.spec
    recs = read_records(rep.runs, rep.run_dir)
    mine = {r.name: info[rep.prefix + r.name] for r in rep.runs if rep.prefix + r.name in info}
    points = {p.name: p for p in measure_points(rep.scene, spec, rep.runs, recs, mine)}
    longer: dict[str, RunSpec] = {}
    for run in rep.runs:
        p = points.get(run.name)
        if run.full_length or p is None or p.drift is None or judge.decided(judge.run_state(spec, p)):
            continue  # decided, or failed (a failed run is not made longer), or as long as planned
        new = run_length(run, spec) + spec.segment(run.freq)
        if run.freq * new <= spec.max_periods * (1 + _SLACK):
            longer[run.name] = lengthen(run, spec, new)
    # each hold as long as the longest modulated run at its sigma0, lengthened or not
    need: dict[float, float] = {}
    for run in rep.runs:
        if run.role == MODULATED:
            r = longer.get(run.name, run)
            need[run.sigma0] = max(need.get(run.sigma0, 0.0), run_length(r, spec))
    for run in rep.runs:
        rested = run.name in recs and at_rest(recs[run.name].status)  # at rest it stays so: carried on, not run
        if run.role == CREEP and not rested and run_length(run, spec) < need.get(run.sigma0, 0.0) - 1e-12:
            longer[run.name] = lengthen(run, spec, need[run.sigma0])
    return [longer[r.name] for r in rep.runs if r.name in longer]


def lengthen_until_decided(replicas: list[Replica], execute: Callable[[list[Job]], dict[str, RunInfo]],
                           info: dict[str, RunInfo], *, log: Callable[[str], None] | None = None) -> list[Replica]:
    """Lengthen every replica's undecided runs, wave after wave, until none is left to lengthen.

    Parameters
    ----------
    replicas : list of Replica
        Their plans as they stand (see :func:`adopt_lengths`).
    execute : callable
        Runs a list of :class:`~vane_dem.study.running.execute.Job` (the runner
        extends each record) and returns their ``{key: RunInfo}``.
    info : dict
        The study's ``{key: RunInfo}``, updated in place.
    log : callable, optional
        Gets one line per wave.

    Returns
    -------
    list of Replica
        The replicas with their final plans (every run at the length it ran).
    """
    reps = list(replicas)
    wave = 0
    while True:
        todo = [(rep, run) for rep in reps for run in to_lengthen(rep, info)]
        if not todo:
            return reps
        wave += 1
        if log is not None:
            n_mod = sum(run.role == MODULATED for _, run in todo)
            log(f"lengthening {n_mod} undecided runs and {len(todo) - n_mod} holds by a segment (wave {wave})")
        for jobs in waves(todo):  # holds first where runs stop once decided
            info.update(execute(jobs))
        by_rep: dict[int, dict[str, RunSpec]] = {}
        for rep, run in todo:
            by_rep.setdefault(id(rep), {})[run.name] = run
        reps = [replace(rep, runs=[by_rep.get(id(rep), {}).get(r.name, r) for r in rep.runs]) for rep in reps]
