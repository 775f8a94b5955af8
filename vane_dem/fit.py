"""Fit the simple fluidity model (G, a, r) to recorded strains under recorded stresses.

Pure functions: records in, parameters with uncertainties out (SI units).

Method
------
Each record ``i`` (a creep hold or a modulated run) is the stress it actually
had, ``sigma_i(t)``, and the strain it answered with, ``gamma_i(t)``.  The
model is driven by :class:`vane_dem.fluidity.stress.Sampled` of that stress
(linear between samples) and integrated by
:func:`vane_dem.fluidity.riccati.integrate_simple` from the record's first
fitted sample ``t_i0`` with fluidity ``f_i0``.  Free parameters, all fitted
in logarithms so that they stay positive and the steps are relative:

* ``ln G, ln a, ln r`` -- shared by every record;
* ``ln f_i0`` -- **one initial fluidity per record**, fitted: the DEM loads
  the packing with a step (or ramp) and the fluidity just after the load is
  not observable otherwise;
* a strain offset per record -- *projected out* (variable projection): for
  any model the best offset is the mean residual, so residuals are centred per
  record.  The Jacobian of the centred residuals gives the right covariance
  for the other parameters.

Residuals are strain differences divided by a per-record noise scale (the
RMS of the record's second differences, a model-free estimate of the
sample-to-sample noise, floored at 1e-3 of the record's strain range).

Uncertainties
-------------
``cov = s^2 (J^T J)^-1`` at the optimum, ``s^2 = RSS / (N - p)``, inflated by
the residuals' correlation: model mismatch in DEM is smooth, neighbouring
residuals are not independent, and the effective number of samples is
``N (1 - rho) / (1 + rho)`` with ``rho`` the lag-1 autocorrelation of the
residuals.  The standard errors of G, a, r, sigma_D are
``value * stderr(ln value)`` (delta method); ``sigma_D = G sqrt(a/r)`` has
``ln sigma_D = ln G + (ln a - ln r)/2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from .errors import InputError
from .fluidity import riccati, stress
from .fluidity.models import SimpleModel


@dataclass(frozen=True)
class FitRecord:
    """One record to fit.

    Parameters
    ----------
    name : str
    t : array
        Sample times, s (strictly increasing).
    sigma : array
        Recorded stress, Pa.
    gamma : array
        Recorded strain.
    t_fit : float
        Fit from this time on, s (e.g. just after the load step).
    kind : str
        ``"creep"`` or ``"modulated"`` (only for reporting).
    stress_t, stress_values : array, optional
        The applied stress on a finer grid than the record (s, Pa), to drive
        the model; default: the recorded ``sigma`` samples.
    """

    name: str
    t: np.ndarray
    sigma: np.ndarray
    gamma: np.ndarray
    t_fit: float = 0.0
    kind: str = "modulated"
    stress_t: np.ndarray | None = None
    stress_values: np.ndarray | None = None

    def history(self) -> stress.Sampled:
        """The stress that drives the model, linear between its samples."""
        if self.stress_t is not None:
            return stress.Sampled(self.stress_t, self.stress_values)
        return stress.Sampled(self.t, self.sigma)

    def window(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        sel = self.t >= self.t_fit
        return self.t[sel], self.sigma[sel], self.gamma[sel]


@dataclass
class FitResult:
    """Fitted fluidity parameters.

    Attributes
    ----------
    G, a, r, sigma_D : float
        Pa, dimensionless, dimensionless, Pa.
    stderr : dict
        Standard errors of ``G``, ``a``, ``r``, ``sigma_D`` (same units).
    cov_log : array (3, 3)
        Covariance of (ln G, ln a, ln r).
    f0 : dict
        Fitted initial fluidity per record, 1/s.
    offsets : dict
        Fitted strain offset per record.
    rms_residual : dict
        RMS strain residual per record.
    n_samples, dof : int
    inflation : float
        Factor applied to the standard errors for correlated residuals.
    success : bool
    message : str
    """

    G: float
    a: float
    r: float
    sigma_D: float
    stderr: dict
    cov_log: np.ndarray
    f0: dict
    offsets: dict
    rms_residual: dict
    n_samples: int
    dof: int
    inflation: float
    success: bool
    message: str
    nfev: int = 0
    extra: dict = field(default_factory=dict)

    @property
    def model(self) -> SimpleModel:
        return SimpleModel(self.G, self.a, self.r)


def _noise_scale(gamma: np.ndarray) -> float:
    if len(gamma) < 4:
        return max(float(np.ptp(gamma)), 1e-12)
    d2 = np.diff(gamma, 2)
    # second differences of white noise have variance 6 s^2
    s = float(np.sqrt(np.mean(d2**2) / 6.0))
    return max(s, 1e-3 * float(np.ptp(gamma)), 1e-15)


def model_strain(model: SimpleModel, t: np.ndarray, hist, f0: float,
                 max_step: float | None = None) -> tuple[np.ndarray, float | None]:
    """Model strain (zero at ``t[0]``) under the stress history ``hist``; the tail past a blow-up is extrapolated.

    Returns
    -------
    gamma : array
        Same length as ``t``.
    blowup : float or None
        Time the fluidity diverged, s.
    """
    tr = riccati.integrate_simple(model, hist, t, f0, max_step=max_step)
    g = np.asarray(tr.gamma)
    if len(g) < len(t):
        # a diverging model: continue at a steep rate so that the residual is large but finite and smooth
        last = g[-1] if len(g) else 0.0
        rate = 10.0 * (abs(np.ptp(g)) + 1.0) / max(t[-1] - t[0], 1e-12)
        g = np.concatenate([g, last + rate * (t[len(g):] - (t[len(g) - 1] if len(g) else t[0]))])
    return g, tr.blowup_time


def _initial_f0(G: float, t: np.ndarray, sigma: np.ndarray, gamma: np.ndarray) -> float:
    """Initial fluidity from the early plastic strain rate: f0 ~ G gamma_dot / sigma."""
    n = max(3, len(t) // 20)
    s = float(np.mean(sigma[:n])) or 1.0
    rate = abs(float(np.polyfit(t[:n] - t[0], gamma[:n], 1)[0]))
    return max(G * rate / abs(s), 1e-3 / max(t[-1] - t[0], 1e-12))


def fit_records(records: list[FitRecord], *, G0: float, sigma_D0: float, a0: float | None = None,
                a_grid=(0.03, 0.3, 3.0), max_step: float | None = None, max_nfev: int = 200) -> FitResult:
    """Least-squares fit of (G, a, r) and one initial fluidity per record.

    Parameters
    ----------
    records : list of FitRecord
        Creep and modulated records together.
    G0, sigma_D0 : float
        Starting modulus and threshold, Pa (e.g. from the elastic oscillation
        and from the static threshold sigma_Y).
    a0 : float, optional
        Starting ageing coefficient; by default the best of ``a_grid``.
    max_step : float, optional
        Largest integration step, s (default: the sampling grid itself).
    max_nfev : int
        Budget of model evaluations of the optimiser.

    Returns
    -------
    FitResult
    """
    if not records:
        raise InputError("records", 0, "need at least one record to fit")
    data = []
    for rec in records:
        t, s, g = rec.window()
        if len(t) < 8:
            raise InputError(f"record {rec.name}", f"{len(t)} samples", "needs at least 8 samples in its fit window")
        data.append((rec.name, t, rec.history(), g, _noise_scale(g), s))

    def unpack(x):
        G, a, r = np.exp(x[:3])
        return SimpleModel(float(G), float(a), float(r)), np.exp(x[3:])

    def residuals(x):
        try:
            model, f0 = unpack(x)
        except Exception:  # a parameter under- or overflowed
            return np.full(sum(len(d[1]) for d in data), 1e6)
        out = []
        for (name, t, h, g, w, _), fi in zip(data, f0):
            gm, _ = model_strain(model, t, h, float(fi), max_step)
            res = (gm - g) / w
            out.append(res - res.mean())
        r = np.concatenate(out)
        return np.where(np.isfinite(r), r, 1e6)

    def start(a_try):
        r_try = a_try * (G0 / sigma_D0) ** 2
        f0s = [_initial_f0(G0, t, s, g) for _, t, _, g, _, s in data]
        return np.log(np.concatenate([[G0, a_try, r_try], f0s]))

    if a0 is not None:
        x0 = start(a0)
    else:
        trials = [start(a) for a in a_grid]
        costs = [float(np.sum(residuals(x) ** 2)) for x in trials]
        x0 = trials[int(np.argmin(costs))]
    sol = least_squares(residuals, x0, method="trf", x_scale="jac", max_nfev=max_nfev, diff_step=1e-6,
                        ftol=1e-12, xtol=1e-12, gtol=1e-12)
    x = sol.x
    model, f0 = unpack(x)
    res = sol.fun
    N, p = len(res), len(x)
    dof = max(N - p, 1)
    s2 = float(np.sum(res**2)) / dof
    J = sol.jac
    try:
        cov = np.linalg.pinv(J.T @ J) * s2
    except np.linalg.LinAlgError:
        cov = np.full((p, p), np.nan)
    # correlated residuals: fewer independent samples than N
    rhos = []
    k = 0
    for _, t, _, _, _, _ in data:
        rr = res[k:k + len(t)]
        k += len(t)
        if len(rr) > 2 and np.dot(rr, rr) > 0:
            rhos.append(float(np.dot(rr[:-1], rr[1:]) / np.dot(rr, rr)))
    rho = float(np.clip(np.mean(rhos), 0.0, 0.999)) if rhos else 0.0
    inflation = math.sqrt((1 + rho) / (1 - rho))
    cov = cov * inflation**2
    cl = cov[:3, :3]
    se_ln = np.sqrt(np.clip(np.diag(cl), 0, None))
    gvec = np.array([1.0, 0.5, -0.5])
    se_ln_sD = math.sqrt(max(float(gvec @ cl @ gvec), 0.0))
    stderr = {"G": model.G * se_ln[0], "a": model.a * se_ln[1], "r": model.r * se_ln[2],
              "sigma_D": model.sigma_D * se_ln_sD}
    offsets, rms = {}, {}
    for (name, t, h, g, w, _), fi in zip(data, f0):
        gm, _ = model_strain(model, t, h, float(fi), max_step)
        off = float(np.mean(g - gm))
        offsets[name] = off
        rms[name] = float(np.sqrt(np.mean((gm + off - g) ** 2)))
    return FitResult(model.G, model.a, model.r, model.sigma_D, stderr, cl, {d[0]: float(v) for d, v in zip(data, f0)},
                     offsets, rms, N, dof, inflation, bool(sol.success), str(sol.message), int(sol.nfev),
                     {"cov_log_full": cov, "rho_lag1": rho, "noise_scale": {d[0]: d[4] for d in data}})


def fitted_curve(fit: FitResult, rec: FitRecord, max_step: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The fitted model's strain over a record's fit window: (t, gamma) including the offset."""
    t, _, _ = rec.window()
    gm, _ = model_strain(fit.model, t, rec.history(), fit.f0[rec.name], max_step)
    return t, gm + fit.offsets[rec.name]


def elastic_modulus_guess(t: np.ndarray, sigma: np.ndarray, gamma: np.ndarray, t_from: float, period: float) -> float:
    """Starting G (Pa) from the in-phase elastic response to the modulation.

    The strain minus its running (one-period) mean is regressed on the stress
    minus its running mean: the slope is 1/G (the out-of-phase viscous part
    averages out for a symmetric waveform).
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
