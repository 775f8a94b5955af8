"""Exact-structure integrator of the simple fluidity model: a Riccati equation made linear.

Why not a generic ODE solver
----------------------------
Under an imposed stress the simple model closes on the fluidity alone.
Eliminating the strain rate, ``dgamma/dt = (dsigma/dt + f sigma)/G``, turns
Eq. (2) of the letter into a scalar **Riccati equation**::

    df/dt = q0(t) + q1(t) f + q2(t) f^2,
    q0 = k sigma_dot^2,  q1 = 2 k sigma sigma_dot,  q2 = k sigma^2 - a,  k = r / G^2.

Writing ``f = w / v`` makes it the *linear* system ``d(v, w)/dt = A(t) (v, w)``
with ``A = [[0, -q2], [q0, q1]]``.  Everything hard about the problem --
10^5 periods, a fluidity spanning 1e-10..1e3 1/s, the long 1/t creep, the
finite-time blow-up above threshold -- becomes easy for a linear system:

* each step is the 2x2 matrix ``exp(Omega)`` of a 4th-order Magnus expansion
  (exact for a constant stress, whatever the step);
* the steps are composed by a parallel prefix product, so a whole record is a
  handful of vectorised numpy passes, not a Python loop over steps;
* for a periodic stress the map over one period is a fixed 2x2 matrix M (the
  monodromy), so n periods are ``M^n`` in closed form and the exact periodic
  steady state is the dominant eigenvector of M -- no iteration at all.

``f = w / v`` is non-negative as long as ``v > 0``; ``v`` crossing zero is the
model's finite-time divergence of the fluidity (the flowing regime), which is
reported, not integrated through.

Units: t in s, f in 1/s, stresses in Pa, strain dimensionless.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .models import SimpleModel

_SQ3_6 = math.sqrt(3.0) / 6.0
_SQ3_12 = math.sqrt(3.0) / 12.0
_MAX_DIRECT = 10_000_000  # periods iterated one by one when the period map has no fixed point


def magnus_steps(model: SimpleModel, history, nodes: np.ndarray) -> np.ndarray:
    """One 4th-order Magnus propagator per interval of ``nodes``.

    Parameters
    ----------
    model : SimpleModel
    history : StressHistory
        Its rate must be smooth inside every interval (put breaks on nodes).
    nodes : array, shape (n+1,)
        Increasing times, s.

    Returns
    -------
    array, shape (n, 2, 2)
        ``exp(Omega_k)`` up to a positive factor (only the projective action
        on (v, w) matters for f = w/v), each scaled to unit max-norm.
    """
    h = np.diff(nodes)
    t1, t2 = gauss_points(nodes)
    return magnus_from_stress(model, h, history.sigma(t1), history.rate(t1), history.sigma(t2), history.rate(t2))


def gauss_points(nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two Gauss-Legendre points of each interval of ``nodes`` (where :func:`magnus_steps` samples the stress)."""
    h = np.diff(nodes)
    tm = 0.5 * (nodes[1:] + nodes[:-1])
    return tm - _SQ3_6 * h, tm + _SQ3_6 * h


