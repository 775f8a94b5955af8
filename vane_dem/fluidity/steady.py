"""The exact periodic steady state of the full fluidity model under a periodic stress.

The secular-drift formula is leading order in epsilon = delta/sigma_D.  The
true long-time state is the attracting fixed point of the map over one
period; its period means are what a long experiment measures.  Comparing the
two turns the error of the leading-order formula into a number for each
(sigma0/sigma_D, epsilon).

* Simple model: the period map is a Moebius map whose fixed point is an
  eigenvector of a 2x2 matrix (:class:`~vane_dem.fluidity.riccati.PeriodMap`);
  the number of Magnus steps is doubled until two successive period means
  agree to ``tol``.
* General model: the fixed point of the period map in ln f is found by
  Brent's method on ``P(ln f) - ln f``, the map being monotone (a scalar
  ODE's flow preserves order).

Units: fluidity and strain rate in 1/s, viscosity in Pa s.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import brentq

from ..errors import InputError
from . import theory
from .general import period_flow
from .models import GeneralModel, SimpleModel, as_simple
from .riccati import PeriodMap
from .stress import rms_rate

CONVERGED_RTOL = 1e-6  # "converged" for periods_to_converge: within 1e-6 of the steady state


@dataclass(frozen=True)
class SteadyState:
    """Periodic steady state of the fluidity model.

    Attributes
    ----------
    regime : str
        ``"subthreshold"`` when a finite steady fluidity exists, else ``"flow"``.
    f_mean : float or None
        Period mean of the fluidity, 1/s.
    gamma_dot_mean : float or None
        Period mean of the strain rate, 1/s.
    eta : float or None
        sigma0 / gamma_dot_mean, Pa s.
    f_period_start : float or None
        Fluidity at the period start (the fixed point), 1/s.
    multiplier : float or None
        Contraction of the period map at the fixed point (< 1).
    periods_to_converge : int or None
        Periods from ``f0`` until the period-start fluidity is within 1e-6
        (relative) of the fixed point.
    error_estimate : float
        Estimated relative error of ``f_mean``.
    steps : int
        Integration steps per period used (simple model).
    """

    regime: str
    f_mean: float | None
    gamma_dot_mean: float | None
    eta: float | None
    f_period_start: float | None
    multiplier: float | None
    periods_to_converge: int | None
    error_estimate: float
    steps: int

    def as_dict(self) -> dict:
        return asdict(self)


def _mean_stress(history) -> float:
    t = np.linspace(0.0, history.period, 2049)
    return float(np.trapezoid(history.sigma(t), t) / history.period)


def _eta(sigma0: float, gamma_dot_mean: float) -> float | None:
    """sigma0 / mean strain rate, Pa s; None where sigma0 = 0 (no mean drift to divide by)."""
    return float(sigma0 / gamma_dot_mean) if sigma0 != 0 and gamma_dot_mean != 0 else None


def _flow(steps=0) -> SteadyState:
    return SteadyState(theory.FLOW, None, None, None, None, None, None, 0.0, steps)


def steady_state(model, history, *, f0: float = 0.0, tol: float = 1e-10, steps: int = 64, max_steps: int = 1 << 16) -> SteadyState:
    """Exact periodic steady state of ``model`` under the periodic ``history``.

    Parameters
    ----------
    model : SimpleModel or GeneralModel
    history : StressHistory
        Periodic stress (sine, triangle, band noise).
    f0 : float
        Starting fluidity (1/s) for ``periods_to_converge``.
    tol : float
        Target relative accuracy of the period means.
    steps, max_steps : int
        First and largest number of steps per period (simple model).
    """
    if history.period is None:
        raise InputError("history", type(history).__name__, "must be periodic (sine, triangle or noise)")
    if not (math.isfinite(f0) and f0 >= 0):
        raise InputError("f0", f0, "must be finite and >= 0")
    simple = as_simple(model)
    if simple is not None:
        return _steady_simple(simple, history, f0, tol, steps, max_steps)
    return _steady_general(model, history, f0, tol)


def _steady_simple(model: SimpleModel, history, f0, tol, steps, max_steps) -> SteadyState:
    prev = None
    while True:
        pm = PeriodMap(model, history, steps)
        fp = pm.fixed_point()
        if not math.isfinite(fp):
            return _flow(steps)
        fm, gm = (x[0] for x in pm.period_means(fp))
        if prev is not None:
            err = abs(fm - prev) / fm
            # 4th-order method: the finer estimate is ~16x better than the difference
            if err / 15.0 < tol or steps >= max_steps:
                break
        prev = fm
        steps *= 2
    mu = pm.multiplier
    n_conv = _periods_to_converge(lambda n: pm.after(n, f0), fp, mu)
    sigma0 = _mean_stress(history)
    return SteadyState(theory.SUBTHRESHOLD, float(fm), float(gm), _eta(sigma0, gm), fp, mu, n_conv, err / 15.0, steps)


def _periods_to_converge(f_after, fp: float, mu: float) -> int:
    """Smallest n with |f_n - fp| <= CONVERGED_RTOL fp, by bisection on the closed-form f_n."""
    def done(n):
        return abs(f_after(n) - fp) <= CONVERGED_RTOL * fp
    if done(0):
        return 0
    hi = 1
    while not done(hi):
        hi *= 2
        if hi > 1 << 62:
            return hi
    lo = hi // 2
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if done(mid) else (mid, hi)
    return hi


def _steady_general(model: GeneralModel, history, f0, tol) -> SteadyState:
    rtol = max(min(tol, 1e-8) * 1e-2, 1e-13)
    sigma0 = _mean_stress(history)
    s0 = sigma0 / model.sigma_D
    if abs(s0) >= 1.0:
        return _flow()
    guess = theory.predict(model.G, model.sigma_D, sigma0, rms_rate(history)).f_star

    def gap(y):
        return math.log(period_flow(model, history, math.exp(y), rtol=rtol)[0]) - y

    y0 = math.log(guess)
    lo, hi = y0 - 1.0, y0 + 1.0
    glo, ghi = gap(lo), gap(hi)
    for _ in range(60):
        if glo > 0 > ghi:
            break
        if glo <= 0:
            lo -= 2.0
            glo = gap(lo)
        if ghi >= 0:
            hi += 2.0
            ghi = gap(hi)
    else:
        # no sign change: the fluidity decays for ever (no finite steady state) or diverges
        return SteadyState("no_steady_state" if ghi < 0 else theory.FLOW, None, None, None, None, None, None, 0.0, 0)
    y_star = brentq(gap, lo, hi, xtol=1e-14, rtol=4 * np.finfo(float).eps)
    fp = math.exp(y_star)
    _, fm, gm = period_flow(model, history, fp, rtol=rtol)
    eps = 1e-6
    mu = 1.0 + (gap(y_star + eps) - gap(y_star - eps)) / (2 * eps)
    n_conv = _iterate_general(model, history, f0 if f0 > 0 else 1e-12, y_star, mu, rtol)
    return SteadyState(theory.SUBTHRESHOLD, fm, gm, _eta(sigma0, gm), fp, mu, n_conv, rtol * 10, 0)


def _iterate_general(model, history, f0, y_star, mu, rtol, max_direct=2000) -> int | None:
    """Periods from f0 to the steady state: direct iteration until close, then the linear tail.

    Near the fixed point the distance shrinks by ``mu`` a period, so once it
    is below 0.1 in ln f the remaining count is ``log(1e-6 / d) / log(mu)``.
    """
    y = math.log(f0)
    target = math.log1p(CONVERGED_RTOL)
    for n in range(max_direct):
        d = abs(y - y_star)
        if d <= target:
            return n
        if d < 0.1 and 0 < mu < 1:
            return n + math.ceil(math.log(target / d) / math.log(mu))
        y = math.log(period_flow(model, history, math.exp(y), rtol=rtol)[0])
    return None
