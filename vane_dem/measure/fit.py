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
``cov = s^2 (J^T J)^-1`` at the optimum, inflated for correlated residuals
(:mod:`~vane_dem.measure.fit_uncertainty`).  A Jacobian column that cannot
be computed is never replaced by zeros: during the optimisation it fails the
start (:class:`~vane_dem.measure.fit_problem.JacobianError`, which
:func:`fit_multistart` skips); at the optimum it makes the uncertainties
unavailable (:attr:`FitResult.uncertainty` says which column and why, the
standard errors and covariances are NaN).

Layout
------
This module runs the fit and holds its public names.  The pieces:
:mod:`~vane_dem.measure.fit_data` (the records and their prepared form),
:mod:`~vane_dem.measure.fit_propagators` (the model on a record's samples),
:mod:`~vane_dem.measure.fit_problem` (residuals and Jacobian),
:mod:`~vane_dem.measure.fit_starts` (starting values),
:mod:`~vane_dem.measure.fit_uncertainty` (covariance and standard errors),
:mod:`~vane_dem.measure.fit_result` (what a fit returns).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np
from scipy.optimize import least_squares

from ..errors import InputError
from .fit_data import FitRecord, RecordData, hold_and_period_bins, prepare_records
from .fit_problem import FixedModulus, JacobianError, Problem, model_of
from .fit_propagators import Prepared, model_strain
from .fit_result import FitResult, FitStart, LocalMinimum
from .fit_starts import a_candidates, choose_start, elastic_modulus_guess
from .fit_uncertainty import Uncertainty, residual_correlation, uncertainty

__all__ = ["FitRecord", "FitResult", "FitStart", "FixedModulus", "JacobianError", "LocalMinimum", "Prepared",
           "cost_profile", "elastic_modulus_guess", "fit_multistart", "fit_records", "fitted_curve",
           "hold_and_period_bins", "model_strain", "optimum_vector"]

#: a start that ends here failed; the others of fit_multistart carry on
_START_FAILURES = (ValueError, np.linalg.LinAlgError, FloatingPointError, JacobianError)
#: initial fluidities (1/s) a start may take, and the search range of a bounded fit: an unconstrained f0
#: may otherwise underflow (or overflow)
F0_RANGE = (1e-12, 1e12)
#: the range of ``a`` a bounded fit searches (dimensionless)
A_RANGE = (1e-6, 1e6)


def fit_records(records: list[FitRecord], *, G0: float, sigma_D0: float, a0: float | None = None,
                a_grid=(0.03, 0.3, 3.0), max_step: float | None = None, max_nfev: int = 400,
                max_samples: int | None = None, creep_slopes: dict | None = None,
                fix_G: bool = False, tol: float = 1e-10, x_start: np.ndarray | None = None,
                sigma_D_max: float | None = None) -> FitResult:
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
    fix_G : bool
        Hold G at ``G0`` (measured independently, e.g. the lock-in G' of
        the modulated runs) and fit ``a``, ``sigma_D`` and the initial
        fluidities only (:class:`~vane_dem.measure.fit_problem.FixedModulus`):
        the elastic response can then not trade against the drift.
        ``stderr["G"]`` is 0 and :attr:`FitResult.fixed` names G.
    tol : float
        The convergence criterion, scipy's ``ftol``, ``xtol`` and ``gtol``
        alike: the fit has converged when a step lowers the cost by less
        than ``tol`` of it, or moves the (logarithmic) parameters by less
        than ``tol`` relative, or the scaled gradient falls below ``tol``.
    x_start : array, optional
        Start here instead: ``(ln G, ln a, ln sigma_D, ln f0 per group)``,
        e.g. where an earlier fit stopped (:func:`fit_multistart`'s
        screening); ``G0`` is still the held modulus with ``fix_G``.
    sigma_D_max : float, optional
        Bound the search (Pa): sigma_D <= sigma_D_max, and then also a and
        the initial fluidities within :data:`A_RANGE` and :data:`F0_RANGE`.
        A cost that keeps falling towards "no drift at all" (a and sigma_D
        growing together) then ends at the bound, and
        :attr:`FitResult.at_bound` names the parameters that did.

    Returns
    -------
    FitResult
        ``success`` is True when scipy's termination test (ftol, xtol or
        gtol) was met, False when the evaluation budget ran out.

    Raises
    ------
    JacobianError
        A Jacobian column could not be computed during the optimisation (the
        start ran to the edge of the parameters' valid range).
    """
    t_start = time.perf_counter()
    full = Problem(*prepare_records(records, max_step, max_samples))
    problem = FixedModulus(full, G0) if fix_G else full
    candidates = a_candidates(a0, a_grid, creep_slopes, G0, sigma_D0)
    x0, costs = choose_start(full, G0, sigma_D0, candidates) if x_start is None else (np.asarray(x_start, float), [])
    lo, hi = _bounds(problem, sigma_D_max)
    xr0 = np.clip(problem.reduce(x0), lo + 1e-9 * np.isfinite(lo), hi - 1e-9 * np.isfinite(hi))
    with np.errstate(over="ignore", invalid="ignore"):  # trial steps of the optimiser may overflow the cost
        sol = least_squares(problem.residuals, xr0, jac=problem.jacobian, method="trf", bounds=(lo, hi),
                            x_scale="jac", max_nfev=max_nfev, ftol=tol, xtol=tol, gtol=tol)
    x = problem.full(sol.x)
    at = np.flatnonzero(np.isclose(sol.x, lo, rtol=0, atol=1e-6) | np.isclose(sol.x, hi, rtol=0, atol=1e-6))
    model = model_of(x[:3])
    dof = max(problem.n_samples - problem.n_params, 1)
    rho, inflation = residual_correlation(sol.fun, problem.rows)
    unc = uncertainty(problem.jacobian_at(sol.x), sol.fun, dof, inflation, model, fixed_G=fix_G)
    start = FitStart(G0, sigma_D0, float(math.exp(x0[1])), tuple(float(a) for a in candidates), tuple(costs))
    return replace(_result(full, sol, x, model=model, unc=unc, dof=dof, rho=rho, inflation=inflation, start=start,
                           t_start=t_start, fixed=("G",) if fix_G else ()),
                   at_bound=tuple(problem.names[i] for i in at))


def _bounds(problem, sigma_D_max: float | None) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the optimiser's vector: none, or ln a, ln sigma_D and ln f0 within their ranges."""
    lo, hi = np.full(len(problem.names), -np.inf), np.full(len(problem.names), np.inf)
    if sigma_D_max is None:
        return lo, hi
    for i, name in enumerate(problem.names):
        if name == "ln a":
            lo[i], hi[i] = np.log(A_RANGE)
        elif name == "ln sigma_D":
            hi[i] = math.log(sigma_D_max)
        elif name.startswith("ln f0"):
            lo[i], hi[i] = np.log(F0_RANGE)
    return lo, hi


def _per_record(data: tuple[RecordData, ...], model, f0g: np.ndarray) -> tuple[dict, dict, dict]:
    """Fitted initial fluidity (1/s), strain offset and RMS strain residual of each record."""
    f0, offsets, rms = {}, {}, {}
    for d in data:
        f0[d.name] = float(f0g[d.group])
        gm, _, _ = d.prepared.solve(model, [f0[d.name]])
        want, got = d.observed(), d.observe(gm)[0]
        off = float(np.mean(want - got))
        offsets[d.name] = off
        rms[d.name] = float(np.sqrt(np.mean((got + off - want) ** 2)))
    return f0, offsets, rms


def _result(problem: Problem, sol, x: np.ndarray, *, model, unc: Uncertainty, dof: int, rho: float, inflation: float,
            start: FitStart, t_start: float, fixed: tuple[str, ...]) -> FitResult:
    """Assemble the :class:`FitResult` of one optimisation (``sol`` from least_squares, ``x`` its full optimum).

    The rest by name: the fitted ``model``, its uncertainty ``unc``, the degrees of
    freedom, the residuals' lag-1 correlation ``rho`` and the standard errors'
    ``inflation`` for it, the ``start``, the wall-clock ``t_start`` (s, from
    :func:`time.perf_counter`) and the ``fixed`` parameters.
    """
    f0g = np.exp(x[3:])
    f0, offsets, rms = _per_record(problem.data, model, f0g)
    return FitResult(
        model.G, model.a, model.r, model.sigma_D, unc.stderr, unc.cov_log, f0, offsets, rms,
        problem.n_samples, dof, inflation, bool(sol.status > 0), str(sol.message), int(sol.nfev),
        njev=int(sol.njev or 0), status=int(sol.status), cov_log_full=unc.cov_full, rho_lag1=rho,
        noise_scale={d.name: d.noise for d in problem.data}, corr_G_a_r=unc.corr_G_a_r,
        corr_G_a_sigmaD=unc.corr_G_a_sigmaD, cond_corr=unc.cond_corr, chi2_red=2.0 * float(sol.cost) / dof,
        cost=float(sol.cost), wall_s=time.perf_counter() - t_start,
        f0_groups={g: float(v) for g, v in zip(problem.groups, f0g)},
        f0_stderr_rel=dict(zip(problem.groups, unc.f0_stderr_rel)), start=start, uncertainty=unc.text,
        nfev_all_starts=int(sol.nfev), wall_s_all_starts=time.perf_counter() - t_start, fixed=fixed)


def cost_profile(records: list[FitRecord], *, G: float, sigma_Ds, sigma_D: float, a0: float,
                 f0_groups: dict[str, float], max_nfev: int = 100, max_samples: int | None = None) -> np.ndarray:
    """The fit's cost at G fixed, minimised over a and the initial fluidities, at each threshold of ``sigma_Ds``.

    The profile in sigma_D of a fixed-G fit: how well the records pin the
    threshold down once the modulus is known.  Each point starts from its
    neighbour nearer the optimum (continuation outward from the point
    closest to ``sigma_D`` of the fit), so one optimisation per point of a
    few evaluations suffices.

    Parameters
    ----------
    records : list of FitRecord
    G : float
        The fixed modulus, Pa.
    sigma_Ds : sequence of float
        Thresholds, Pa (the profile's grid).
    sigma_D, a0 : float
        Threshold (Pa) and ``a`` of the fixed-G optimum, where the continuation starts.
    f0_groups : dict
        Its initial fluidity per group, 1/s.
    max_nfev : int
        Evaluations per point.
    max_samples : int, optional
        As :func:`fit_records`.

    Returns
    -------
    array
        scipy's cost (half the sum of squared scaled residuals) per threshold;
        NaN where no finite optimum was found.
    """
    problem = Problem(*prepare_records(records, None, max_samples))
    sD = np.asarray(sigma_Ds, dtype=float)
    cost = np.full(len(sD), np.nan)
    start = np.concatenate([np.log([G, a0, 1.0]), _ln_f0([f0_groups[g] for g in problem.groups])])
    mid = int(np.argmin(np.abs(np.log(sD / sigma_D))))
    for order in (range(mid, len(sD)), range(mid - 1, -1, -1)):
        x = start.copy()
        for i in order:
            held = FixedModulus(problem, G, float(sD[i]))
            x[2] = math.log(sD[i])
            try:
                with np.errstate(over="ignore", invalid="ignore"):
                    sol = least_squares(held.residuals, held.reduce(x), jac=held.jacobian, method="trf",
                                        x_scale="jac", max_nfev=max_nfev, ftol=1e-8, xtol=1e-8, gtol=1e-8)
            except _START_FAILURES:
                continue
            cost[i] = float(sol.cost)
            x = held.full(sol.x)
    return cost


def _ln_f0(f0) -> np.ndarray:
    """ln of initial fluidities (1/s) clipped to :data:`F0_RANGE`: a start must be finite."""
    return np.log(np.clip(np.asarray(f0, dtype=float), *F0_RANGE))


def optimum_vector(res: FitResult) -> np.ndarray:
    """Where fit ``res`` ended as a start vector ``(ln G, ln a, ln sigma_D, ln f0 per group)`` (f0 clipped)."""
    return np.concatenate([np.log([res.G, res.a, res.sigma_D]), _ln_f0(list(res.f0_groups.values()))])


def fit_multistart(records: list[FitRecord], *, G0: float, sigma_D0s, a0s=(None,), screen: int | None = None,
                   x_starts=(), **kw) -> FitResult:
    """:func:`fit_records` from several starting thresholds; the lowest-cost optimum, with every optimum found.

    Every pair of ``sigma_D0s`` and ``a0s`` is a start.  The cost of a real
    (DEM) record set can have several basins -- e.g. one with G at the
    elastic modulus and one with a far stiffer G and sigma_D just above the
    largest held stress.  Each start is a full, converged fit;
    :attr:`FitResult.local_minima` lists the distinct optima, lowest cost
    first.  A start that fails (no finite optimum, or a Jacobian column that
    cannot be computed on the way) is left out; :class:`InputError` when
    every start failed.

    With ``screen`` (evaluations) every start first runs that many
    evaluations only, and the lowest-cost one alone goes on from where it
    stopped, with the full budget (``max_nfev`` of ``kw``): a start in a
    basin of far higher cost no longer spends the whole budget crawling to
    its floor.  The screened optima are listed among the local minima
    (``converged`` False where the screen stopped them).

    ``x_starts`` are further starts, full vectors as :func:`fit_records`
    takes them (e.g. the optimum of the same fit with G held: the free fit
    can then not end above it).
    """
    results = []
    first = {**kw, "max_nfev": min(screen, kw.get("max_nfev", 400))} if screen else kw
    for sD in sigma_D0s:
        for a0 in a0s:  # None: the best of fit_records' own start candidates
            try:
                results.append(fit_records(records, G0=G0, sigma_D0=float(sD), a0=a0, **first))
            except _START_FAILURES:
                continue
    for x in x_starts:
        try:
            results.append(fit_records(records, G0=G0, sigma_D0=float(np.exp(x[2])), x_start=x, **first))
        except _START_FAILURES:
            continue
    if not results:
        raise InputError("records", len(records), "no start of the fluidity fit gave a finite optimum")
    results.sort(key=lambda r: r.cost)
    best = results[0]
    if screen and not best.success:
        try:
            x = optimum_vector(best)
            cont = fit_records(records, G0=G0, sigma_D0=best.sigma_D, x_start=x, **kw)
            best = replace(cont, start=best.start, nfev=best.nfev + cont.nfev, wall_s=best.wall_s + cont.wall_s)
            results = sorted([best] + results[1:], key=lambda r: r.cost)
        except _START_FAILURES:
            pass  # the screened optimum stands, marked not converged
    return replace(best, local_minima=_distinct_minima(results), n_starts=len(results),
                   wall_s_all_starts=float(sum(r.wall_s for r in results)),
                   nfev_all_starts=int(sum(r.nfev for r in results)))


def _distinct_minima(results: list[FitResult]) -> tuple[LocalMinimum, ...]:
    """The optima of ``results`` (sorted by cost) that differ by more than 1 % in G, a or sigma_D."""
    minima: list[LocalMinimum] = []
    for r in results:
        v = np.log([r.G, r.a, r.sigma_D])
        if any(np.max(np.abs(v - np.log([m.G, m.a, m.sigma_D]))) < 0.01 for m in minima):
            continue
        minima.append(LocalMinimum(r.G, r.a, r.r, r.sigma_D, dict(r.stderr), r.cost, r.chi2_red, r.success, r.nfev,
                                   r.start.sigma_D, r.start.a, r.f0_groups))
    return tuple(minima)


def fitted_curve(fit: FitResult, rec: FitRecord, max_step: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The fitted model's strain over a record's fit window: (t, gamma) including the offset."""
    t, _, _ = rec.window()
    gm, _ = model_strain(fit.model, t, rec.history(), fit.f0[rec.name], max_step)
    return t, gm + fit.offsets[rec.name]
