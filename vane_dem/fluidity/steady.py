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

from ..errors import InputError, RunError
from . import theory
from .general import period_flow
from .models import GeneralModel, SimpleModel, as_simple
from .riccati import PeriodMap
from .stress import rms_rate

CONVERGED_RTOL = 1e-6  # "converged" for periods_to_converge: within 1e-6 of the steady state
_EPS = float(np.finfo(float).eps)
# M's discriminant tr^2 - 4 det is lost to rounding below this multiple of eps (tr^2 + 4 |det|): its 2x2 entries
# come out of ~20 scan passes, each adding a rounding
_DISC_RESOLUTION = 64.0


def peak_stress(history) -> float:
    """Largest |sigma| over one period of a periodic ``history``, Pa.

    Exact for a sine or a triangle (|mean| + delta); otherwise the largest
    sample of a fine grid plus the most the stress can move between samples
    (max |rate| times half the spacing), so never below the true peak.
    """
    mean, delta = getattr(history, "mean", None), getattr(history, "delta", None)
    if mean is not None and delta is not None:
        return abs(float(mean)) + float(delta)
    n = 64 * int(getattr(history, "n_modes", 64))
    t = np.linspace(0.0, history.period, n + 1)
    return float(np.max(np.abs(history.sigma(t))) + np.max(np.abs(history.rate(t))) * 0.5 * history.period / n)


def contraction_estimate(a: float, sigma_D: float, sigma0: float, sigma_dot: float, period: float) -> float:
    """Leading-order 1 - multiplier of the simple model's period map (dimensionless), 0 at or above sigma_D.

    Linearising the envelope equation of :mod:`~vane_dem.fluidity.theory` at
    f* gives the decay rate ``2 a sqrt(1 - s^2) sigma_dot / sigma_D`` (1/s), so
    one period contracts by ``1 - exp(-rate T)``; it matches the exact
    multiplier to a few digits whenever epsilon/(1 - s^2) is small.
    """
    s2 = (sigma0 / sigma_D) ** 2
    if s2 >= 1.0:
        return 0.0
    return -math.expm1(-2.0 * a * math.sqrt(1.0 - s2) * (sigma_dot / sigma_D) * period)


def fixed_point_uncertainty(contraction: float) -> float:
    """Relative rounding error of the period map's fixed point, eps / (1 - multiplier)^2 (dimensionless).

    The eigenvector of M hangs on sqrt(tr^2 - 4 det), and that difference
    cancels to (1 - multiplier)^2 of its terms; measured against the closed
    form near sigma_D (s = 0.9..0.999, epsilon = 1e-7..1e-5) the error is
    0.3..0.5 of this bound.
    """
    return math.inf if contraction <= 0 else _EPS / contraction**2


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


def _eta(sigma0: float, gamma_dot_mean: float, floor: float = 0.0) -> float | None:
    """sigma0 / mean strain rate, Pa s; None where sigma0 = 0 (no mean drift to divide by).

    Also None where |gamma_dot_mean| is below ``floor`` (1/s), the rounding
    floor of its quadrature: a mean drift made of rounding divides into noise.
    """
    if sigma0 == 0 or gamma_dot_mean == 0 or abs(gamma_dot_mean) <= floor:
        return None
    return float(sigma0 / gamma_dot_mean)


def _history_mean(history) -> float:
    # the exact mean where the history knows it: the trapezoid leaves ~1e-17 of delta for a zero mean
    mean = getattr(history, "mean", None)
    return float(mean) if mean is not None else _mean_stress(history)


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
            _no_fixed_point(model, history, pm)
            return _flow(steps)
        fm, gm = (x[0] for x in pm.period_means(fp))
        if not (math.isfinite(fm) and math.isfinite(gm) and fm > 0):
            raise RunError(f"the steady state's period means came out non-finite (f_mean = {fm}, gamma_dot_mean = "
                           f"{gm}) at {steps} steps per period: the model's arithmetic overflowed")
        if prev is not None:
            err = abs(fm - prev) / fm
            # 4th-order method: the finer estimate is ~16x better than the difference
            if err / 15.0 < tol or steps >= max_steps:
                break
        prev = fm
        steps *= 2
    mu = pm.multiplier
    rounding = fixed_point_uncertainty(1.0 - mu)
    if rounding > CONVERGED_RTOL:
        raise RunError(f"the steady state is lost to rounding: the period map contracts by only 1 - multiplier = "
                       f"{1.0 - mu:.3g} a period, so its fixed point is uncertain by {rounding:.2g} (relative); "
                       "a larger delta, or sigma0 farther from sigma_D, contracts faster")
    n_conv = _periods_to_converge(lambda n: pm.after(n, f0), fp, mu)
    sigma0 = _history_mean(history)
    floor = 16.0 * _EPS * abs(fm) * peak_stress(history) / model.G
    return SteadyState(theory.SUBTHRESHOLD, float(fm), float(gm), _eta(sigma0, gm, floor), fp, mu, n_conv,
                       max(err / 15.0, rounding), steps)


