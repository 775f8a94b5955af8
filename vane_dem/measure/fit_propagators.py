"""The simple model's strain on a record's samples, with the stress history sampled once.

The fit evaluates the model thousands of times on the same records; what
does not depend on the model (integration nodes, the stress and its rate at
the Gauss points and on the nodes, where the output samples sit) is computed
once per record by :class:`Prepared`.  Units: t in s, stress in Pa, strain
dimensionless, fluidity in 1/s.
"""

from __future__ import annotations

import numpy as np

from ..fluidity import riccati
from ..fluidity.models import SimpleModel


class Prepared:
    """One record's stress history sampled once on its integration nodes.

    Everything of :func:`vane_dem.fluidity.riccati.integrate_simple` that does
    not depend on the model (nodes, the stress and its rate at the Gauss
    points and on the nodes, where the output samples sit) is computed here
    once; :meth:`solve` then costs one Magnus pass, one prefix product and a
    few vectorised operations per model, and any number of initial fluidities
    share the propagators (the Moebius action is the only f0-dependent step).
    Same nodes as ``integrate_simple``, and the same routine
    (:func:`~vane_dem.fluidity.riccati.fluidity_and_strain`) after the propagators.

    Parameters
    ----------
    t : array
        Output times, s (strictly increasing).
    hist : StressHistory
        The stress driving the model, Pa.
    max_step : float, optional
        Largest integration step, s (default: the output grid and the
        history's breaks only).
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
        """Strain (zero at ``t[0]``), fluidity and the last alive output index, for each initial fluidity.

        Parameters
        ----------
        model : SimpleModel
        f0 : sequence of float
            Initial fluidities at ``t[0]``, 1/s; they share the propagators.

        Returns
        -------
        gamma, f : array (len(f0), len(t))
            Strain and fluidity (1/s) at the output times.  Past a blow-up
            ``gamma`` is continued at a steep rate (large but finite, smooth
            residuals) and ``f`` is ``inf``.
        last : array of int (len(f0),)
            Index of the last output sample before a blow-up; ``len(t) - 1``
            where the fluidity stayed finite.
        """
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # trial models may diverge
            return self._solve(model, f0)

    def _solve(self, model: SimpleModel, f0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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


def model_strain(model: SimpleModel, t: np.ndarray, hist, f0: float,
                 max_step: float | None = None) -> tuple[np.ndarray, float | None]:
    """Model strain (zero at ``t[0]``) under the stress history ``hist``; the tail past a blow-up is extrapolated.

    Parameters
    ----------
    model : SimpleModel
    t : array
        Output times, s.
    hist : StressHistory
        Driving stress, Pa.
    f0 : float
        Fluidity at ``t[0]``, 1/s.
    max_step : float, optional
        Largest integration step, s.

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
