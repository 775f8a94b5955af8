"""Closed forms of the secular-drift theory (letter and appendix).

Averaging the simple model over the fast modulation gives the letter's
saddle-node envelope equation, in dimensional form::

    df0/dt = a [ (Sigma_dot / sigma_D)^2 - (1 - sigma0^2/sigma_D^2) f0^2 ],

where ``Sigma_dot`` is the RMS stress rate (omega delta/sqrt(2) for a sine,
4 delta f_sigma = R_sigma for a triangle, the standard deviation of
dsigma/dt for noise).  Its stable point is the secular-drift fluidity::

    f* = (Sigma_dot / sigma_D) / sqrt(1 - sigma0^2 / sigma_D^2),

hence the viscosity ``eta = G / f*`` and the mean strain rate
``gamma_dot_inf = f* sigma0 / G``.  For a sine this is the letter's
``f* = omega (delta/sigma_D) / sqrt(2 (1 - sigma0^2/sigma_D^2))``.

At and above the threshold (sigma0 >= sigma_D) there is no stable point:
the fluidity diverges (the material flows).  This is reported as the regime
``"flow"``, never as NaN.

Units: Pa, 1/s, Pa s, s.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..errors import require_finite, require_positive

SUBTHRESHOLD = "subthreshold"
FLOW = "flow"


@dataclass(frozen=True)
class Prediction:
    """Leading-order secular-drift prediction.

    Attributes
    ----------
    regime : str
        ``"subthreshold"`` (finite f*) or ``"flow"`` (sigma0 >= sigma_D).
    f_star : float or None
        Secular-drift fluidity, 1/s (None in the flowing regime).
    eta : float or None
        Effective viscosity G/f* = sigma0/gamma_dot_inf, Pa s (None when flowing).
    gamma_dot_inf : float or None
        Mean strain rate f* sigma0 / G, 1/s (None when flowing).
    sigma_dot : float
        The RMS stress rate used, Pa/s.
    """

    regime: str
    f_star: float | None
    eta: float | None
    gamma_dot_inf: float | None
    sigma_dot: float

    def as_dict(self) -> dict:
        return asdict(self)


def predict(G: float, sigma_D: float, sigma0: float, sigma_dot: float) -> Prediction:
    """Secular-drift prediction from the RMS stress rate ``sigma_dot`` (Pa/s).

    Parameters
    ----------
    G, sigma_D, sigma0 : float
        Modulus, dynamical threshold and mean stress, Pa.
    sigma_dot : float
        Characteristic (RMS) stress rate, Pa/s; see :func:`sigma_dot_sine` etc.
    """
    G = require_positive("G", G)
    sigma_D = require_positive("sigma_D", sigma_D)
    sigma0 = require_finite("sigma0", sigma0)
    sigma_dot = require_positive("sigma_dot", sigma_dot)
    s2 = (sigma0 / sigma_D) ** 2
    if s2 >= 1.0:
        return Prediction(FLOW, None, None, None, sigma_dot)
    f_star = (sigma_dot / sigma_D) / math.sqrt(1.0 - s2)
    gd = f_star * sigma0 / G
    return Prediction(SUBTHRESHOLD, f_star, G / f_star, gd, sigma_dot)


def elastic_drift(sigma0: float, sigma_D: float, sigma_dot: float, delta: float, freq: float) -> float | None:
    """The letter's strain per cycle over the elastic strain amplitude delta / G (dimensionless).

    ``(sigma_dot / (freq delta)) s / sqrt(1 - s^2)`` with ``s = sigma0 /
    sigma_D``: the leading-order drift ``gamma_dot_inf = f* sigma0 / G``
    (:func:`predict`) per period ``1 / freq``, in units of ``delta / G``, so G
    drops out; for a triangle (``sigma_dot = 4 delta freq``) it is ``4 s /
    sqrt(1 - s^2)``.  None at or above the threshold (``s >= 1``: flow).

    Parameters
    ----------
    sigma0, sigma_D, delta : float
        Mean stress, threshold and modulation amplitude, Pa.
    sigma_dot : float
        RMS stress rate of the modulation, Pa/s.
    freq : float
        Modulation frequency, Hz.
    """
    s = require_finite("sigma0", sigma0) / require_positive("sigma_D", sigma_D)
    if abs(s) >= 1.0:
        return None
    rate = require_positive("sigma_dot", sigma_dot) / (require_positive("freq", freq) * require_positive("delta", delta))
    return rate * s / math.sqrt(1.0 - s * s)


def sigma_dot_sine(delta: float, freq: float) -> float:
    """RMS stress rate of a sine, omega delta / sqrt(2), Pa/s (delta in Pa, freq in Hz)."""
    return 2.0 * math.pi * freq * delta / math.sqrt(2.0)


def sigma_dot_triangle(delta: float, freq: float) -> float:
    """RMS stress rate of a triangle, 4 delta f = R_sigma = 2 omega delta / pi, Pa/s."""
    return 4.0 * delta * freq


def r_sigma(delta: float, freq: float) -> float:
    """The letter's modulation stress rate R_sigma = 2 omega delta / pi, Pa/s."""
    return 2.0 * (2.0 * math.pi * freq) * delta / math.pi