def magnus_from_stress(model: SimpleModel, h, s1, sd1, s2, sd2) -> np.ndarray:
    """:func:`magnus_steps` from the stress and its rate already sampled at the Gauss points.

    ``h`` are the interval lengths (s), ``s1, sd1`` / ``s2, sd2`` the stress
    (Pa) and stress rate (Pa/s) at the first / second Gauss point of each
    interval (:func:`gauss_points`).  Lets a caller that integrates the same
    history under many models (a fit) sample the history once.
    """
    k = model.r / model.G**2
    a0, a1, a2 = k * sd1 * sd1, 2.0 * k * s1 * sd1, k * s1 * s1 - model.a
    b0, b1, b2 = k * sd2 * sd2, 2.0 * k * s2 * sd2, k * s2 * s2 - model.a
    # Omega = h/2 (A1 + A2) + sqrt(3)/12 h^2 [A2, A1], with A = [[0, -q2], [q0, q1]]
    o11 = np.zeros_like(h)
    o12 = -0.5 * h * (a2 + b2)
    o21 = 0.5 * h * (a0 + b0)
    o22 = 0.5 * h * (a1 + b1)
    c = _SQ3_12 * h * h
    # [B, A] for B = A(t2), A = A(t1): entries written out (2x2, cheap and exact)
    c11 = (-b2) * a0 - (-a2) * b0
    c12 = (-b2) * a1 - (-a2) * b1
    c21 = b1 * a0 - a1 * b0
    c22 = b0 * (-a2) - a0 * (-b2)
    o11 = o11 + c * c11
    o12 = o12 + c * c12
    o21 = o21 + c * c21
    o22 = o22 + c * c22
    # exp of a 2x2 matrix: Omega = tau I + N with N traceless, N^2 = d I
    tau = 0.5 * (o11 + o22)
    n11 = o11 - tau
    d = n11 * n11 + o12 * o21
    cosh_part, sinhc = _cosh_sinhc(d)
    # the factor exp(tau) is dropped on purpose: f = w/v ignores positive scales
    M = np.empty(h.shape + (2, 2))
    M[:, 0, 0] = cosh_part + sinhc * n11
    M[:, 0, 1] = sinhc * o12
    M[:, 1, 0] = sinhc * o21
    M[:, 1, 1] = cosh_part - sinhc * n11
    return _normalise(M)


def _cosh_sinhc(d):
    """cosh(sqrt d) and sinh(sqrt d)/sqrt d, for d of either sign, accurate near 0."""
    ad = np.abs(d)
    small = ad < 1e-6
    x = np.sqrt(np.where(small, 1.0, ad))
    pos = d > 0
    ch = np.where(pos, np.cosh(np.minimum(x, 700.0)), np.cos(x))
    sc = np.where(pos, np.sinh(np.minimum(x, 700.0)) / x, np.sin(x) / x)
    ch = np.where(small, 1.0 + d / 2.0 + d * d / 24.0, ch)
    sc = np.where(small, 1.0 + d / 6.0 + d * d / 120.0, sc)
    return ch, sc


def _normalise(M):
    s = np.abs(M).max(axis=(-2, -1), keepdims=True)
    return M / s


def prefix_products(M: np.ndarray) -> np.ndarray:
    """Running products ``P_k = M_k ... M_1`` (k = 1..n), each scaled to unit max-norm.

    A Hillis-Steele scan: ceil(log2 n) vectorised passes of 2x2 products, so
    a record of 10^6 steps costs ~20 numpy operations instead of 10^6 Python
    iterations.  Scaling by positive numbers keeps the projective action.
    """
    # the four entries as separate contiguous arrays: 2x2 products written out are several
    # times faster than batched ``@`` on (n, 2, 2) stacks
    p11, p12, p21, p22 = (np.ascontiguousarray(M[:, i, j]) for i, j in ((0, 0), (0, 1), (1, 0), (1, 1)))
    d = 1
    n = M.shape[0]
    while d < n:
        a11, a12, a21, a22 = p11[d:], p12[d:], p21[d:], p22[d:]
        b11, b12, b21, b22 = p11[:-d], p12[:-d], p21[:-d], p22[:-d]
        c11 = a11 * b11 + a12 * b21
        c12 = a11 * b12 + a12 * b22
        c21 = a21 * b11 + a22 * b21
        c22 = a21 * b12 + a22 * b22
        sc = np.maximum(np.maximum(np.abs(c11), np.abs(c12)), np.maximum(np.abs(c21), np.abs(c22)))
        p11[d:], p12[d:], p21[d:], p22[d:] = c11 / sc, c12 / sc, c21 / sc, c22 / sc
        d *= 2
    P = np.empty(M.shape)
    P[:, 0, 0], P[:, 0, 1], P[:, 1, 0], P[:, 1, 1] = p11, p12, p21, p22
    return P


