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

* ``ln G, ln a, ln sigma_D`` -- shared by every record (``r = a (G /
  sigma_D)^2``; sigma_D rather than r because r alone is tied to G and a);
* ``ln f0`` -- **one initial fluidity per record** (or per
  ``FitRecord.f0_group``), fitted: the DEM loads the packing with a step (or
  ramp) and the fluidity just after the load is not observable otherwise;
* a strain offset per record -- *projected out* (variable projection): for
  any model the best offset is the mean residual, so residuals are centred per
  record.  The Jacobian of the centred residuals gives the right covariance
  for the other parameters.

Cost: each record's history is sampled once (:class:`Prepared`); one
evaluation is one Magnus pass and one prefix product per record (~1 ms for
~500 samples).  The Jacobian is by central differences: the f0 columns reuse
the record's propagators (only the Moebius action depends on f0), the three
shared columns cost six more integrations per record.  :func:`fit_multistart`
runs several starts (the DEM cost has several basins) and keeps the lowest.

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
import time
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from ..errors import InputError
from ..fluidity import riccati, stress
from ..fluidity.models import SimpleModel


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
    f0_group : str, optional
        Records with the same group share one fitted initial fluidity (e.g.
        runs loaded identically from the same packing, whose records agree
        until the modulation starts); default: the record's own ``name``.
    """

    name: str
    t: np.ndarray
    sigma: np.ndarray
    gamma: np.ndarray
    t_fit: float = 0.0
    kind: str = "modulated"
    stress_t: np.ndarray | None = None
    stress_values: np.ndarray | None = None
    f0_group: str | None = None

    def history(self) -> stress.Sampled:
        """The stress that drives the model, linear between its samples."""
        if self.stress_t is not None:
            return stress.Sampled(self.stress_t, self.stress_values)
        return stress.Sampled(self.t, self.sigma)

    def window(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        sel = self.t >= self.t_fit
        return self.t[sel], self.sigma[sel], self.gamma[sel]


@dataclass(frozen=True)
class FitStart:
    """Where a fit started: modulus G (Pa), threshold sigma_D (Pa), ageing a, and the a values it chose among."""

    G: float
    sigma_D: float
    a: float
    a_candidates: tuple[float, ...]
    start_costs: tuple[float, ...]


@dataclass(frozen=True)
class LocalMinimum:
    """One distinct optimum of a multistart fit (G, sigma_D in Pa; a, r dimensionless; f0 in 1/s)."""

    G: float
    a: float
    r: float
    sigma_D: float
    stderr: dict[str, float]
    cost: float
    chi2_red: float
    converged: bool
    nfev: int
    start_sigma_D: float
    start_a: float
    f0: dict[str, float]

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class FitResult:
    """Fitted fluidity parameters and how well they are determined.

    Attributes
    ----------
    G, a, r, sigma_D : float
        Pa, dimensionless, dimensionless, Pa.
    stderr : dict
        Standard errors of ``G``, ``a``, ``r``, ``sigma_D`` (same units);
        NaN where :attr:`uncertainty` says they are unavailable.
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
        scipy's termination test (ftol, xtol or gtol) was met.
    message : str
    nfev, njev, status : int
        scipy's counts and status.
    cov_log_full : array (3 + groups, 3 + groups)
        Covariance of (ln G, ln a, ln sigma_D, ln f0 per group).
    rho_lag1 : float
        Mean lag-1 autocorrelation of the residuals.
    noise_scale : dict
        Per-record strain noise scale dividing the residuals.
    corr_G_a_r, corr_G_a_sigmaD : array (3, 3)
        Correlation matrices of (ln G, ln a, ln r) and (ln G, ln a, ln sigma_D).
    cond_corr : dict
        Condition numbers of those correlation matrices (1 = independent).
    chi2_red, cost : float
        Reduced chi^2 and scipy's cost (half the sum of squared residuals).
    wall_s : float
        Wall time of this fit, s.
    f0_groups, f0_stderr_rel : dict
        Fitted initial fluidity per group (1/s) and its relative standard error.
    start : FitStart
    uncertainty : str
        ``"available"``, or why the standard errors are not (a Jacobian
        column could not be computed at the optimum): they are then NaN,
        never built from a partial Jacobian.
    local_minima : tuple of LocalMinimum
        Distinct optima of :func:`fit_multistart`, lowest cost first.
    n_starts, nfev_all_starts : int
    wall_s_all_starts : float
        Over every start of :func:`fit_multistart` (this fit alone otherwise).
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
    nfev: int
    njev: int
    status: int
    cov_log_full: np.ndarray
    rho_lag1: float
    noise_scale: dict
    corr_G_a_r: np.ndarray
    corr_G_a_sigmaD: np.ndarray
    cond_corr: dict
    chi2_red: float
    cost: float
    wall_s: float
    f0_groups: dict
    f0_stderr_rel: dict
    start: FitStart
    uncertainty: str = "available"
    local_minima: tuple[LocalMinimum, ...] = ()
    n_starts: int = 1
    nfev_all_starts: int = 0
    wall_s_all_starts: float = 0.0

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
        Last output time before the fluidity diverged, s (None if it did not).
    """
    prep = Prepared(t, hist, max_step)
    (g,), _, (last,) = prep.solve(model, [f0])
    return g, None if last == len(t) - 1 else float(t[last])


def _initial_f0(G: float, t: np.ndarray, sigma: np.ndarray, gamma: np.ndarray) -> float:
    """Initial fluidity from the early plastic strain rate: f0 ~ G gamma_dot / sigma."""
    n = max(3, len(t) // 20)
    s = float(np.mean(sigma[:n])) or 1.0
    rate = abs(float(np.polyfit(t[:n] - t[0], gamma[:n], 1)[0]))
    return max(G * rate / abs(s), 1e-3 / max(t[-1] - t[0], 1e-12))


class Prepared:
    """One record's stress history sampled once on its integration nodes.

    Everything of :func:`vane_dem.fluidity.riccati.integrate_simple` that does
    not depend on the model (nodes, the stress and its rate at the Gauss
    points and on the nodes, where the output samples sit) is computed here
    once; :meth:`strain` then costs one Magnus pass, one prefix product and a
    few vectorised operations per model, and any number of initial fluidities
    share the propagators (the Moebius action is the only f0-dependent step).
    Same nodes as ``integrate_simple``, and the same routine
    (:func:`~vane_dem.fluidity.riccati.fluidity_and_strain`) after the propagators.
    """

    def __init__(self, t: np.ndarray, hist, max_step: float | None = None):
        t = np.asarray(t, dtype=float)
        nodes = riccati.build_nodes(hist, float(t[0]), float(t[-1]), t, max_step)
        t1, t2 = riccati.gauss_points(nodes)
        self.t, self.nodes, self.h = t, nodes, np.diff(nodes)
        self.q = (hist.sigma(t1), hist.rate(t1), hist.sigma(t2), hist.rate(t2))
        self.sig = hist.sigma(nodes)
        self.rl, self.rr = riccati.one_sided_rates(hist, nodes)
        self.idx = np.searchsorted(nodes, t)
        self.rate_t = hist.rate(nodes[self.idx])

    def solve(self, model: SimpleModel, f0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # trial models may diverge
            return self._solve(model, f0)

    def _solve(self, model: SimpleModel, f0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Strain (zero at ``t[0]``), fluidity and the last alive output index, for each initial fluidity.

        Returns ``gamma`` and ``f`` of shape ``(len(f0), len(t))`` and ``last``
        (index of the last output sample before a blow-up; ``len(t) - 1``
        where the fluidity stayed finite).  Past a blow-up ``gamma`` is
        continued at a steep rate (large but finite, smooth residuals) and
        ``f`` is ``inf``.
        """
        P = riccati.prefix_products(riccati.magnus_from_stress(model, self.h, *self.q))
        f, gam, alive = riccati.fluidity_and_strain(model, self.nodes, P, self.sig, self.rl, self.rr, f0)
        gout, fout = gam[:, self.idx], f[:, self.idx]
        ok = alive[:, self.idx]
        last = ok.sum(axis=1) - 1
        for i in np.flatnonzero(~ok[:, -1]):
            # a diverging model: continue at a steep rate, so that the residual is large but finite and smooth
            j = int(last[i])
            gi = gout[i, :j + 1]
            rate = 10.0 * (abs(float(np.ptp(gi))) + 1.0) / max(self.t[-1] - self.t[0], 1e-12)
            gout[i, j + 1:] = gi[-1] + rate * (self.t[j + 1:] - self.t[j])
            fout[i, j + 1:] = np.inf
        return gout, fout, last