def observation_periods(sigma_D: float | None, delta: float) -> float:
    """The secular drift's settling time T_obs in modulation periods: sigma_D / delta (NaN without a threshold).

    The fluidity stacks up to its secular value f* over the slow time of
    order sigma_D / delta periods (the letter's T_obs); ``sigma_D`` and
    ``delta`` in Pa.
    """
    if sigma_D is None or not (math.isfinite(sigma_D) and sigma_D > 0 and delta > 0):
        return math.nan
    return sigma_D / delta


def envelope_rate(f0, a: float, sigma_D: float, sigma0: float, sigma_dot: float):
    """Right-hand side of the averaged (envelope) equation, 1/s^2."""
    s2 = (sigma0 / sigma_D) ** 2
    return a * ((sigma_dot / sigma_D) ** 2 - (1.0 - s2) * np.asarray(f0) ** 2)


def envelope_solution(t, f_init: float, a: float, sigma_D: float, sigma0: float, sigma_dot: float) -> np.ndarray:
    """Closed-form solution f0(t) of the envelope equation from ``f_init`` at t = 0.

    ``x' = A - B x^2`` with ``A = a (Sigma_dot/sigma_D)^2``, ``B = a (1 - s^2)``.
    For B > 0 every start value (above or below f*) relaxes as
    ``f* (f_init + f* tanh(k t)) / (f* + f_init tanh(k t))``, ``k = sqrt(A B)``;
    this one form is used for both sides of f* because it has no singular
    ``atanh`` of an argument above 1.  For B <= 0 (flowing) the solution
    diverges in finite time; entries past the divergence are ``inf``.

    Parameters
    ----------
    t : array
        Times since the modulation started, s (>= 0).
    f_init : float
        Fluidity at t = 0, 1/s (>= 0).
    """
    t = np.asarray(t, dtype=float)
    A = a * (sigma_dot / sigma_D) ** 2
    B = a * (1.0 - (sigma0 / sigma_D) ** 2)
    if B > 0:
        fs = math.sqrt(A / B)
        th = np.tanh(math.sqrt(A * B) * t)
        return fs * (f_init + fs * th) / (fs + f_init * th)
    if B == 0:
        return f_init + A * t
    # B < 0: x' = A + |B| x^2 -> x = c tan(k t + atan(f_init / c)), c = sqrt(A/|B|)
    c = math.sqrt(A / -B)
    k = math.sqrt(A * -B)
    phase = k * t + math.atan(f_init / c)
    out = c * np.tan(phase)
    return np.where(phase < 0.5 * math.pi, out, np.inf)


def creep_fluidity(t, f_init: float, a: float, s: float) -> np.ndarray:
    """Fluidity under a constant reduced stress s = sigma0/sigma_D < 1, 1/s.

    ``f = f_init / (1 + a (1 - s^2) f_init t)``, tending to ``1 / (a (1 - s^2) t)``:
    the letter's logarithmic creep.  Exact for the simple model.
    """
    t = np.asarray(t, dtype=float)
    b = a * (1.0 - s * s)
    return f_init / (1.0 + b * f_init * t)


def creep_strain(t, f_init: float, a: float, s: float, gamma_c: float) -> np.ndarray:
    """Creep strain gained under a constant reduced stress s, from t = 0 (dimensionless).

    ``gamma - gamma(0) = (s gamma_c) ln(1 + a (1 - s^2) f_init t) / (a (1 - s^2))``
    with ``gamma_c = sigma_D / G``: logarithmic in time.
    """
    t = np.asarray(t, dtype=float)
    b = a * (1.0 - s * s)
    return s * gamma_c * np.log1p(b * f_init * t) / b