def mobius(P: np.ndarray, f0) -> tuple[np.ndarray, np.ndarray]:
    """Apply propagators P (..., 2, 2) to the fluidity f0: return (f, v).

    ``v > 0`` means the solution exists up to that time; ``v <= 0`` means the
    fluidity has diverged on the way (f passed through infinity).
    """
    v = P[..., 0, 0] + P[..., 0, 1] * f0
    w = P[..., 1, 0] + P[..., 1, 1] * f0
    with np.errstate(divide="ignore", invalid="ignore"):
        f = w / v
    return f, v


def one_sided_rates(history, nodes):
    """Stress rate at the left end (t_k+) and right end (t_{k+1}-) of each interval, Pa/s.

    Parameters
    ----------
    history : StressHistory
        The applied stress.
    nodes : array (n,)
        Integration nodes, s.

    Returns
    -------
    rate_left, rate_right : array (n-1,)
        The rate just inside each interval, evaluated a relative 1e-9 of the
        step from its ends so that a kink on a node is seen from the right side
        (the end-corrected trapezoid of :func:`hermite_pieces` needs them).
    """
    h = np.diff(nodes)
    nudge = 1e-9 * h
    return history.rate(nodes[:-1] + nudge), history.rate(nodes[1:] - nudge)


def hermite_pieces(h, g, gdot_left, gdot_right):
    """Integral of g over each interval by the end-corrected trapezoid rule (4th order).

    ``int_k g = h/2 (g_k + g_k+1) + h^2/12 (g'_k+ - g'_k+1-)``, with one-sided
    derivatives so that kinks on nodes keep the order.  ``g`` has the nodes on
    its last axis (leading axes broadcast), the derivatives the intervals.
    """
    return 0.5 * h * (g[..., :-1] + g[..., 1:]) + h * h / 12.0 * (gdot_left - gdot_right)


def fluidity_and_strain(model: SimpleModel, nodes, P, sig, rate_left, rate_right, f0):
    """Fluidity and strain on ``nodes`` for each initial fluidity, from the propagators ``P``.

    Parameters
    ----------
    nodes : array (n,)
        Integration nodes, s; ``P`` (n-1, 2, 2) are the running products from ``nodes[0]``.
    sig : array (n,)
        Stress on the nodes, Pa; ``rate_left``/``rate_right`` (n-1,) the
        one-sided stress rates at each interval's ends, Pa/s.
    f0 : array (k,)
        Initial fluidities, 1/s; they share the propagators.

    Returns
    -------
    f, gamma, alive : arrays (k, n)
        Fluidity (1/s; 0 past a divergence), strain relative to ``nodes[0]``
        and whether the solution still exists at each node.
    """
    f0 = np.atleast_1d(np.asarray(f0, dtype=float))
    f_rest, v = mobius(P, f0[:, None])
    f = np.concatenate([f0[:, None], f_rest], axis=1)
    alive = np.minimum.accumulate(np.concatenate([np.ones((f0.size, 1), bool), v > 0], axis=1), axis=1)
    f = np.where(alive, f, 0.0)
    # g = f sigma; dg/dt = fdot sigma + f sigma_dot, one-sided at both ends of each interval
    fd_l = model.fdot(f[:, :-1], sig[:-1], rate_left)
    fd_r = model.fdot(f[:, 1:], sig[1:], rate_right)
    pieces = hermite_pieces(np.diff(nodes), f * sig, fd_l * sig[:-1] + f[:, :-1] * rate_left,
                            fd_r * sig[1:] + f[:, 1:] * rate_right)
    cum = np.concatenate([np.zeros((f0.size, 1)), np.cumsum(pieces, axis=1)], axis=1)
    return f, ((sig - sig[0]) + cum) / model.G, alive


