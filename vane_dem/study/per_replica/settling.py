"""What the fluidity model's own transient says of a run's drift windows: the theory's side of ``drift_settled``.

The secular-drift scenario's drift is not there at once: from the hold's
state (a small fluidity, decaying as 1/t) the modulation's rejuvenation
stacks up over the slow time T_obs, so the strain per period grows to its
steady value.  This integrates the simple model (exactly, by Magnus steps:
:func:`vane_dem.fluidity.riccati.integrate_simple`) through the run's own
modulation from the hold's state at the modulation's start -- the fluidity
the hold's creep rate implies, f = G gamma_dot_hold / sigma0 (the Maxwell
balance of a constant stress), gamma_dot_hold from its logarithmic creep
c1 / (t - t_load) -- with the replica's lock-in G, the letter's threshold
(measured) and the fit's a, and measures the model's strain over the same
windows as the run's (:mod:`vane_dem.measure.drift_course`).

Pure; SI units (Pa, Hz, 1/s).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ...fluidity import riccati, stress
from ...fluidity.models import SimpleModel
from ...measure import drift_course
from ..specify.plan import RunSpec
from .results import CreepHoldFit, FitFreePoint, ModulatedPoint
from ..specify.spec import StudySpec

#: steps per period of the model's integration (>= 32 for 1e-8, :func:`~vane_dem.fluidity.riccati.integrate_simple`)
STEPS_PER_PERIOD = 32


def hold_fluidity(G: float, sigma0: float, c1: float, t_since_load: float) -> float | None:
    """The hold's fluidity (1/s) from its log-creep rate at ``t_since_load`` (s): G c1 / (t sigma0)."""
    if not all(math.isfinite(x) for x in (G, sigma0, c1, t_since_load)) or t_since_load <= 0 or sigma0 <= 0:
        return None
    return max(G * c1 / (t_since_load * sigma0), 0.0)


def model_windows(G: float, a: float, sigma_D: float, sigma0: float, delta: float, freq: float, f_start: float,
                  n_periods: int) -> tuple[tuple[int, int, float], ...]:
    """The model's elastic drift (strain per period over delta / G) over the windows of a run of ``n_periods``.

    Empty where the model cannot say (an input missing, sigma0 not below
    sigma_D, or the model flows before the run's end).
    """
    if not all(x is not None and math.isfinite(x) and x > 0 for x in (G, a, sigma_D, sigma0, delta, freq)):
        return ()
    if f_start is None or not math.isfinite(f_start) or sigma0 >= sigma_D:
        return ()
    period = 1.0 / freq
    t = period * np.arange(1, n_periods * STEPS_PER_PERIOD + 1) / STEPS_PER_PERIOD
    tr = riccati.integrate_simple(SimpleModel.from_threshold(G, a, sigma_D), stress.Triangle(sigma0, delta, freq), t,
                                  f_start, t_start=0.0, max_step=period / STEPS_PER_PERIOD)
    if tr.blowup_time is not None or len(tr.t) < len(t):
        return ()
    wins = drift_course.drift_windows(np.concatenate([[0.0], tr.t]), np.concatenate([[0.0], tr.gamma]), 0.0, period)
    return tuple((w.start, w.end, w.strain_per_period / (delta / G)) for w in wins)


def with_model_windows(free: tuple[FitFreePoint, ...], points: tuple[ModulatedPoint, ...], runs: list[RunSpec],
                       creeps: tuple[CreepHoldFit, ...], spec: StudySpec, G: float | None, a: float | None,
                       sigma_D: float) -> tuple[FitFreePoint, ...]:
    """The fit-free points, each full-length run's with the model's own drift windows from its hold's state.

    :func:`vane_dem.study.per_replica.settling.model_windows`: the simple model from the
    fluidity the hold's creep rate implies at the modulation's start, with
    the lock-in ``G`` (Pa), the fit's ``a`` and the letter's ``sigma_D`` (Pa).
    """
    full = {r.name for r in runs if r.full_length}
    holds = {c.sigma0: c for c in creeps}
    out = []
    for ff, p in zip(free, points):
        hold = holds.get(p.sigma0)
        if ff.name in full and p.complete and hold is not None and G and a:
            f_m = hold_fluidity(G, p.sigma0, hold.log_creep.c1, spec.t_w)
            delta = p.delta_recorded or p.delta
            n = max((w.end for w in p.windows), default=0)
            ff = replace(ff, model_windows=model_windows(G, a, sigma_D, p.sigma0, delta, p.freq, f_m, n))
        out.append(ff)
    return tuple(out)
