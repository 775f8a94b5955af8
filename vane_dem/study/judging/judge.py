"""The one judge: the state of a modulated run, and whether a point over replicas is decided.

Every part of a study that asks "is this run decided?" asks here: the
early-stop rule while a run runs (:mod:`vane_dem.study.running.early_stop`), the lengthening of
undecided runs between waves (:mod:`vane_dem.study.running.lengths`), the aggregation over
replicas (:mod:`vane_dem.study.over_replicas.aggregate`), and the cost table's "decided point"
(:func:`point_decided`, written into ``summary.json``).  Change how a run is
judged here, and every one of them changes with it.

A run's state is one of :data:`vane_dem.measure.replicas.STATES`:

* ``flowing``: the packing yielded; told by the run's typed outcome
  (:attr:`vane_dem.status.Outcome.flowed`: its stop strain reached,
  or the vane ran away), never by a word in a message;
* ``drifting``: steady linear creep beyond the same replica's unmodulated
  hold over the same window, its excess drift known to ``run_target_ci``;
* ``arrested``: a drift consistent with the hold's (its noise floor);
* ``undecided``: more periods needed (or no finite estimate).

Pure functions of measurements; SI units (strain rates in 1/s).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Mapping, Sequence

from ...measure.replicas import LEVEL, Interval, RunState
from ...status import Outcome
from ..per_replica.results import ModulatedPoint
from ..specify.spec import StudySpec

_NO_DRIFT = Interval(math.nan, math.nan, math.nan)


def against_hold(drift: float, drift_ci: tuple[float, float], floor: float, floor_ci: tuple[float, float], *,
                 linear: bool, flowed: bool, target: float = 0.3) -> RunState:
    """The state of a modulated run from its drift and its own replica's unmodulated hold over the same window.

    Parameters
    ----------
    drift, drift_ci : float, (float, float)
        gamma_dot_inf of the modulated run and its within-run interval, 1/s.
    floor, floor_ci : float, (float, float)
        The hold's mean strain rate over the same window and its interval, 1/s.
    linear : bool
        A steady linear-creep window was detected.
    flowed : bool
        The run yielded (its outcome's :attr:`~vane_dem.status.Outcome.flowed`).
    target : float
        Largest relative half-width of a drifting run's excess drift.
    """
    half = math.hypot(0.5 * (drift_ci[1] - drift_ci[0]), 0.5 * (floor_ci[1] - floor_ci[0]))
    ex = drift - floor
    excess = Interval(ex, ex - half, ex + half, LEVEL, 1, "modulated minus hold drift, within-run intervals combined")
    if flowed:
        return RunState("flowing", excess, "the packing yielded during the modulation")
    if not all(math.isfinite(v) for v in (drift, floor, half)):
        return RunState("undecided", excess, "no finite drift estimate")
    floor_scale = max(abs(floor), 0.5 * (floor_ci[1] - floor_ci[0]))
    if excess.lo > 0:
        if not linear:
            return RunState("undecided", excess, "drift beyond the hold's but no steady linear creep yet")
        if half > target * ex:
            return RunState("undecided", excess, f"drift resolved but its interval is +-{100 * half / ex:.0f} % "
                                                 f"(target {100 * target:.0f} %)")
        return RunState("drifting", excess, "steady linear creep beyond the unmodulated hold's")
    if excess.hi <= floor_scale:
        return RunState("arrested", excess, "drift consistent with the unmodulated hold (its noise floor)")
    return RunState("undecided", excess, "interval too wide to tell a drift from the hold's noise floor")


def run_state(spec: StudySpec, p: ModulatedPoint) -> RunState:
    """The state of one measured modulated run against the hold at its sigma0 over the same window."""
    if p.drift is None:
        if p.outcome is not None and p.outcome.flowed:
            return RunState("flowing", _NO_DRIFT, "the vane ran away: yield" if p.outcome is Outcome.RUNAWAY
                            else "the packing yielded")
        return RunState("undecided", _NO_DRIFT, p.reason or "no record")
    base = p.creep_baseline
    floor, floor_ci = (0.0, (0.0, 0.0)) if base is None else (base.gamma_dot_inf, base.ci)
    state = against_hold(p.drift.gamma_dot_inf, p.drift.ci, floor, floor_ci, linear=p.drift.linear, flowed=False,
                         target=spec.run_target)
    if p.baseline_held_to is None:
        return state
    # said with the state: the run was judged past its hold's end (the hold at rest, its strain carried on)
    return replace(state, why=f"{state.why}; judged against its hold at rest from t = {p.baseline_held_to:.4g} s, "
                              f"carried on")


def decided(state: RunState) -> bool:
    """A run is decided once it is drifting, arrested or flowing."""
    return state.state != "undecided"


def relative_half_width(estimate: float | None, ci: Sequence[float | None] | None) -> float | None:
    """(hi - lo) / (2 estimate) of an interval, or None where it is not given (the target's measure)."""
    if estimate is None or ci is None or None in tuple(ci) or not estimate > 0:
        return None
    lo, hi = ci
    return (hi - lo) / (2.0 * estimate)


def point_decided(states: Mapping[str, int], n_replicas: int, gmean: float | None,
                  gmean_ci: Sequence[float | None] | None, target: float) -> bool:
    """A point is decided when every replica's run is decided and its drift is known to +-``target``.

    Decided runs are drifting, arrested or flowing; the drift is the
    geometric mean of the drifting replicas' strain per cycle, its interval
    (none below three drifting replicas) within ``target`` relative
    half-width.  A point where no replica drifts needs no drift interval.
    """
    done = n_replicas - states.get("undecided", 0)
    if n_replicas == 0 or done < n_replicas:
        return False
    if not states.get("drifting", 0):
        return True
    w = relative_half_width(gmean, gmean_ci)
    return w is not None and w <= target
