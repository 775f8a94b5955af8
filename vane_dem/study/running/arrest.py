"""Each replica's dynamical threshold sigma_D_arrest, measured in waves over the replicas (:mod:`vane_dem.measure.arrest`).

One wave runs every replica's flow runs (one per ``arrest_flow_times``);
each later wave runs one drop probe per replica and flow history still
bisecting, forked from its flow run's state at the drop.  The drop loads
follow from the probes before them (:class:`~vane_dem.measure.flow_threshold.Bracket`),
so a rerun finds the same loads and reuses their records.
"""

from __future__ import annotations

import math
from typing import Callable

from ... import storage
from ...status import Outcome, outcome
from ...measure.arrest import ArrestThreshold, FlowHistory, failed_drop_state, flow_history
from ...measure.flow_threshold import FLOWS, UNDECIDED, Bracket, FlowThreshold, Probe, probe_state
from .execute import record_path
from .lengths import Replica
from ..specify.plan import RunSpec, arrest_run, drop_sample, flow_run
from ..per_replica.results import RunInfo
from ..specify.spec import StudySpec


def _read(rep: Replica, run: RunSpec):
    try:
        return storage.read_record(record_path(rep.run_dir, run))
    except (OSError, ValueError, KeyError):
        return None


def probe_fate(rep: Replica, run: RunSpec, spec: StudySpec, info: dict[str, RunInfo], t_load: float, *,
               dropped: bool = False) -> str:
    """Whether a probe's load (held from ``t_load``, s) flowed or arrested, from its record or its run's error.

    A from-rest probe (or a hold) is held from the end of its load, a drop
    probe (``dropped``) from its drop; the load's ringing lasts ``fit_skip``.
    Without a record a runaway vane flowed and any other failure decided
    nothing; a drop whose engine failed after it (grains thrown out) is
    judged on the samples it kept (:func:`~vane_dem.measure.arrest.failed_drop_state`).
    """
    rec = _read(rep, run)
    if rec is None:
        err = info.get(rep.prefix + run.name)
        return FLOWS if err is not None and err.outcome is not None and err.outcome.flowed else UNDECIDED
    t, g = rec.timeseries.get("time"), rec.timeseries.get("gamma")
    if dropped and rec.status is not None and outcome(rec.status) is Outcome.FAILED and t is not None:
        return failed_drop_state(t, g, t_load)
    return probe_state(rec.status, t, g, t_load=t_load, t_start=t_load + spec.fit_skip)


def _history(rep: Replica, run: RunSpec, spec: StudySpec) -> FlowHistory:
    rec = _read(rep, run)
    t_w = drop_sample(run.scene, run.level)[1]
    if rec is None:
        return FlowHistory(run.sigma0, run.level)
    return flow_history(run.sigma0, t_w, run.scene.ramp_time, rec.timeseries.get("time"), rec.timeseries.get("gamma"),
                        rec.status)


def measure_arrest_thresholds(plans: list[Replica], spec: StudySpec, rest: dict[int, FlowThreshold],
                              run_jobs: Callable, info: dict[str, RunInfo], *, log=None) -> dict[int, ArrestThreshold]:
    """Each planned replica's sigma_D_arrest (Pa), from the from-rest thresholds ``rest``; empty without drops.

    The flow load is ``arrest_flow_load`` times the from-rest bracket's top
    (its lowest flowing probe, or, where none flowed, the bracket's assumed
    top); the flow run itself shows whether it flowed.  A replica without a
    from-rest bracket has no measurement (its reason says why).
    """
    if spec.arrest_probes <= 0:
        return {}
    flows: dict[tuple[int, int], RunSpec] = {}
    why: dict[int, str] = {}
    for p in plans:
        r = rest.get(p.index)
        if p.spec is None:
            continue
        if r is None or not math.isfinite(r.hi):
            why[p.index] = "no from-rest bracket (no sigma_Y): there is no flow load to start from"
            continue
        load = spec.arrest_flow_load * r.hi
        for h, t in enumerate(spec.arrest_flow_times):
            flows[p.index, h] = flow_run(p.scene, spec, load, t)
    by_index = {p.index: p for p in plans}
    if flows:
        if log is not None:
            log(f"measuring sigma_D_arrest: {len(flows)} flow runs")
        info.update(run_jobs([by_index[k].job(r) for (k, _), r in flows.items()]))
    histories = {key: _history(by_index[key[0]], r, spec) for key, r in flows.items()}
    brackets: dict[tuple[int, int], Bracket] = {}
    for key, r in flows.items():
        hist = histories[key]
        b = Bracket(spec.arrest_bracket * r.sigma0, r.sigma0, hi_tested=hist.flowed)
        if not hist.flowed:
            ran = info.get(by_index[key[0]].prefix + r.name)
            cause = (f"the flow run failed ({ran.error})" if ran is not None and ran.error
                     else f"it did not flow (strain {hist.strain:.3g} at the drop, rate {hist.rate:.3g} 1/s)")
            b = Bracket(b.lo, b.hi, stopped=f"no drops from the flow at {r.sigma0:.4g} Pa for {r.level:g} s: {cause}")
        brackets[key] = b
    for wave in range(spec.arrest_probes):
        todo = {key: arrest_run(flows[key], spec, b.next_sigma, histories[key].strain)
                for key, b in brackets.items() if b.stopped is None}
        if not todo:
            break
        if log is not None:
            log(f"measuring sigma_D_arrest: drop {wave + 1} of {spec.arrest_probes} on {len(todo)} flows")
        info.update(run_jobs([by_index[k].job(r) for (k, _), r in todo.items()]))
        for key, r in todo.items():
            t_drop = r.scene.ramp_time + r.scene.protocol.t_w
            brackets[key] = brackets[key].after(Probe(r.sigma0, probe_fate(by_index[key[0]], r, spec, info, t_drop,
                                                                          dropped=True)))
    out: dict[int, ArrestThreshold] = {}
    for p in plans:
        if p.spec is None:
            continue
        if p.index in why:
            out[p.index] = ArrestThreshold((), (FlowThreshold(math.nan, math.nan, math.nan, (), why[p.index]),))
            continue
        keys = [(p.index, h) for h in range(len(spec.arrest_flow_times))]
        out[p.index] = ArrestThreshold(tuple(histories[k] for k in keys), tuple(brackets[k].result() for k in keys))
    return out

