"""The flow threshold of a packing measured without a fit: bisection on constant loads that arrest or flow.

In the fluidity model sigma_D = G sqrt(a/r) is the stress that separates two
fates of a constant load: below it the fluidity decays as 1/t, so the strain
rate does too and the strain creeps logarithmically to arrest; above it the
fluidity diverges in a finite time and the packing flows.  At sigma_D itself
the fluidity stays constant.  So sigma_D is measured on the packing itself
by holds ("probes"): each loads the prepared packing to sigma as the study's
holds are loaded and holds it as long as they hold.  A probe *flows* when
its strain rate does not decay -- its log-log slope against the time since
the load, between the two halves (in log time) of the hold after the load's
ringing, is above -1/2, halfway between arrest (-1) and the threshold (0)
-- or when it passes ``flow_strain`` (a strain no arrested hold reaches: the
run stops there) or runs away; it *arrests* otherwise.  A strain threshold
alone cannot tell them apart: a step load's transient strains a small
packing by more than the static threshold's 1 % before it arrests.  Bisection between an arrested and a flowing probe
narrows the threshold to an interval; its geometric midpoint is the
measurement (the bracket is halved in log stress: a wide bracket, a factor
16 around the static threshold, costs a few probes more, not a guess of
where sigma_D lies) and the interval's factor its resolution.  No model is fitted; the model's claim that
such a sharp boundary exists is what the probes test (a probe that neither
arrests nor flows, e.g. a failed run, ends the bisection and says so).

Pure functions and frozen records; stresses in Pa, strains dimensionless.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..status import Outcome, outcome

#: the two fates of a probe, and a probe that decided nothing
FLOWS, ARRESTS, UNDECIDED = "flows", "arrests", "undecided"


def at_rest(status: str | None) -> bool:
    """Whether a record's status says that the hold ended because its packing was at rest (it arrested)."""
    return outcome(status) is Outcome.AT_REST


#: the strain rate's log-log slope in time that separates the fates: arrest -1, the threshold 0
FLOW_SLOPE = -0.5


def _rate(t: np.ndarray, g: np.ndarray) -> tuple[float, float]:
    """Least-squares strain rate over the samples (1/s) and its standard error: every sample counts."""
    if t.size < 3:
        return math.nan, math.nan
    rate, c = np.polyfit(t, g, 1)
    resid = g - (rate * t + c)
    se = math.sqrt(float(resid @ resid) / (t.size - 2) / float(((t - t.mean()) ** 2).sum()))
    return float(rate), se


def rate_slope(t: Any, gamma: Any, t_load: float, t_start: float) -> float:
    """The strain rate's log-log slope against the time since the load (``t_load``, s), from ``t_start`` on.

    The hold from ``t_start`` to its end is split at its geometric midpoint
    (in time since the load); the least-squares rate over each half gives the
    slope between them.  -inf when the second half's rate is not resolved
    above zero (two standard errors: nothing moves, arrest), +inf when only
    the first's is not (it started moving), NaN without two halves of three
    samples or more.
    """
    t = np.asarray(t, dtype=float)
    g = np.asarray(gamma, dtype=float)
    a, e = t_start - t_load, (t[-1] - t_load if t.size else math.nan)
    if not (a > 0 and e > 2 * a):
        return math.nan
    m = math.sqrt(a * e)
    first, second = (t >= a + t_load) & (t <= m + t_load), (t >= m + t_load)
    (r1, _), (r2, se2) = _rate(t[first], g[first]), _rate(t[second], g[second])
    if math.isnan(r1) or math.isnan(r2):
        return math.nan
    tiny = 1e-9 * max(1.0, float(np.abs(g).max())) / (e - a)  # below rounding: nothing moves
    if r2 <= max(2 * se2, tiny):
        return -math.inf
    if r1 <= tiny:
        return math.inf
    return math.log(r2 / r1) / math.log(math.sqrt(m * e) / math.sqrt(a * m))


def probe_state(status: str | None, t: Any = None, gamma: Any = None, *, t_load: float = 0.0,
                t_start: float = 0.0) -> str:
    """The fate of one probe from its record: ``flows``, ``arrests`` or ``undecided``.

    Parameters
    ----------
    status : str or None
        The record's status (None: no record).  A hold ended at rest
        (:func:`at_rest`) arrested.  A run stopped at its stop
        strain (``complete (stopped: ...)``, the flow strain) flowed; one
        that ran away (the runaway guard) flowed too.
    t, gamma : array-like, optional
        The record's time (s) and strain: a complete record flowed when its
        :func:`rate_slope` is above :data:`FLOW_SLOPE`.
    t_load, t_start : float
        When the load was complete, and when the hold's ringing is over (s).
    """
    if status is None:
        return UNDECIDED
    if at_rest(status):  # ended at rest (:mod:`vane_dem.study.running.rest`): nothing moved over a whole window
        return ARRESTS
    end = outcome(status)
    if end.flowed:
        return FLOWS
    if not end.complete:
        return UNDECIDED
    slope = rate_slope(t if t is not None else (), gamma if gamma is not None else (), t_load, t_start)
    if math.isnan(slope):
        return UNDECIDED
    return FLOWS if slope > FLOW_SLOPE else ARRESTS


