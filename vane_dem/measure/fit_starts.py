"""Where the fluidity fit starts: the modulus from the elastic response, ageing from the creep, f0 from the early rate.

Pure functions (SI units: G and sigma in Pa, t in s, f in 1/s).  The
modulus and threshold starts come from the caller (the elastic oscillation
and the static threshold); this module supplies the starting initial
fluidities, the candidate ageing coefficients, and picks the candidate with
the lowest cost.
"""

from __future__ import annotations

import math

import numpy as np

from .fit_problem import Problem


def elastic_modulus_guess(t: np.ndarray, sigma: np.ndarray, gamma: np.ndarray, t_from: float, period: float) -> float:
    """Starting G (Pa) from the in-phase elastic response to the modulation.

    The strain minus its running (one-period) mean is regressed on the stress
    minus its running mean: the slope is 1/G (the out-of-phase viscous part
    averages out for a symmetric waveform).

    Parameters
    ----------
    t, sigma, gamma : array
        A modulated record: times (s), stress (Pa), strain.
    t_from : float
        Start of the modulation, s.
    period : float
        Modulation period, s.

    Returns
    -------
    float
        G in Pa, or NaN when the record is too short or the slope not positive.
    """
    sel = t >= t_from
    t, s, g = t[sel], sigma[sel], gamma[sel]
    if len(t) < 8:
        return float("nan")
    dt = float(np.median(np.diff(t)))
    w = max(3, int(round(period / dt)))
    ker = np.ones(w) / w
    sd = s - np.convolve(s, ker, mode="same")
    gd = g - np.convolve(g, ker, mode="same")
    core = slice(w, len(t) - w)
    sd, gd = sd[core], gd[core]
    var = float(np.dot(sd, sd))
    if var <= 0 or len(sd) < 4:
        return float("nan")
    slope = float(np.dot(sd, gd) / var)
    return 1.0 / slope if slope > 0 else float("nan")


def initial_f0(G: float, t: np.ndarray, sigma: np.ndarray, gamma: np.ndarray) -> float:
    """Initial fluidity (1/s) from the early plastic strain rate: f0 ~ G gamma_dot / sigma.

    Floored at 1e-3 over the record's duration: a flat start still gets a
    fluidity the optimiser can move in the logarithm.
    """
    n = max(3, len(t) // 20)
    s = float(np.mean(sigma[:n])) or 1.0
    rate = abs(float(np.polyfit(t[:n] - t[0], gamma[:n], 1)[0]))
    return max(G * rate / abs(s), 1e-3 / max(t[-1] - t[0], 1e-12))


def log_creep_a(sigma0: float, c1: float, G: float, sigma_D: float) -> float:
    """Ageing ``a`` from a log-creep slope: ``gamma ~ s gamma_c / (a (1 - s^2)) ln t`` (s = sigma0/sigma_D).

    Parameters
    ----------
    sigma0 : float
        Held stress, Pa.
    c1 : float
        Creep slope d gamma / d ln t.
    G, sigma_D : float
        Starting modulus and threshold, Pa (``gamma_c = sigma_D / G``).

    Returns
    -------
    float
        ``a``, or NaN outside 0 < s < 1 or for a non-positive slope or modulus.
    """
    s = sigma0 / sigma_D
    if not (0 < s < 1 and c1 > 0 and G > 0):
        return float("nan")
    return s * (sigma_D / G) / ((1.0 - s * s) * c1)


def a_candidates(a0: float | None, a_grid, creep_slopes: dict | None, G0: float, sigma_D0: float) -> list[float]:
    """Starting ageing coefficients: ``a0`` alone if given, else the grid and what each creep slope implies.

    A creep slope's ``a`` is kept only when finite and within 1e-4..1e4 (a
    slope near zero or a hold near sigma_D0 gives an absurd value).
    """
    if a0 is not None:
        return [a0]
    candidates = list(a_grid)
    for s0, c1 in (creep_slopes or {}).items():
        a_c = log_creep_a(float(s0), float(c1), G0, sigma_D0)
        if math.isfinite(a_c) and 1e-4 < a_c < 1e4:
            candidates.append(a_c)
    return candidates


def f0_start(problem: Problem, G0: float) -> np.ndarray:
    """Starting initial fluidity per group, 1/s: the largest :func:`initial_f0` among the group's records."""
    f0 = np.zeros(len(problem.groups))
    for d in problem.data:
        f0[d.group] = max(f0[d.group], initial_f0(G0, d.t, d.sigma, d.gamma))
    return f0


def choose_start(problem: Problem, G0: float, sigma_D0: float, candidates: list[float]) -> tuple[np.ndarray, list[float]]:
    """The start ``x0`` of lowest cost among the candidate ``a``, and the cost of each candidate.

    Returns
    -------
    x0 : array
        ``(ln G0, ln a, ln sigma_D0, ln f0 per group)``.
    costs : list of float
        Sum of squared residuals at each candidate's start.
    """
    ln_f0 = np.log(f0_start(problem, G0))
    trials = [np.concatenate([np.log([G0, a, sigma_D0]), ln_f0]) for a in candidates]
    costs = [float(np.sum(problem.residuals(x) ** 2)) for x in trials]
    return trials[int(np.argmin(costs))], costs
