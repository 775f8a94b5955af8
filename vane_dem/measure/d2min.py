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


def tail_threshold(values, *, p: float = 1e-3, floor: float = 0.0) -> dict[str, float]:
    """An event threshold on D2min taken from a reference distribution: what it exceeds in a share ``p`` of its values.

    A fixed threshold (the 0.05 d^2 of Amon et al.'s larger cells) finds no
    events in a cell a few grains wide, whose quiet grains sit decades
    lower.  The reference is the same packing at rest under the same load
    (the unmodulated hold): whatever its grains do there is the background
    -- elastic noise, rattlers, the hold's own creep -- and an event is a
    D2min beyond its (1 - p) quantile.  Empirical rather than the top of a
    fitted log-normal bulk: measured on the letter cell's holds, 84-89 % of
    the grain-windows lie at or below the dump's rounding floor and the rest
    spread over 15 decades, and a log-normal fit to them put the threshold
    anywhere between 4e-9 and 0.4 d^2 from one packing to the next.

    Parameters
    ----------
    values : array_like
        Reference D2min values, m^2 (any consistent unit; NaN ignored),
        pooled over the grains and windows of the reference run.
    p : float
        Share of the reference's values above the threshold, 0 < p < 1.
    floor : float
        The resolution: the largest D2min that position errors alone can give
        (:func:`vane_dem.measure.trajectory.d2min_noise_bound`); the
        threshold is never below it.

    Returns
    -------
    dict
        ``threshold`` (the values' unit), ``p``, ``n`` (values used),
        ``below_floor`` (share of them at or below the floor), ``basis``
        (``"quantile"``, or ``"floor"`` where the quantile is below it) and
        ``median`` of the values.

    Raises
    ------
    InputError
        p outside (0, 1), or fewer than 5 / p values (the quantile then rests
        on fewer than five of them).
    """
    if not 0.0 < p < 1.0:
        raise InputError("p", p, "a share strictly between 0 and 1")
    x = np.asarray(values, dtype=float).ravel()
    x = x[np.isfinite(x)]
    if len(x) * p < 5:
        raise InputError("values", f"{len(x)} D2min values", f"at least {int(np.ceil(5 / p))} for the {1 - p:g} quantile")
    q = float(np.quantile(x, 1.0 - p))
    return {"threshold": max(q, float(floor)), "p": float(p), "n": len(x),
            "below_floor": float(np.mean(x <= floor)), "basis": "quantile" if q >= floor else "floor",
            "median": float(np.median(x))}
