"""The least-squares problem of the fluidity fit: parameters, residuals and their Jacobian.

Parameters
----------
The vector ``x`` is ``(ln G, ln a, ln sigma_D, ln f0 per group)``: G and
sigma_D in Pa, a dimensionless, f0 in 1/s; ``r = a (G / sigma_D)^2``.
Logarithms keep every parameter positive and make the steps relative.

Residuals
---------
Record ``k`` contributes ``(gamma_model - gamma_k) / noise_k``, centred
(its strain offset projected out: for any model the best offset is the mean
residual).  A model that cannot be evaluated (a parameter out of range) gives
the wall value :data:`WALL` everywhere, and a non-finite residual is replaced
by it: the optimiser sees a large, finite cost and steps back.

Jacobian
--------
Central differences in ``x``.  The f0 columns reuse the record's
propagators (only the Moebius action depends on f0), the three shared
columns cost six more integrations per record.  Each column is computed on
its own, and a column that cannot be computed (a perturbed parameter makes
the model invalid, or its strain non-finite) is *named*, never filled with
zeros: :meth:`Problem.jacobian_at` reports it for the covariance step, and
:meth:`Problem.jacobian` (the optimiser's callback) raises
:class:`JacobianError`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, RunError
from ..fluidity.models import SimpleModel
from .fit_data import RecordData

#: central-difference steps in the logarithms: shared parameters (ln G, ln a, ln sigma_D) and ln f0
H_SHARED, H_F0 = 1e-5, 1e-6
#: what evaluating a trial model may raise: a parameter out of range, a model the fluidity code refuses
EVALUATION_ERRORS = (ValueError, InputError, FloatingPointError, OverflowError)
#: residual standing in for one that cannot be computed: a wall the optimiser steps back from
WALL = 1e6
#: names of the shared parameters, in the order of ``x``
SHARED = ("ln G", "ln a", "ln sigma_D")


def model_of(x_shared: np.ndarray) -> SimpleModel:
    """The model of ``(ln G, ln a, ln sigma_D)``; ValueError when a parameter overflows or underflows."""
    G, a, sD = (float(v) for v in np.exp(x_shared))
    if not all(math.isfinite(v) and 0 < v < 1e300 for v in (G, a, sD)):
        raise ValueError("parameter out of range")
    return SimpleModel.from_threshold(G, a, sD)


class JacobianError(RunError):
    """A Jacobian column could not be computed during the optimisation.

    Parameters
    ----------
    failures : dict
        ``{parameter name: why its column failed}``.
    """

    def __init__(self, failures: dict[str, str]):
        self.failures = dict(failures)
        super().__init__("the fluidity fit's Jacobian could not be computed: " + describe_failures(failures))


def describe_failures(failures: dict[str, str]) -> str:
    """One sentence naming each failed column and why."""
    return "; ".join(f"the column of {name} failed ({why})" for name, why in failures.items())


@dataclass(frozen=True)
class Jacobian:
    """The Jacobian of the residuals at one point, with the columns that could not be computed.

    Attributes
    ----------
    matrix : array (N, p)
        d residual / d x; a failed column is NaN.
    failures : dict
        ``{parameter name: why}`` for each failed column (empty when complete).
    """

    matrix: np.ndarray
    failures: dict[str, str] = field(default_factory=dict)

    @property
    def complete(self) -> bool:
        return not self.failures


class _ColumnFailed(Exception):
    """Internal: one column's evaluation failed (the message says why)."""


