"""Integrator of the general fluidity model (appendix, Eq. Ap4) under an imposed stress.

The general model has no linear structure to exploit, so it is integrated
with scipy's LSODA in the variable ``y = ln f``: f stays positive by
construction and the fluidity can span many decades (1e-10..1e3 1/s) with
one relative tolerance.  LSODA switches to a stiff method where the
rejuvenation term makes small fluidities stiff (``f^(lambda - nu)``).
The strain and the integrals needed for period means ride along as
quadrature states.  Step boundaries are forced onto the history's breaks.

When the exponents are (2, 0, 2) use :mod:`vane_dem.fluidity.riccati`
instead: it is exact in structure and orders of magnitude faster.

Units: t in s, f in 1/s, stress in Pa.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import InputError
from .models import GeneralModel
from .riccati import Trajectory


def _rhs(model: GeneralModel, history, quadratures: bool):
    """RHS in (ln f, gamma) or, for period means, (ln f, int f dt, int gamma_dot dt)."""
    G = model.G

    def rhs(t, y):
        f = math.exp(y[0])
        s = float(history.sigma(t))
        sd = float(history.rate(t))
        if quadratures:
            return [float(model.dlogf(f, s, sd)), f, f * s / G]
        return [float(model.dlogf(f, s, sd)), (sd + f * s) / G]

    return rhs


def _segments(history, t0, t1):
    edges = np.concatenate([[t0], history.breaks(t0, t1), [t1]])
    return list(zip(edges[:-1], edges[1:]))


def integrate_general(
    model: GeneralModel,
    history,
    t_eval,
    f0: float,
    *,
    gamma0: float = 0.0,
    rtol: float = 1e-10,
    max_step: float = math.inf,
    t_start: float | None = None,
    method: str = "LSODA",
) -> Trajectory:
    """Integrate the general model and return it at ``t_eval`` (s), starting from f0 > 0 (1/s).

    Parameters
    ----------
    rtol : float
        Relative tolerance on ln f and on the strain.
    max_step : float
        Largest step, s; a tenth of a modulation period is a safe choice.
    """
    t_eval = np.asarray(t_eval, dtype=float)
    if t_eval.ndim != 1 or t_eval.size < 1 or np.any(np.diff(t_eval) <= 0):
        raise InputError("t_eval", f"shape {t_eval.shape}", "must be a strictly increasing 1-D array")
    if not (math.isfinite(f0) and f0 > 0):
        raise InputError("f0", f0, "must be finite and > 0 for the general model (it is integrated in ln f)")
    t0 = float(t_eval[0]) if t_start is None else float(t_start)
    y = np.array([math.log(f0), gamma0])
    rhs = _rhs(model, history, quadratures=False)
    ys = []
    ts = []
    if t_eval[0] == t0:
        ts.append(t0)
        ys.append(y.copy())
    # absolute tolerances: ln f is O(1); the strain passes through zero, so its
    # error is measured against the model's strain scale sigma_D / G
    atol = [rtol, rtol * model.gamma_c]
    for a, b in _segments(history, t0, float(t_eval[-1])):
        inside = t_eval[(t_eval > a) & (t_eval < b)]
        sol = solve_ivp(rhs, (a, b), y, method=method, t_eval=np.append(inside, b), rtol=rtol, atol=atol, max_step=max_step)
        if sol.status != 0:
            raise InputError("history", f"integration failed near t = {a}", sol.message)
        y = sol.y[:, -1].copy()
        keep = sol.y[:, :-1] if b not in t_eval else sol.y
        ts.extend(sol.t[: keep.shape[1]])
        ys.extend(keep.T)
    Y = np.array(ys)
    t = np.array(ts)
    f = np.exp(Y[:, 0])
    s = history.sigma(t)
    return Trajectory(t, s, f, Y[:, 1], (history.rate(t) + f * s) / model.G)


def period_flow(model: GeneralModel, history, f_start: float, *, t0: float = 0.0, rtol: float = 1e-11):
    """Advance one period from ``f_start``: return (f_end, mean f, mean strain rate), 1/s."""
    T = float(history.period)
    rhs = _rhs(model, history, quadratures=True)
    y = np.array([math.log(f_start), 0.0, 0.0])
    atol = [rtol, rtol * f_start * T, rtol * f_start * T * model.gamma_c]
    for a, b in _segments(history, t0, t0 + T):
        sol = solve_ivp(rhs, (a, b), y, method="LSODA", rtol=rtol, atol=atol, max_step=T / 16)
        y = sol.y[:, -1].copy()
    return math.exp(y[0]), y[1] / T, y[2] / T