def _log_creep_a(sigma0: float, c1: float, G: float, sigma_D: float) -> float:
    """Ageing ``a`` from a log-creep slope: ``gamma ~ s gamma_c / (a (1 - s^2)) ln t`` (s = sigma0/sigma_D)."""
    s = sigma0 / sigma_D
    if not (0 < s < 1 and c1 > 0 and G > 0):
        return float("nan")
    return s * (sigma_D / G) / ((1.0 - s * s) * c1)


def fit_records(records: list[FitRecord], *, G0: float, sigma_D0: float, a0: float | None = None,
                a_grid=(0.03, 0.3, 3.0), max_step: float | None = None, max_nfev: int = 400,
                max_samples: int | None = None, creep_slopes: dict | None = None) -> FitResult:
    """Least-squares fit of (G, a, r) and one initial fluidity per record (or per ``f0_group``).

    Parameters
    ----------
    records : list of FitRecord
        Creep and modulated records together.
    G0, sigma_D0 : float
        Starting modulus and threshold, Pa (e.g. from the elastic oscillation
        and from the static threshold sigma_Y).
    a0 : float, optional
        Starting ageing coefficient; by default the best (lowest cost) of
        ``a_grid`` and of the values implied by ``creep_slopes``.
    max_step : float, optional
        Largest integration step, s (default: the sampling grid itself).
    max_nfev : int
        Budget of residual evaluations of the optimiser (each Jacobian costs
        about 7 more record integrations, not counted).
    max_samples : int, optional
        Thin each record's fitted samples to at most this many (evenly, the
        first samples kept); the driving stress keeps its full resolution.
    creep_slopes : dict, optional
        ``{sigma0: dgamma/d ln t}`` of creep holds, for starting values of ``a``.

    Returns
    -------
    FitResult
        ``success`` is True when scipy's termination test (ftol, xtol or
        gtol) was met, False when the evaluation budget ran out.
    """
    if not records:
        raise InputError("records", 0, "need at least one record to fit")
    t_start = time.perf_counter()
    data = []
    for rec in records:
        t, s, g = rec.window()
        if len(t) < 8:
            raise InputError(f"record {rec.name}", f"{len(t)} samples", "needs at least 8 samples in its fit window")
        if max_samples is not None and len(t) > max_samples:
            keep = np.unique(np.round(np.linspace(0, len(t) - 1, max_samples)).astype(int))
            t, s, g = t[keep], s[keep], g[keep]
        w = _noise_scale(rec.window()[2])  # from the full-resolution record
        data.append((rec.name, t, Prepared(t, rec.history(), max_step), g, w, s))
    groups: list[str] = []
    gidx = []
    for rec in records:
        key = rec.f0_group or rec.name
        if key not in groups:
            groups.append(key)
        gidx.append(groups.index(key))
    ng = len(groups)
    N = sum(len(d[1]) for d in data)
    p = 3 + ng
    # parameters: ln G, ln a, ln sigma_D (r = a (G/sigma_D)^2), ln f0 per group.  sigma_D rather than r:
    # the threshold is what the creep level and the drift constrain, r on its own is strongly tied to G and a.
    T = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [2.0, 1.0, -2.0]])  # d(ln G, ln a, ln r)/d(ln G, ln a, ln sD)

    def model_of(xm):
        G, a, sD = (float(v) for v in np.exp(xm))
        if not all(math.isfinite(v) and 0 < v < 1e300 for v in (G, a, sD)):
            raise ValueError("parameter out of range")
        return SimpleModel.from_threshold(G, a, sD)

    def record_res(model, k, f0s):
        _, t, prep, g, w, _ = data[k]
        gm, _, _ = prep.solve(model, f0s)
        r = (gm - g) / w
        r = r - r.mean(axis=1, keepdims=True)
        return np.where(np.isfinite(r), r, 1e6)

    def residuals(x):
        try:
            model = model_of(x[:3])
            f0 = np.exp(x[3:])
            out = [record_res(model, k, [f0[gidx[k]]])[0] for k in range(len(data))]
        except (ValueError, InputError, FloatingPointError, OverflowError):
            return np.full(N, 1e6)
        return np.concatenate(out)

    h_shared, h_f0 = 1e-5, 1e-6

    def jacobian(x):
        J = np.zeros((N, p))
        try:
            model = model_of(x[:3])
            f0 = np.exp(x[3:])
            row = 0
            for k in range(len(data)):
                fk = f0[gidx[k]]
                rr = record_res(model, k, [fk, fk * math.exp(h_f0), fk * math.exp(-h_f0)])
                n = rr.shape[1]
                J[row:row + n, 3 + gidx[k]] += (rr[1] - rr[2]) / (2 * h_f0)
                row += n
            for j in range(3):
                cols = []
                for sgn in (1.0, -1.0):
                    xm = x[:3].copy()
                    xm[j] += sgn * h_shared
                    m = model_of(xm)
                    cols.append(np.concatenate([record_res(m, k, [f0[gidx[k]]])[0] for k in range(len(data))]))
                J[:, j] = (cols[0] - cols[1]) / (2 * h_shared)
        except (ValueError, InputError, FloatingPointError, OverflowError):
            return J
        return J

    f0_start = np.zeros(ng)
    for k, (_, t, _, g, _, s) in enumerate(data):
        f0_start[gidx[k]] = max(f0_start[gidx[k]], _initial_f0(G0, t, s, g))

    def start(a_try):
        return np.concatenate([np.log([G0, a_try, sigma_D0]), np.log(f0_start)])

    candidates = [a0] if a0 is not None else list(a_grid)
    if a0 is None and creep_slopes:
        for s0, c1 in creep_slopes.items():
            a_c = _log_creep_a(float(s0), float(c1), G0, sigma_D0)
            if math.isfinite(a_c) and 1e-4 < a_c < 1e4:
                candidates.append(a_c)
    trials = [start(a) for a in candidates]
    costs = [float(np.sum(residuals(x) ** 2)) for x in trials]
    x0 = trials[int(np.argmin(costs))]
    with np.errstate(over="ignore", invalid="ignore"):  # trial steps of the optimiser may overflow the cost
        sol = least_squares(residuals, x0, jac=jacobian, method="trf", x_scale="jac", max_nfev=max_nfev,
                            ftol=1e-10, xtol=1e-10, gtol=1e-10)
    x = sol.x
    model = model_of(x[:3])
    f0g = np.exp(x[3:])
    res = sol.fun
    dof = max(N - p, 1)
    s2 = float(np.sum(res**2)) / dof
    J = jacobian(x)
    JTJ = J.T @ J
    cov = np.linalg.pinv(JTJ) * s2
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
    c_sD = cov[:3, :3]  # (ln G, ln a, ln sigma_D)
    cl = T @ c_sD @ T.T  # (ln G, ln a, ln r)
    se_sD = np.sqrt(np.clip(np.diag(c_sD), 0, None))
    se_ln = np.sqrt(np.clip(np.diag(cl), 0, None))
    stderr = {"G": model.G * se_ln[0], "a": model.a * se_ln[1], "r": model.r * se_ln[2],
              "sigma_D": model.sigma_D * se_sD[2]}

    def corr(c):
        d = np.sqrt(np.clip(np.diag(c), 1e-300, None))
        return c / np.outer(d, d)

    # conditioning of the shared parameters: eigenvalue ratio of their correlation matrix (1 = independent)
    cond = {"G_a_r": float(np.linalg.cond(corr(cl))), "G_a_sigmaD": float(np.linalg.cond(corr(c_sD)))}
    offsets, rms = {}, {}
    f0 = {}
    for k, (name, t, prep, g, w, _) in enumerate(data):
        f0[name] = float(f0g[gidx[k]])
        gm, _, _ = prep.solve(model, [f0[name]])
        off = float(np.mean(g - gm[0]))
        offsets[name] = off
        rms[name] = float(np.sqrt(np.mean((gm[0] + off - g) ** 2)))
    return FitResult(model.G, model.a, model.r, model.sigma_D, stderr, cl, f0, offsets, rms, N, dof, inflation,
                     bool(sol.status > 0), str(sol.message), int(sol.nfev), njev=int(sol.njev or 0),
                     status=int(sol.status), cov_log_full=cov, rho_lag1=rho,
                     noise_scale={d[0]: d[4] for d in data}, corr_G_a_r=corr(cl), corr_G_a_sigmaD=corr(c_sD),
                     cond_corr=cond, chi2_red=2.0 * float(sol.cost) / dof, cost=float(sol.cost),
                     wall_s=time.perf_counter() - t_start,
                     f0_groups={g_: float(v) for g_, v in zip(groups, f0g)},
                     f0_stderr_rel={g_: float(math.sqrt(max(cov[3 + i, 3 + i], 0.0))) for i, g_ in enumerate(groups)},
                     start=FitStart(G0, sigma_D0, float(math.exp(x0[1])), tuple(float(a) for a in candidates),
                                    tuple(costs)),
                     nfev_all_starts=int(sol.nfev), wall_s_all_starts=time.perf_counter() - t_start)