def build_nodes(history, t0: float, t1: float, t_eval=None, max_step: float | None = None) -> np.ndarray:
    """Integration nodes on [t0, t1]: t_eval, the history's breaks, and a max-step grid."""
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
        raise InputError("t_span", (t0, t1), "must be finite with t1 > t0")
    parts = [np.array([t0, t1]), history.breaks(t0, t1)]
    if t_eval is not None:
        parts.append(np.asarray(t_eval, dtype=float))
    nodes = np.unique(np.concatenate(parts))
    nodes = nodes[(nodes >= t0) & (nodes <= t1)]
    if max_step is not None:
        # subdivide every interval longer than max_step uniformly
        h = np.diff(nodes)
        m = np.maximum(1, np.ceil(h / max_step - 1e-12).astype(int))
        if np.any(m > 1):
            frac = [np.arange(mi) / mi for mi in m]
            starts = np.repeat(nodes[:-1], m)
            steps = np.repeat(h, m)
            nodes = np.concatenate([starts + steps * np.concatenate(frac), nodes[-1:]])
    return nodes


@dataclass(frozen=True)
class Trajectory:
    """The fluidity model's response to an imposed stress.

    Attributes
    ----------
    t : array
        Times, s.
    sigma : array
        Imposed stress, Pa.
    f : array
        Fluidity, 1/s.
    gamma : array
        Shear strain, dimensionless.
    gamma_dot : array
        Shear rate, 1/s.
    blowup_time : float or None
        Time (s) at which the fluidity diverged (flowing regime), if it did;
        the arrays stop just before it.
    """

    t: np.ndarray
    sigma: np.ndarray
    f: np.ndarray
    gamma: np.ndarray
    gamma_dot: np.ndarray
    blowup_time: float | None = None

    units = {"t": "s", "sigma": "Pa", "f": "1/s", "gamma": "1", "gamma_dot": "1/s"}


def integrate_simple(
    model: SimpleModel,
    history,
    t_eval,
    f0: float,
    *,
    gamma0: float = 0.0,
    max_step: float | None = None,
    t_start: float | None = None,
) -> Trajectory:
    """Integrate the simple model under ``history`` and return it at ``t_eval``.

    Parameters
    ----------
    model : SimpleModel
    history : StressHistory
    t_eval : array
        Increasing output times, s.  Integration starts at ``t_start``
        (default ``t_eval[0]``) with fluidity ``f0`` (1/s) and strain ``gamma0``.
    max_step : float, optional
        Largest step, s.  Needed where the stress varies inside an interval
        of ``t_eval`` (a period should hold >= 32 steps for 1e-8 accuracy);
        a constant stress is integrated exactly whatever the step.

    Returns
    -------
    Trajectory
        Stops at the last output time before a blow-up, if one happens.
    """
    t_eval = np.asarray(t_eval, dtype=float)
    if t_eval.ndim != 1 or t_eval.size < 1 or np.any(np.diff(t_eval) <= 0):
        raise InputError("t_eval", f"shape {t_eval.shape}", "must be a strictly increasing 1-D array")
    if not (math.isfinite(f0) and f0 >= 0):
        raise InputError("f0", f0, "must be finite and >= 0")
    t0 = float(t_eval[0]) if t_start is None else float(t_start)
    if t_eval.size == 1 and t_eval[0] == t0:
        s = history.sigma(t_eval)
        return Trajectory(t_eval, s, np.array([f0]), np.array([gamma0]), (history.rate(t_eval) + f0 * s) / model.G)
    nodes = build_nodes(history, t0, float(t_eval[-1]), t_eval, max_step)
    P = prefix_products(magnus_steps(model, history, nodes))
    sig = history.sigma(nodes)
    rl, rr = one_sided_rates(history, nodes)
    (f,), (gamma,), (alive,) = fluidity_and_strain(model, nodes, P, sig, rl, rr, [f0])
    gamma = gamma0 + gamma
    blowup = None
    if not np.all(alive):
        first = int(np.argmin(alive))
        blowup = float(nodes[first])  # to within one step
        nodes, f, sig, gamma = nodes[:first], f[:first], sig[:first], gamma[:first]
    idx = np.searchsorted(nodes, t_eval[t_eval <= nodes[-1]])
    te = nodes[idx]
    gdot = (history.rate(te) + f[idx] * sig[idx]) / model.G
    return Trajectory(te, sig[idx], f[idx], gamma[idx], gdot, blowup)


