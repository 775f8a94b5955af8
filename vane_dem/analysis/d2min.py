"""Falk and Langer's non-affine displacement D2min of every grain between two frames.

For grain i, reference frame t - tau and current frame t, with neighbours j
within ``cutoff`` of i *in the reference frame*, relative vectors
d0_ij = x_j(t - tau) - x_i(t - tau) and d1_ij = x_j(t) - x_i(t), Falk and
Langer's (PRE 57, 7192, 1998) non-affine displacement is::

    D2min_i = min_J  sum_j |d1_ij - J d0_ij|^2,    J = X Y^-1,
    X = sum_j d1_ij d0_ij^T,   Y = sum_j d0_ij d0_ij^T.

It is in m^2 and, being a *sum* over neighbours, grows with the cutoff;
``per_neighbour=True`` divides by the neighbour count (mean squared
non-affine displacement, less biased at walls and the free surface, where
grains have fewer neighbours).  Thresholds are given in units of d^2.
The cell has fixed walls, so no minimum-image convention is applied.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputError, require_positive


def neighbour_pairs(positions: np.ndarray, cutoff: float) -> tuple[np.ndarray, np.ndarray]:
    """Directed neighbour pairs (i, j), i != j, closer than ``cutoff``.

    Parameters
    ----------
    positions : ndarray, shape (n, 3)
        Positions, m.
    cutoff : float
        Neighbour distance, m.

    Returns
    -------
    i, j : ndarray of intp
        Every unordered pair appears twice, as (i, j) and (j, i).
    """
    pairs = cKDTree(positions).query_pairs(cutoff, output_type="ndarray")
    return np.concatenate([pairs[:, 0], pairs[:, 1]]), np.concatenate([pairs[:, 1], pairs[:, 0]])


def _per_grain_sum(i: np.ndarray, weights: np.ndarray, n: int) -> np.ndarray:
    return np.bincount(i, weights=weights, minlength=n)


def d2min(reference: np.ndarray, current: np.ndarray, cutoff: float | None = None, *,
          pairs: tuple[np.ndarray, np.ndarray] | None = None, min_neighbours: int = 6,
          max_condition: float = 1e6, per_neighbour: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Falk–Langer non-affine displacement of every grain between two frames.

    Parameters
    ----------
    reference, current : ndarray, shape (n, 3)
        Positions at the start and end of the window, m (float64 advised).
    cutoff : float, optional
        Neighbour distance in the reference frame, m.  Needed unless
        ``pairs`` is given.
    pairs : (ndarray, ndarray), optional
        Directed neighbour pairs from :func:`neighbour_pairs`.
    min_neighbours : int
        Grains with fewer neighbours get NaN: with 3 the fit is exact and
        D2min is trivially 0.
    max_condition : float
        Grains whose neighbour matrix Y has a condition number above this
        (neighbours nearly coplanar) get NaN.
    per_neighbour : bool
        Divide by the neighbour count (m^2 per neighbour).

    Returns
    -------
    d2 : ndarray of float64, shape (n,)
        D2min, m^2 (NaN where undefined).
    n_neighbours : ndarray of int, shape (n,)
        Neighbours of each grain in the reference frame.
    """
    x0 = np.asarray(reference, dtype=np.float64)
    x1 = np.asarray(current, dtype=np.float64)
    if x0.shape != x1.shape or x0.ndim != 2 or x0.shape[1] != 3:
        raise InputError("positions", f"{x0.shape} and {x1.shape}", "two arrays of the same shape (n, 3)")
    n = len(x0)
    if pairs is None:
        if cutoff is None:
            raise InputError("cutoff", cutoff, "a neighbour distance in m, or explicit pairs")
        pairs = neighbour_pairs(x0, require_positive("cutoff", cutoff))
    i, j = pairs
    d0 = x0[j] - x0[i]
    d1 = x1[j] - x1[i]
    count = np.bincount(i, minlength=n)

    # 3x3 sums per grain with bincount: vectorised, no Python loop over grains
    X = np.empty((n, 3, 3))
    Y = np.empty((n, 3, 3))
    for a in range(3):
        for b in range(3):
            X[:, a, b] = _per_grain_sum(i, d1[:, a] * d0[:, b], n)
            Y[:, a, b] = _per_grain_sum(i, d0[:, a] * d0[:, b], n) if b >= a else Y[:, b, a]

    ok = count >= min_neighbours
    eig = np.linalg.eigvalsh(Y[ok])
    good = eig[:, 0] > eig[:, 2] / max_condition
    ok[np.flatnonzero(ok)[~good]] = False

    J = np.full((n, 3, 3), np.nan)
    # Y is symmetric, so J^T = Y^-1 X^T
    J[ok] = np.swapaxes(np.linalg.solve(Y[ok], np.swapaxes(X[ok], 1, 2)), 1, 2)
    # explicit residuals rather than sum|d1|^2 - tr(J X^T): no cancellation, never negative
    resid = d1 - np.einsum("pab,pb->pa", J[i], d0)
    d2 = _per_grain_sum(i, np.einsum("pa,pa->p", resid, resid), n)
    d2[~ok] = np.nan
    if per_neighbour:
        d2[ok] /= count[ok]
    return d2, count


# --------------------------------------------------------------------------
# where the rearrangements begin: the tail of a measured distribution

#: robust scale of a normal law from its median absolute deviation
_MAD_TO_SIGMA = 1.4826


def tail_threshold(values, *, z: float = 3.09) -> dict[str, float]:
    """An event threshold on D2min taken from the measured distribution: the top of its bulk.

    A fixed threshold (the 0.05 d^2 of Amon et al.'s larger cells) finds no
    events in a cell a few grains wide, whose elastic (affine-noise) bulk
    sits decades lower; the bulk's own width sets where "large" begins.
    The bulk is taken as log-normal and located robustly: mu = median of
    ln D2min, s = 1.4826 x the median absolute deviation of ln D2min (both
    insensitive to a tail holding up to a quarter of the values).  The
    threshold is exp(mu + z s): with z = 3.09 a bulk value exceeds it with
    probability 1e-3, so what lies above it is the tail.

    Parameters
    ----------
    values : array_like
        D2min values, m^2 (any consistent unit; NaN and values <= 0 ignored),
        pooled over the grains and windows of the reference run.
    z : float
        Threshold in robust standard deviations of ln D2min above its median.

    Returns
    -------
    dict
        ``threshold`` (the values' unit), ``log_median`` and ``log_scale``
        (mu and s, natural log of the unit), ``z``, ``n`` (values used) and
        ``tail_fraction`` (share of them above the threshold; 1e-3 for a
        purely log-normal bulk).

    Raises
    ------
    InputError
        Fewer than 10 positive values, a zero spread, or a non-positive z.
    """
    require_positive("z", z)
    x = np.asarray(values, dtype=float).ravel()
    x = x[np.isfinite(x) & (x > 0)]
    if len(x) < 10:
        raise InputError("values", f"{len(x)} positive D2min values", "at least 10 to locate the bulk")
    lx = np.log(x)
    mu = float(np.median(lx))
    s = _MAD_TO_SIGMA * float(np.median(np.abs(lx - mu)))
    if not s > 0:
        raise InputError("values", "D2min values with no spread", "a distribution with a bulk of finite width")
    thr = float(np.exp(mu + z * s))
    return {"threshold": thr, "log_median": mu, "log_scale": s, "z": float(z), "n": len(x),
            "tail_fraction": float(np.mean(x > thr))}
