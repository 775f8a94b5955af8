"""How well a fitted fluidity f(t) follows the measured rearrangement rate: f = k * rate.

In the creep experiments behind the letter the fluidity was identified with
the rate of local plastic rearrangements (Amon et al., PRL 2012).
:func:`correlate_with_fluidity` compares the two series of one run: Pearson
r, and the constant k of f = k * rate through the origin with a standard
error that allows for the correlation of overlapping windows.  Units: f in
1/s, rate in events m^-3 s^-1, k in m^3.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats
from scipy.integrate import cumulative_trapezoid

from ..errors import InputError, require_positive


@dataclass(frozen=True)
class FluidityCorrelation:
    """How well a fluidity series follows the event rate, f = k * rate.

    Attributes
    ----------
    pearson_r : float
        Pearson correlation of f and rate on the common times.
    p_value : float
        Its two-sided p-value *assuming independent samples* (too small when
        windows overlap; compare ``n_effective`` with ``n``).
    k : float
        Least-squares constant of f = k * rate through the origin, m^3
        (f in s^-1, rate in m^-3 s^-1).
    k_stderr : float
        Standard error of k, m^3, with AR(1)-correlated residuals.
    k_stderr_iid : float
        Standard error of k if residuals were independent, m^3.
    residual_autocorrelation : float
        Lag-1 autocorrelation of the residuals used for ``k_stderr``.
    n : int
        Samples used.
    n_effective : float
        n (1 - rho) / (1 + rho): independent samples the series is worth.
    """

    pearson_r: float
    p_value: float
    k: float
    k_stderr: float
    k_stderr_iid: float
    residual_autocorrelation: float
    n: int
    n_effective: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def correlate_with_fluidity(t_rate: np.ndarray, rate: np.ndarray, t_f: np.ndarray, f: np.ndarray, *,
                            window: float | None = None) -> FluidityCorrelation:
    """Correlate the event rate with a fluidity time series.

    Parameters
    ----------
    t_rate, rate : ndarray
        Times (s) and event-rate density (events m^-3 s^-1), e.g.
        ``results.times`` and ``results.rate``; NaN entries are dropped.
    t_f, f : ndarray
        Times (s, increasing) and fluidity (s^-1) fitted to the same run.
    window : float, optional
        Window tau of the rate, s (``results.window``).  Given, f is averaged
        over each window (t - tau, t], as the rate is; otherwise f is
        interpolated at ``t_rate``.

    Returns
    -------
    FluidityCorrelation

    Notes
    -----
    k minimises sum (f_i - k r_i)^2.  Its variance with residuals of
    variance s^2 and lag-1 autocorrelation rho (AR(1)) is
    s^2 [sum r_i^2 + 2 sum_l rho^l sum_i r_i r_{i+l}] / (sum r_i^2)^2,
    which reduces to the textbook s^2 / sum r_i^2 for rho = 0.
    """
    tr = np.asarray(t_rate, dtype=float)
    r = np.asarray(rate, dtype=float)
    tf = np.asarray(t_f, dtype=float)
    fv = np.asarray(f, dtype=float)
    if tr.shape != r.shape or tf.shape != fv.shape or tr.ndim != 1 or tf.ndim != 1:
        raise InputError("series", f"{tr.shape}, {r.shape}, {tf.shape}, {fv.shape}", "1-D pairs (t_rate, rate) and (t_f, f) of equal lengths")
    keep_f = np.isfinite(tf) & np.isfinite(fv)
    tf, fv = tf[keep_f], fv[keep_f]
    if tf.size < 2 or np.any(np.diff(tf) <= 0):
        raise InputError("t_f", "...", "at least two finite, strictly increasing times")
    if window is None:
        inside = (tr >= tf[0]) & (tr <= tf[-1])
        fw = np.interp(tr, tf, fv)
    else:
        tau = require_positive("window", window)
        inside = (tr - tau >= tf[0]) & (tr <= tf[-1])
        F = cumulative_trapezoid(fv, tf, initial=0.0)
        fw = (np.interp(tr, tf, F) - np.interp(tr - tau, tf, F)) / tau
    keep = inside & np.isfinite(r) & np.isfinite(tr)
    x, y = r[keep], fw[keep]
    n = int(x.size)
    if n < 3 or not np.any(x != 0):
        raise InputError("rate", f"{n} usable samples", "at least 3 common samples with a non-zero rate")

    sxx = float(x @ x)
    k = float(x @ y) / sxx
    e = y - k * x
    s2 = float(e @ e) / (n - 1)
    rho = float(np.clip((e[:-1] @ e[1:]) / (e @ e), 0.0, 0.95)) if e @ e > 0 else 0.0
    lags = np.arange(1, n)
    weights = rho ** lags
    used = lags[weights > 1e-6]
    cross = np.array([x[:-lag] @ x[lag:] for lag in used]) if used.size else np.zeros(0)
    var_k = s2 * (sxx + 2.0 * float(weights[: used.size] @ cross)) / sxx**2
    var_iid = s2 / sxx
    if np.ptp(x) > 0 and np.ptp(y) > 0:
        pr, pv = stats.pearsonr(x, y)
    else:
        pr, pv = np.nan, np.nan
    return FluidityCorrelation(
        pearson_r=float(pr), p_value=float(pv), k=k, k_stderr=math.sqrt(max(var_k, 0.0)),
        k_stderr_iid=math.sqrt(var_iid), residual_autocorrelation=rho, n=n,
        n_effective=n * (1 - rho) / (1 + rho),
    )
