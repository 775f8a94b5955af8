"""Fluidity models of the letter, as frozen parameter sets and pure right-hand sides.

Both models share the stress equation (1) of the letter under an imposed
stress sigma(t)::

    dsigma/dt = G dgamma/dt - f sigma   =>   dgamma/dt = (dsigma/dt + f sigma) / G

and differ in the fluidity equation:

* :class:`SimpleModel` (Eq. 2): ``df/dt = -a f^2 + r (dgamma/dt)^2``.
* :class:`GeneralModel` (appendix Eq. Ap4 with epsilon = 0)::

      df/dt = -a (1 - (|s| f / |g|)^lambda |g|^nu / f^nu) f^alpha,

  written with the reduced stress ``s = sigma / sigma_D`` and reduced strain
  rate ``g = dgamma/dt / gamma_c``, ``gamma_c = sigma_D / G = sqrt(a / r)``, so
  that (alpha, lambda, nu) = (2, 0, 2) is exactly the simple model.

Units: G and sigma in Pa, f in 1/s, t in s; ``a`` is dimensionless for the
simple model (generally in s^(alpha - 2)), ``r`` dimensionless.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, require_finite, require_positive


class _Scales:
    """The stress and strain scales shared by both models (needs G, a, r)."""

    G: float
    a: float
    r: float

    @property
    def sigma_D(self) -> float:
        """Dynamical yield stress G sqrt(a/r), Pa (the stress scale of the general model)."""
        return self.G * math.sqrt(self.a / self.r)

    @property
    def gamma_c(self) -> float:
        """Strain scale sigma_D / G = sqrt(a/r), dimensionless."""
        return math.sqrt(self.a / self.r)

    def _check_scales(self) -> None:
        require_positive("G", self.G)
        require_positive("a", self.a)
        require_positive("r", self.r)


@dataclass(frozen=True)
class SimpleModel(_Scales):
    """The simple fluidity model (G, a, r) of Eqs. (1)-(2).

    Parameters
    ----------
    G : float
        Elastic shear modulus, Pa.
    a : float
        Ageing coefficient, dimensionless.
    r : float
        Rejuvenation coefficient, dimensionless.
    """

    G: float
    a: float
    r: float

    def __post_init__(self):
        self._check_scales()

    @classmethod
    def from_threshold(cls, G: float, a: float, sigma_D: float) -> "SimpleModel":
        """The model with modulus G (Pa), ageing a and threshold sigma_D (Pa)."""
        require_positive("sigma_D", sigma_D)
        require_positive("G", G)
        return cls(G, a, a * (G / sigma_D) ** 2)

    def fdot(self, f, sigma, rate):
        """df/dt (1/s^2) at fluidity f (1/s), stress sigma (Pa), stress rate (Pa/s)."""
        gd = (rate + f * sigma) / self.G
        return -self.a * f**2 + self.r * gd**2

    def params(self) -> dict:
        return {"model": "simple", "G": self.G, "a": self.a, "r": self.r, "sigma_D": self.sigma_D}


@dataclass(frozen=True)
class GeneralModel(_Scales):
    """The general fluidity model of the appendix, Eq. (Ap4) with epsilon = 0.

    Parameters
    ----------
    G : float
        Elastic shear modulus, Pa.
    a : float
        Ageing coefficient, s^(alpha - 2).
    r : float
        Rejuvenation coefficient, dimensionless; with ``a`` it fixes
        ``sigma_D = G sqrt(a/r)``, the stress scale of the reduced variables.
    alpha, lam, nu : float
        Exponents (alpha, lambda, nu) of Eq. (Ap4).  ``nu >= lam`` is required:
        ``nu < lam`` makes df/dt singular where the strain rate vanishes,
        which the stress modulation does twice a period.
    """

    G: float
    a: float
    r: float
    alpha: float = 2.0
    lam: float = 0.0
    nu: float = 2.0

    def __post_init__(self):
        self._check_scales()
        for name in ("alpha", "lam", "nu"):
            require_positive(name, getattr(self, name), allow_zero=True)
        if self.nu < self.lam:
            raise InputError("nu", self.nu, f"must be >= lambda = {self.lam} (the rate term is singular at zero strain rate otherwise)")
        require_finite("alpha", self.alpha)

    @property
    def is_simple(self) -> bool:
        """True when the exponents are (2, 0, 2), i.e. the simple model."""
        return (self.alpha, self.lam, self.nu) == (2.0, 0.0, 2.0)

    def dlogf(self, f, sigma, rate):
        """d(ln f)/dt (1/s) at fluidity f > 0 (1/s), stress (Pa) and stress rate (Pa/s).

        Written for ln f so that an integrator in ln f keeps f > 0 by
        construction.
        """
        g = np.abs((rate + f * sigma) / self.G) / self.gamma_c
        s = np.abs(sigma) / self.sigma_D
        rejuv = s**self.lam * f ** (self.lam - self.nu) * g ** (self.nu - self.lam)
        return -self.a * (1.0 - rejuv) * f ** (self.alpha - 1.0)

    def params(self) -> dict:
        return {
            "model": "general", "G": self.G, "a": self.a, "r": self.r, "sigma_D": self.sigma_D,
            "alpha": self.alpha, "lam": self.lam, "nu": self.nu,
        }


Model = SimpleModel | GeneralModel


def as_simple(model: Model) -> SimpleModel | None:
    """The :class:`SimpleModel` equal to ``model``, or None if it has other exponents."""
    if isinstance(model, SimpleModel):
        return model
    if model.is_simple:
        return SimpleModel(model.G, model.a, model.r)
    return None