def _why(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


class Problem:
    """Residuals and Jacobian of the fit over prepared records.

    Parameters
    ----------
    data : tuple of RecordData
        The records, in the order of the residual vector.
    groups : tuple of str
        Names of the f0 groups, in the order of ``x[3:]``.
    """

    def __init__(self, data: tuple[RecordData, ...], groups: tuple[str, ...]):
        self.data, self.groups = data, groups
        self.n_samples = sum(d.n for d in data)
        self.n_params = len(SHARED) + len(groups)
        self.names = SHARED + tuple(f"ln f0[{g}]" for g in groups)
        # rows of each record in the residual vector
        ends = np.cumsum([d.n for d in data])
        self.rows = tuple(slice(int(e - d.n), int(e)) for d, e in zip(data, ends))

    def full(self, x: np.ndarray) -> np.ndarray:
        """The full parameter vector: ``x`` itself (see :meth:`FixedModulus.full`)."""
        return np.asarray(x, dtype=float)

    def reduce(self, x_full: np.ndarray) -> np.ndarray:
        """The optimiser's vector of a full one: itself."""
        return np.asarray(x_full, dtype=float)

    def record_residuals(self, model: SimpleModel, k: int, f0s) -> np.ndarray:
        """Centred, scaled residuals of record ``k`` for each initial fluidity (rows); may be non-finite."""
        d = self.data[k]
        gm, _, _ = d.prepared.solve(model, f0s)
        r = (d.observe(gm) - d.observed()) / d.noise
        return r - r.mean(axis=1, keepdims=True)

    def residuals(self, x: np.ndarray) -> np.ndarray:
        """The residual vector at ``x`` (length N), walls where the model cannot be evaluated."""
        try:
            model = model_of(x[:3])
            f0 = np.exp(x[3:])
            out = [self.record_residuals(model, k, [f0[d.group]])[0] for k, d in enumerate(self.data)]
        except EVALUATION_ERRORS:
            return np.full(self.n_samples, WALL)
        r = np.concatenate(out)
        return np.where(np.isfinite(r), r, WALL)

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """The optimiser's Jacobian callback: the complete matrix, or :class:`JacobianError`.

        A column that cannot be computed is not filled in.  Silently zero would
        tell the optimiser that the parameter has no effect (and ``x_scale='jac'``
        would then scale it as a free direction): the step and the convergence
        test would rest on a column that does not exist.  A finite difference of
        :meth:`residuals` instead would difference against the wall that stands
        in for the invalid model: a gradient of the wall, not of the model.  The
        column fails only where a relative step of 1e-5 (1e-6 for f0) takes a
        parameter out of the model's valid range, i.e. this start has run to the
        edge of the domain; the fit reports the start failed and
        :func:`~vane_dem.measure.fit.fit_multistart` keeps the others.
        """
        jac = self.jacobian_at(x)
        if not jac.complete:
            raise JacobianError(jac.failures)
        return jac.matrix

    def jacobian_at(self, x: np.ndarray, skip: tuple[int, ...] = ()) -> Jacobian:
        """Every column that can be computed at ``x``; the others NaN and named in ``failures``.

        The shared columns in ``skip`` (0 = ln G) are not computed and stay
        zero: parameters held fixed (:class:`FixedModulus`).
        """
        J = np.zeros((self.n_samples, self.n_params))
        failures: dict[str, str] = {}
        try:
            model = model_of(x[:3])
        except EVALUATION_ERRORS as exc:
            J[:] = np.nan
            return Jacobian(J, {"every parameter": f"the model at this point is invalid, {_why(exc)}"})
        f0 = np.exp(x[3:])
        for i in range(len(self.groups)):
            try:
                self._f0_column(J, model, f0, i)
            except _ColumnFailed as exc:
                J[:, 3 + i] = np.nan
                failures[self.names[3 + i]] = str(exc)
        for j in range(3):
            if j in skip:
                continue
            try:
                J[:, j] = self._shared_column(x, f0, j)
            except _ColumnFailed as exc:
                J[:, j] = np.nan
                failures[self.names[j]] = str(exc)
        return Jacobian(J, failures)

    def _perturbed(self, model: SimpleModel, k: int, f0s, where: str) -> np.ndarray:
        """:meth:`record_residuals`, or :class:`_ColumnFailed` saying where and why they cannot be computed."""
        try:
            rr = self.record_residuals(model, k, f0s)
        except EVALUATION_ERRORS as exc:
            raise _ColumnFailed(f"record {self.data[k].name} at {where}: {_why(exc)}") from exc
        if not np.all(np.isfinite(rr)):
            raise _ColumnFailed(f"record {self.data[k].name} at {where}: non-finite strain")
        return rr

    def _f0_column(self, J: np.ndarray, model: SimpleModel, f0: np.ndarray, i: int) -> None:
        """Fill the column of ln f0 of group ``i``: its records, both perturbations from one set of propagators."""
        where = f"{self.names[3 + i]} +-{H_F0:g}"
        for k, d in enumerate(self.data):
            if d.group != i:
                continue
            fk = f0[i]
            up, down = self._perturbed(model, k, [fk * math.exp(H_F0), fk * math.exp(-H_F0)], where)
            J[self.rows[k], 3 + i] = (up - down) / (2 * H_F0)

    def _shared_column(self, x: np.ndarray, f0: np.ndarray, j: int) -> np.ndarray:
        """Column ``j`` of (ln G, ln a, ln sigma_D): every record at x +- H_SHARED along it."""
        sides = []
        for sgn in (1.0, -1.0):
            xm = x[:3].copy()
            xm[j] += sgn * H_SHARED
            where = f"{SHARED[j]} {sgn * H_SHARED:+g}"
            try:
                m = model_of(xm)
            except EVALUATION_ERRORS as exc:
                raise _ColumnFailed(f"the model at {where}: {_why(exc)}") from exc
            sides.append(np.concatenate([self._perturbed(m, k, [f0[d.group]], where)[0]
                                         for k, d in enumerate(self.data)]))
        return (sides[0] - sides[1]) / (2 * H_SHARED)


class FixedModulus:
    """The fit's :class:`Problem` with G held at a value measured independently (the lock-in G').

    The optimiser sees ``(ln a, ln sigma_D, ln f0 per group)`` -- without
    ``ln sigma_D`` too when ``sigma_D`` is also held (one point of the cost
    profile in sigma_D).  :meth:`full` puts the held values back, so that
    everything downstream (the model, the per-record results) reads the full
    vector.  The Jacobian at the optimum (:meth:`jacobian_at`) has the held
    columns zero: with ``pinv`` the covariance is then the one given them,
    with zero variance for the held parameters.

    Parameters
    ----------
    problem : Problem
    G : float
        The fixed modulus, Pa (> 0).
    sigma_D : float, optional
        A fixed threshold too, Pa (> 0).
    """

    def __init__(self, problem: Problem, G: float, sigma_D: float | None = None):
        held = {0: G} if sigma_D is None else {0: G, 2: sigma_D}
        for j, v in held.items():
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"a fixed {SHARED[j][3:]} must be a positive finite number of Pa, not {v!r} "
                                 f"(fixed modulus / threshold)")
        self.problem = problem
        self.held = {j: math.log(v) for j, v in held.items()}
        self.free = np.array([j for j in range(problem.n_params) if j not in self.held])
        self.data, self.groups, self.rows = problem.data, problem.groups, problem.rows
        self.n_samples, self.n_params = problem.n_samples, len(self.free)
        self.names = tuple(problem.names[j] for j in self.free)

    def full(self, x: np.ndarray) -> np.ndarray:
        """The full parameter vector of the reduced ``x``, the held values in their places."""
        out = np.empty(self.problem.n_params)
        out[self.free] = x
        for j, v in self.held.items():
            out[j] = v
        return out

    def reduce(self, x_full: np.ndarray) -> np.ndarray:
        """The reduced vector of a full one (the held entries dropped)."""
        return np.asarray(x_full, dtype=float)[self.free]

    def residuals(self, x: np.ndarray) -> np.ndarray:
        """:meth:`Problem.residuals` with the held values."""
        return self.problem.residuals(self.full(x))

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """:meth:`Problem.jacobian` without the held columns (which are not computed)."""
        jac = self.jacobian_at(x)
        if not jac.complete:
            raise JacobianError(jac.failures)
        return jac.matrix[:, self.free]

    def jacobian_at(self, x: np.ndarray) -> Jacobian:
        """The full Jacobian at ``x`` (reduced) with the held columns zero: they are not parameters here."""
        return self.problem.jacobian_at(self.full(x), skip=tuple(self.held))