def fit_multistart(records: list[FitRecord], *, G0: float, sigma_D0s, a0s=(None,), **kw) -> FitResult:
    """:func:`fit_records` from several starting thresholds; the lowest-cost optimum, with every optimum found.

    Every pair of ``sigma_D0s`` and ``a0s`` is a start.  The cost of a real
    (DEM) record set can have several basins -- e.g. one with G at the
    elastic modulus and one with a far stiffer G and sigma_D just above the
    largest held stress.  Each start is a full, converged fit;
    :attr:`FitResult.local_minima` lists the distinct optima, lowest cost
    first.
    """
    results = []
    for sD in sigma_D0s:
        for a0 in a0s:  # None: the best of fit_records' own start candidates
            try:
                results.append(fit_records(records, G0=G0, sigma_D0=float(sD), a0=a0, **kw))
            except (ValueError, np.linalg.LinAlgError, FloatingPointError):
                continue
    if not results:
        raise InputError("records", len(records), "no start of the fluidity fit gave a finite optimum")
    results.sort(key=lambda r: r.cost)
    minima: list[LocalMinimum] = []
    for r in results:
        v = np.log([r.G, r.a, r.sigma_D])
        if any(np.max(np.abs(v - np.log([m.G, m.a, m.sigma_D]))) < 0.01 for m in minima):
            continue
        minima.append(LocalMinimum(r.G, r.a, r.r, r.sigma_D, dict(r.stderr), r.cost, r.chi2_red, r.success, r.nfev,
                                   r.start.sigma_D, r.start.a, r.f0_groups))
    return replace(results[0], local_minima=tuple(minima), n_starts=len(results),
                   wall_s_all_starts=float(sum(r.wall_s for r in results)),
                   nfev_all_starts=int(sum(r.nfev for r in results)))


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
