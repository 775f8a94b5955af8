"""Uncertainties of the fluidity fit at its optimum: covariance, standard errors, correlations.

``cov = s^2 (J^T J)^-1`` at the optimum, ``s^2 = RSS / (N - p)``, inflated by
the residuals' correlation: model mismatch in DEM is smooth, neighbouring
residuals are not independent, and the effective number of samples is
``N (1 - rho) / (1 + rho)`` with ``rho`` the lag-1 autocorrelation of the
residuals.  The standard errors of G, a, r, sigma_D are
``value * stderr(ln value)`` (delta method); ``sigma_D = G sqrt(a/r)`` has
``ln sigma_D = ln G + (ln a - ln r)/2``.

The covariance needs every column of J: when one could not be computed at
the optimum, every standard error and covariance is NaN and
:attr:`Uncertainty.text` says which column failed and why.  A covariance from
a partly zero Jacobian would claim a parameter is either free or perfectly
known, and the marginal errors of all the others would be wrong with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..fluidity.models import SimpleModel
from .fit_problem import Jacobian, describe_failures

#: d(ln G, ln a, ln r) / d(ln G, ln a, ln sigma_D), from r = a (G / sigma_D)^2
TO_LOG_R = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [2.0, 1.0, -2.0]])
#: :attr:`Uncertainty.text` when every standard error is available
AVAILABLE = "available"


@dataclass(frozen=True)
class Uncertainty:
    """The fit's uncertainties at its optimum.

    Attributes
    ----------
    text : str
        :data:`AVAILABLE`, or the sentence saying why the rest is NaN.
    cov_full : array (p, p)
        Covariance of (ln G, ln a, ln sigma_D, ln f0 per group).
    cov_log : array (3, 3)
        Covariance of (ln G, ln a, ln r).
    stderr : dict
        Standard errors of G and sigma_D (Pa), a and r.
    corr_G_a_r, corr_G_a_sigmaD : array (3, 3)
        Correlation matrices of (ln G, ln a, ln r) and (ln G, ln a, ln sigma_D).
    cond_corr : dict
        Condition numbers of those two matrices (1 = independent).
    f0_stderr_rel : tuple of float
        Relative standard error of each group's initial fluidity.
    """

    text: str
    cov_full: np.ndarray
    cov_log: np.ndarray
    stderr: dict[str, float]
    corr_G_a_r: np.ndarray
    corr_G_a_sigmaD: np.ndarray
    cond_corr: dict[str, float]
    f0_stderr_rel: tuple[float, ...]


def residual_correlation(res: np.ndarray, rows: tuple[slice, ...]) -> tuple[float, float]:
    """Mean lag-1 autocorrelation ``rho`` of the residuals (per record, then averaged) and the inflation it implies.

    Returns
    -------
    rho : float
        Clipped to [0, 0.999]: anti-correlated residuals do not shrink the errors.
    inflation : float
        ``sqrt((1 + rho) / (1 - rho))``, the factor on the standard errors.
    """
    rhos = []
    for sl in rows:
        rr = res[sl]
        if len(rr) > 2 and np.dot(rr, rr) > 0:
            rhos.append(float(np.dot(rr[:-1], rr[1:]) / np.dot(rr, rr)))
    rho = float(np.clip(np.mean(rhos), 0.0, 0.999)) if rhos else 0.0
    return rho, math.sqrt((1 + rho) / (1 - rho))


def _corr(c: np.ndarray) -> np.ndarray:
    d = np.sqrt(np.clip(np.diag(c), 1e-300, None))
    return c / np.outer(d, d)


def uncertainty(jac: Jacobian, res: np.ndarray, dof: int, inflation: float, model: SimpleModel, *,
                fixed_G: bool = False) -> Uncertainty:
    """Covariance and standard errors from the Jacobian at the optimum, or NaN with the reason.

    Parameters
    ----------
    jac : Jacobian
        At the optimum (:meth:`~vane_dem.measure.fit_problem.Problem.jacobian_at`).
    res : array (N,)
        Residuals at the optimum.
    dof : int
        Degrees of freedom of ``s^2``.
    inflation : float
        Factor on the standard errors for correlated residuals (:func:`residual_correlation`).
    model : SimpleModel
        The fitted model (the delta method scales the log errors by its values).
    fixed_G : bool
        G was held fixed: its Jacobian column is zero, and the covariance
        (a pseudo-inverse) is the one given G; G's correlations are NaN and
        the condition numbers are those of the free shared parameters.
    """
    if not jac.complete:
        return unavailable(jac.matrix.shape[1], f"unavailable: at the optimum {describe_failures(jac.failures)}; "
                                                "the standard errors and covariances are NaN rather than built "
                                                "from a partial Jacobian")
    J = jac.matrix
    s2 = float(np.sum(res**2)) / dof
    cov = np.linalg.pinv(J.T @ J) * s2
    cov = cov * inflation**2
    c_sD = cov[:3, :3]  # (ln G, ln a, ln sigma_D)
    cl = TO_LOG_R @ c_sD @ TO_LOG_R.T  # (ln G, ln a, ln r)
    se_sD = np.sqrt(np.clip(np.diag(c_sD), 0, None))
    se_ln = np.sqrt(np.clip(np.diag(cl), 0, None))
    stderr = {"G": model.G * se_ln[0], "a": model.a * se_ln[1], "r": model.r * se_ln[2],
              "sigma_D": model.sigma_D * se_sD[2]}
    # conditioning of the shared parameters: eigenvalue ratio of their correlation matrix (1 = independent)
    free = slice(1, 3) if fixed_G else slice(0, 3)
    cr, cs = _corr(cl), _corr(c_sD)
    cond = {"G_a_r": float(np.linalg.cond(cr[free, free])), "G_a_sigmaD": float(np.linalg.cond(cs[free, free]))}
    if fixed_G:
        for c in (cr, cs):
            c[0, :] = c[:, 0] = np.nan
    f0_rel = tuple(float(math.sqrt(max(cov[i, i], 0.0))) for i in range(3, cov.shape[0]))
    return Uncertainty(AVAILABLE, cov, cl, stderr, cr, cs, cond, f0_rel)


def unavailable(n_params: int, text: str) -> Uncertainty:
    """Every covariance, standard error and correlation NaN, with the sentence saying why."""
    nan3 = np.full((3, 3), np.nan)
    return Uncertainty(text, np.full((n_params, n_params), np.nan), nan3.copy(),
                       {k: math.nan for k in ("G", "a", "r", "sigma_D")}, nan3.copy(), nan3.copy(),
                       {"G_a_r": math.nan, "G_a_sigmaD": math.nan}, (math.nan,) * (n_params - 3))