@dataclass(frozen=True)
class Probe:
    """One constant load (Pa) and its fate."""

    sigma: float
    state: str


@dataclass(frozen=True)
class Bracket:
    """Where the flow threshold lies after the probes so far (Pa).

    ``lo`` is the highest load known (or assumed, ``lo_tested`` False) to
    arrest, ``hi`` the lowest known (or assumed) to flow.
    """

    lo: float
    hi: float
    lo_tested: bool = False
    hi_tested: bool = False
    probes: tuple[Probe, ...] = ()
    stopped: str | None = None

    @property
    def next_sigma(self) -> float:
        """The next probe's load: the bracket's geometric midpoint."""
        return math.sqrt(self.lo * self.hi)

    def after(self, probe: Probe) -> Bracket:
        """The bracket once ``probe`` is known (an undecided probe stops the bisection)."""
        probes = self.probes + (probe,)
        if probe.state == FLOWS:
            return replace(self, hi=probe.sigma, hi_tested=True, probes=probes)
        if probe.state == ARRESTS:
            return replace(self, lo=probe.sigma, lo_tested=True, probes=probes)
        return replace(self, probes=probes, stopped=f"the probe at {probe.sigma:.4g} Pa decided nothing")

    def result(self) -> FlowThreshold:
        """The measurement the probes give: the midpoint, the bracket, or why there is none."""
        if not self.probes:
            return FlowThreshold(math.nan, self.lo, self.hi, (), self.stopped or "no probe ran")
        reason = self.stopped
        if reason is None and not self.hi_tested:
            reason = f"every probe arrested: sigma_D is above {self.lo:.4g} Pa (the bracket's top was never reached)"
        elif reason is None and not self.lo_tested:
            reason = f"every probe flowed: sigma_D is below {self.hi:.4g} Pa (the bracket's bottom was never reached)"
        value = math.sqrt(self.lo * self.hi) if self.lo_tested and self.hi_tested else math.nan
        return FlowThreshold(value, self.lo, self.hi, self.probes, reason)


@dataclass(frozen=True)
class FlowThreshold:
    """A packing's measured flow threshold (the model's sigma_D), Pa.

    Attributes
    ----------
    value : float
        The bracket's geometric midpoint; NaN unless one probe arrested and one flowed.
    lo, hi : float
        The highest arrested and lowest flowing loads (where untested, the
        bracket's assumed ends), Pa.
    probes : tuple of Probe
        Every probe in the order it ran.
    reason : str or None
        Why ``value`` is NaN, or what limits it.
    """

    value: float
    lo: float
    hi: float
    probes: tuple[Probe, ...] = field(default=())
    reason: str | None = None

    @property
    def factor(self) -> float:
        """The measurement's resolution: ``value`` is within this factor of the threshold (sqrt(hi / lo))."""
        return math.sqrt(self.hi / self.lo)

    def as_dict(self) -> dict[str, Any]:
        """As summary.json holds it (``value`` NaN becomes null there)."""
        return {"value": self.value, "ci": [self.lo, self.hi], "units": "Pa",
                "method": "bisection on constant loads held from the prepared packing, as long as the study's holds: "
                          "the geometric midpoint between the highest that arrested and the lowest that flowed (a strain "
                          "rate that does not decay, log-log slope in time above -1/2, or a strain past the flow "
                          "strain); the study's own holds count where they fall inside; ci is that bracket",
                "probes": [{"sigma": p.sigma, "state": p.state} for p in self.probes], "reason": self.reason}


def bisect(fate, lo: float, hi: float, n: int) -> FlowThreshold:
    """The flow threshold from ``n`` probes in ``[lo, hi]`` (Pa); ``fate(sigma)`` gives a probe's state.

    The study runs the same bisection in waves over its replicas
    (:meth:`Bracket.after` one probe at a time); this is its sequential form.
    """
    b = Bracket(lo, hi)
    for _ in range(n):
        if b.stopped is not None:
            break
        s = b.next_sigma
        b = b.after(Probe(s, fate(s)))
    return b.result()
