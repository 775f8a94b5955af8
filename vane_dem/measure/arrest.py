"""The dynamical threshold sigma_D_arrest: the load at which a flowing packing stops, bisected without a fit.

The letter's sigma_D = G sqrt(a / r) is "the dynamical yield threshold": in
the fluidity model it is the stress of the stationary flowing state, the
lowest stress at which a flow, once started, can go on.  From rest the
model's answer is the same stress (:mod:`vane_dem.measure.flow_threshold`:
below it the fluidity decays as 1/t, above it diverges), but a granular
packing need not agree: a packing that has flowed is looser and its
contacts are new, so it may stop at a lower load than the one that set it
moving (hysteresis; the letter's sigma_D = 1240 Pa is 0.54 of its Coulomb
threshold sigma_Y = 2300 Pa).  So it is measured the way it is defined:

1. the prepared packing is loaded in one step to a *flow load* above the
   from-rest threshold -- ``arrest_flow_load`` times the lowest from-rest
   probe that flowed -- and flows for a *flow time*: that is the flow
   history the threshold refers to (its strain and strain rate at the drop
   are recorded);
2. a *drop probe* continues that flow (a fork of the flow run's state,
   :mod:`vane_dem.dem.fork`) with the load stepped down once to a lower load
   (the tank rises: waveform ``drop``, :mod:`vane_dem.dem.drive`) and held;
   it *arrests* when the packing comes to rest
   (:class:`vane_dem.study.running.rest.RestRule`, counted from the drop), *flows*
   when its strain since the drop passes ``arrest_flow_strain`` (a strain no
   stopping flow reaches: the letter cell stops within 1-4 strain units
   from a flow of 50-100 1/s), or when it threw grains out of the cell while
   still flowing undiminished (:func:`failed_drop_state`), and is otherwise
   judged by its strain rate's decay as a from-rest probe is
   (:func:`~vane_dem.measure.flow_threshold.probe_state`);
3. the drops bisect, in log stress, between ``arrest_bracket`` times the
   flow load (assumed to arrest) and the flow load itself (which flowed:
   the flow run shows it); the geometric midpoint of the highest drop that
   arrested and the lowest that flowed is sigma_D_arrest.

Each further flow time is a second flow history on the same packing, its
own bisection: the paired ratio of the two answers says whether the
threshold hangs on the history.  The runs after it start from the
prepared packing, as the study's runs always do.

Pure functions and frozen records; stresses in Pa, strains dimensionless, times in s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..status import outcome
from .flow_threshold import FlowThreshold


@dataclass(frozen=True)
class FlowHistory:
    """The flow a set of drop probes starts from.

    Attributes
    ----------
    load : float
        The flow load, Pa.
    time : float
        How long the packing flowed before the drop, s (from the end of the load).
    strain : float
        Its strain at the drop.
    rate : float
        Its mean strain rate over the last tenth of the flow, 1/s.
    flowed : bool
        Whether it flowed: its strain rate at the drop is positive and at
        least its mean rate since the load (a flow goes on or speeds up; a
        load that arrests decays).  Without a flow there is nothing to stop.
    """

    load: float
    time: float
    strain: float = math.nan
    rate: float = math.nan
    flowed: bool = False

    def as_dict(self) -> dict[str, Any]:
        return {"load": self.load, "time": self.time, "strain": self.strain, "rate": self.rate,
                "flowed": self.flowed, "units": {"load": "Pa", "time": "s", "strain": "1", "rate": "1/s"}}


def flow_history(load: float, flow_time: float, t_load: float, t: Any, gamma: Any, status: str | None) -> FlowHistory:
    """The history a flow run gave, from its record (``t`` s and ``gamma`` up to the drop at ``t_load + flow_time``).

    A record that is not complete gives no history (a vane that ran away
    leaves no state to drop from).
    """
    t = np.asarray(t, dtype=float)
    g = np.asarray(gamma, dtype=float)
    t_drop = t_load + flow_time
    upto = t <= t_drop + 1e-12
    if status is None or not outcome(status).complete or upto.sum() < 4:
        return FlowHistory(load, flow_time)
    t, g = t[upto], g[upto]
    tail = t >= t_drop - 0.1 * flow_time
    if tail.sum() < 2:
        tail = np.zeros_like(tail)
        tail[-2:] = True
    rate = float(np.polyfit(t[tail], g[tail], 1)[0])
    strain = float(g[-1])
    mean = (strain - float(np.interp(t_load, t, g))) / max(t[-1] - t_load, 1e-300)
    return FlowHistory(load, flow_time, strain, rate, bool(rate > 0 and rate >= mean))


#: a failed drop probe's record since the drop needs this many samples to say that it kept flowing
MIN_FAILED_SAMPLES = 8


def failed_drop_state(t: Any, gamma: Any, t_drop: float) -> str:
    """The fate of a drop probe whose run failed after the drop (grains lost over the rim, say): ``flows`` or ``undecided``.

    A packing that flows fast enough at the dropped load throws grains out
    of the cell, and LAMMPS stops the run; its record keeps the samples so
    far.  It *flowed* when the strain rate over the second half of its
    samples since the drop is positive and at least half that over the
    first half (a stopping flow decelerates from the drop on: the letter
    cell's stops took 20-65 ms from 50-100 1/s), over at least
    :data:`MIN_FAILED_SAMPLES` samples; anything else decided nothing.
    """
    t = np.asarray(t, dtype=float)
    g = np.asarray(gamma, dtype=float)
    after = t > t_drop
    if after.sum() < MIN_FAILED_SAMPLES:
        return "undecided"
    ta, ga = t[after], g[after]
    h = len(ta) // 2
    r1 = float(np.polyfit(ta[:h], ga[:h], 1)[0])
    r2 = float(np.polyfit(ta[h:], ga[h:], 1)[0])
    return "flows" if r2 > 0 and r1 > 0 and r2 >= 0.5 * r1 else "undecided"


@dataclass(frozen=True)
class ArrestThreshold:
    """A packing's dynamical threshold, from flow: one bisection per flow history.

    Attributes
    ----------
    histories : tuple of FlowHistory
        The flows, in the order of ``arrest_flow_times``.
    bisections : tuple of FlowThreshold
        Each history's drops (:class:`~vane_dem.measure.flow_threshold.FlowThreshold`:
        value, bracket, probes, reason).
    """

    histories: tuple[FlowHistory, ...] = field(default=())
    bisections: tuple[FlowThreshold, ...] = field(default=())

    @property
    def value(self) -> float:
        """sigma_D_arrest (Pa): the first history's bisection; NaN where it has none."""
        return self.bisections[0].value if self.bisections else math.nan

    @property
    def main(self) -> FlowThreshold | None:
        return self.bisections[0] if self.bisections else None

    def history_ratio(self) -> float:
        """The last history's threshold over the first's (1: it does not hang on the flow); NaN without two."""
        if len(self.bisections) < 2:
            return math.nan
        a, b = self.bisections[0].value, self.bisections[-1].value
        return b / a if math.isfinite(a) and math.isfinite(b) and a > 0 else math.nan

    def as_dict(self) -> dict[str, Any]:
        """As summary.json holds it."""
        main = self.main
        return {"value": self.value, "ci": None if main is None else [main.lo, main.hi], "units": "Pa",
                "method": "the load at which a flowing packing stops: the packing flows at the flow load for the "
                          "flow time, then the load drops once (the tank rises) and is held; bisection in log stress "
                          "between drops that came to rest and drops that kept flowing (strain since the drop past "
                          "arrest_flow_strain, or a strain rate that does not decay, or a run that lost grains while "
                          "still flowing undiminished); the value is the geometric "
                          "midpoint of the first flow history's bracket, ci that bracket",
                "reason": None if main is None else main.reason,
                "histories": [{**h.as_dict(), "sigma_D_arrest": b.value, "ci": [b.lo, b.hi],
                               "probes": [{"sigma": p.sigma, "state": p.state} for p in b.probes], "reason": b.reason}
                              for h, b in zip(self.histories, self.bisections)],
                "history_ratio": self.history_ratio()}


def letter_threshold(rest: FlowThreshold | None, arrest: ArrestThreshold | None) -> float | None:
    """The sigma_D the letter's formula takes (Pa): the dynamical one, sigma_D_arrest, where measured, else from rest.

    The letter's sigma_D = G sqrt(a / r) is the stress of the stationary
    flowing state, below which a flow stops (docs/thresholds.md): what the
    drops from flow measure.  The from-rest bisection measures the load that
    starts a flow; the fluidity model makes the two one, a packing need not.
    """
    if arrest is not None and math.isfinite(arrest.value):
        return arrest.value
    return rest.value if rest is not None else None
