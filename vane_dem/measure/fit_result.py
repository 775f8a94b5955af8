"""What the fluidity fit returns: the fitted parameters, their uncertainties and every optimum found.

Plain typed dataclasses, read by the study layer by attribute
(:func:`vane_dem.measure.fit.fit_records` builds them).  Units: G and
sigma_D in Pa, a and r dimensionless, fluidities in 1/s, times in s.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..fluidity.models import SimpleModel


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
        Covariance of (ln G, ln a, ln r); NaN where the uncertainties are unavailable.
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
        ``"available"``, or a sentence saying which Jacobian column could
        not be computed at the optimum and why: the standard errors,
        covariances, correlations and condition numbers are then NaN, never
        built from a partial Jacobian.
    local_minima : tuple of LocalMinimum
        Distinct optima of :func:`fit_multistart`, lowest cost first.
    n_starts, nfev_all_starts : int
    wall_s_all_starts : float
        Over every start of :func:`fit_multistart` (this fit alone otherwise).
    fixed : tuple of str
        Parameters held at their starting value (``("G",)``: G fixed to an
        independent measurement); their standard error is 0.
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
    fixed: tuple[str, ...] = ()
    at_bound: tuple[str, ...] = ()

    @property
    def model(self) -> SimpleModel:
        return SimpleModel(self.G, self.a, self.r)