class PeriodMap:
    """The exact map of the simple model over one period of a periodic stress.

    Parameters
    ----------
    model : SimpleModel
    history : StressHistory
        Periodic (``history.period`` not None), evaluated on [t0, t0 + period].
    steps : int
        Magnus steps per period (before the breaks are added).
    t0 : float
        Phase at which periods start, s.

    Notes
    -----
    ``M`` (2x2) advances (v, w) by one period; the fluidity after n periods
    from ``f`` is the Moebius action of ``M^n``, evaluated in closed form from
    the eigen-decomposition of M.  The attracting fixed point -- the exact
    periodic steady state -- is M's dominant eigenvector.
    """

    def __init__(self, model: SimpleModel, history, steps: int = 256, t0: float = 0.0):
        if history.period is None:
            raise InputError("history", type(history).__name__, "must be periodic for a period map")
        if steps < 4:
            raise InputError("steps", steps, "must be >= 4")
        self.model, self.history, self.steps = model, history, int(steps)
        self.period = float(history.period)
        self.t0 = float(t0)
        self.nodes = build_nodes(history, self.t0, self.t0 + self.period, max_step=self.period / steps)
        self.P = prefix_products(magnus_steps(model, history, self.nodes))
        self.M = self.P[-1]
        self._sig = history.sigma(self.nodes)
        self._rl, self._rr = one_sided_rates(history, self.nodes)
        m11, m12, m21, m22 = self.M[0, 0], self.M[0, 1], self.M[1, 0], self.M[1, 1]
        tr, det = m11 + m22, m11 * m22 - m12 * m21
        disc = tr * tr - 4.0 * det
        self.hyperbolic = bool(disc > 0 and det > 0)
        if self.hyperbolic:
            sq = math.sqrt(disc)
            # both roots without cancellation
            lam1 = 0.5 * (tr + math.copysign(sq, tr))
            lam2 = det / lam1
            if abs(lam2) > abs(lam1):
                lam1, lam2 = lam2, lam1
            self.eigenvalues = (lam1, lam2)
            self._e1 = self._eigvec(lam1)
            self._e2 = self._eigvec(lam2)
        else:
            self.eigenvalues = None
        # v(t) = P11 + P12 f_start must stay > 0 through the period; where P12 < 0
        # it fails for f_start >= -P11/P12: the fluidity diverges inside the period
        P11, P12 = self.P[:, 0, 0], self.P[:, 0, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            crit = np.where(P12 < 0, -P11 / P12, np.inf)
        self.f_crit = float(np.min(crit)) if crit.size else math.inf

    def _eigvec(self, lam):
        m11, m12, m21, m22 = self.M[0, 0], self.M[0, 1], self.M[1, 0], self.M[1, 1]
        # two algebraically equal forms; take the better-conditioned one
        a, b = np.array([m12, lam - m11]), np.array([lam - m22, m21])
        e = a if np.abs(a).max() >= np.abs(b).max() else b
        return e / np.linalg.norm(e)

    @property
    def multiplier(self) -> float:
        """Derivative of the period map at the steady state, lambda2/lambda1 (< 1 when attracting)."""
        if not self.hyperbolic:
            raise InputError("history", "no fixed point", "the fluidity diverges under this forcing (flowing regime)")
        return abs(self.eigenvalues[1] / self.eigenvalues[0])

    def fixed_point(self) -> float:
        """Fluidity at the period start in the periodic steady state, 1/s (nan if none)."""
        if not self.hyperbolic:
            return math.nan
        v, w = self._e1
        f = w / v
        # a fixed point through which the orbit passes infinity is no physical steady state
        return float(f) if v != 0 and 0 <= f < self.f_crit else math.nan

    def after(self, n, f0: float) -> np.ndarray:
        """Fluidity at the start of period ``n`` (array of ints >= 0) from ``f0``, 1/s.

        ``inf`` marks the periods after the fluidity diverged (see
        :meth:`divergence_period`); it is never continued through infinity.
        """
        n = np.asarray(n, dtype=float)
        m = self.divergence_period(f0)
        alive = np.ones(n.shape, bool) if m is None else n <= m
        out = np.full(n.shape, np.inf)
        out[alive] = self._orbit(n[alive], f0)
        return out

    def divergence_period(self, f0: float) -> int | None:
        """Index of the period during which the fluidity from ``f0`` diverges, or None.

        The period-start orbit of a scalar ODE's period map is monotone, so it
        crosses the blow-up level ``f_crit`` at most once; bisection on the
        closed-form orbit finds the crossing.  Without a fixed point (M not
        hyperbolic) the orbit is iterated directly until it crosses.
        """
        if f0 >= self.f_crit:
            return 0
        if not self.hyperbolic:
            f, m = f0, 0
            while 0 <= f < self.f_crit and m < _MAX_DIRECT:
                f = self._step(f)
                m += 1
            return m
        fp = self.fixed_point()
        if math.isfinite(fp) and self._orbit(np.array([1.0]), f0)[0] <= max(f0, fp):
            return None  # decreasing, or increasing towards the steady state
        def alive(k):
            fk = self._orbit(np.array([float(k)]), f0)[0]
            return 0 <= fk < self.f_crit
        hi = 1
        while alive(hi):
            hi *= 2
            if hi > 1 << 62:
                return None
        lo = 0
        while hi - lo > 1:
            mid = (lo + hi) // 2
            lo, hi = (mid, hi) if alive(mid) else (lo, mid)
        return lo

    def _step(self, f):
        (m11, m12), (m21, m22) = self.M
        return (m21 + m22 * f) / (m11 + m12 * f)

    def _orbit(self, n, f0):
        """Moebius action of M^n on f0 (projective: blind to a divergence on the way)."""
        if not self.hyperbolic:  # only reached for periods before the divergence
            out = np.empty(n.shape)
            for i, k in enumerate(n.astype(int).ravel()):
                f = f0
                for _ in range(k):
                    f = self._step(f)
                out.flat[i] = f
            return out
        # (v, w) = c1 lam1^n e1 + c2 lam2^n e2, divided through by lam1^n
        E = np.column_stack([self._e1, self._e2])
        c1, c2 = np.linalg.solve(E, np.array([1.0, f0]))
        rho = (self.eigenvalues[1] / self.eigenvalues[0]) ** n
        v = c1 * self._e1[0] + c2 * rho * self._e2[0]
        w = c1 * self._e1[1] + c2 * rho * self._e2[1]
        return w / v

    def within(self, f_start) -> tuple[np.ndarray, np.ndarray]:
        """Fluidity on the period's nodes for each start value: (nodes, f[..., nodes])."""
        f_start = np.asarray(f_start, dtype=float)
        f_rest, _ = mobius(self.P, f_start[..., None])
        return self.nodes, np.concatenate([f_start[..., None], f_rest], axis=-1)

    def period_means(self, f_start) -> tuple[np.ndarray, np.ndarray]:
        """Period means of the fluidity (1/s) and of the strain rate (1/s) for each period-start fluidity."""
        f_start = np.atleast_1d(np.asarray(f_start, dtype=float))
        _, f = self.within(f_start)
        sig, rl, rr, G = self._sig, self._rl, self._rr, self.model.G
        fd_l = self.model.fdot(f[..., :-1], sig[:-1], rl)
        fd_r = self.model.fdot(f[..., 1:], sig[1:], rr)
        h = np.diff(self.nodes)
        If = hermite_pieces(h, f, fd_l, fd_r).sum(axis=-1)
        Ig = hermite_pieces(h, f * sig, fd_l * sig[:-1] + f[..., :-1] * rl, fd_r * sig[1:] + f[..., 1:] * rr).sum(axis=-1)
        # the elastic part (sigma_end - sigma_start)/G of the strain vanishes over a period
        return If / self.period, Ig / (G * self.period)