def _no_fixed_point(model: SimpleModel, history, pm: PeriodMap) -> None:
    """Raise :class:`RunError` unless a missing fixed point is the physics (flow), not rounding.

    The simple model's fluidity cannot diverge while |sigma| < sigma_D
    (the f^2 term of the Riccati equation, k sigma^2 - a, is then negative),
    so there a missing fixed point is a numerical failure; so is an M whose
    discriminant is below rounding, where hyperbolic and not cannot be told.
    """
    peak = peak_stress(history)
    if peak >= model.sigma_D and bool(np.any(pm.P[:, 0, 0] <= 0)):
        return  # even f = 0 at the period start diverges within the period: flow, however M is conditioned
    (m11, m12), (m21, m22) = pm.M
    tr, det = m11 + m22, m11 * m22 - m12 * m21
    disc = tr * tr - 4.0 * det
    unresolved = abs(disc) <= _DISC_RESOLUTION * _EPS * (tr * tr + 4.0 * abs(det)) or det <= 0
    if peak < model.sigma_D or (unresolved and not pm.hyperbolic):
        est = contraction_estimate(model.a, model.sigma_D, _history_mean(history), rms_rate(history), pm.period)
        where = (f"the stress never reaches sigma_D, where the fluidity cannot diverge (peak |sigma| = {peak:.6g} Pa, "
                 f"sigma_D = {model.sigma_D:.6g} Pa)" if peak < model.sigma_D
                 else "the period map's discriminant is below rounding")
        if est > 0.5:
            why = (f"the period map contracts so hard (1 - multiplier ~ {est:.3g} at leading order, rate x period "
                   f"= {-math.log1p(-min(est, 1.0 - _EPS)):.3g} or more) that its determinant is lost to rounding; "
                   "a smaller a, or a higher frequency, contracts less")
        else:
            why = (f"the period map contracts by only ~{est:.3g} a period (leading order), too little for double "
                   f"precision (fixed point uncertain by {fixed_point_uncertainty(est):.2g}); a larger delta, or "
                   "sigma0 farther from sigma_D, contracts faster")
        raise RunError(f"no steady state found although {where}: {why}")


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
    sigma0 = _history_mean(history)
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
        if not (math.isfinite(glo) and math.isfinite(ghi)):
            raise RunError(f"the general model's period map gave a non-finite ln f (gap {glo} at f = {math.exp(lo):.3g},"
                           f" {ghi} at f = {math.exp(hi):.3g} 1/s): LSODA failed or overflowed")
        if max(abs(glo), abs(ghi)) <= 1e3 * rtol:
            raise RunError(f"the general model's period map is neutral to within its tolerance from f = "
                           f"{math.exp(lo):.3g} to {math.exp(hi):.3g} 1/s: no steady state can be resolved "
                           "(nu too close to lambda?)")
        # no sign change: the fluidity decays for ever (no finite steady state) or diverges
        return SteadyState("no_steady_state" if ghi < 0 else theory.FLOW, None, None, None, None, None, None, 0.0, 0)
    y_star = brentq(gap, lo, hi, xtol=1e-14, rtol=4 * np.finfo(float).eps)
    fp = math.exp(y_star)
    _, fm, gm = period_flow(model, history, fp, rtol=rtol)
    if not (math.isfinite(fm) and math.isfinite(gm)):
        raise RunError(f"the general model's period means came out non-finite (f_mean = {fm}, gamma_dot_mean = {gm})")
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
