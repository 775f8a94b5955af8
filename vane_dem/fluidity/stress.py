"""Imposed shear-stress histories sigma(t), in Pa, with their rates in Pa/s.

Each history is a frozen object with vectorised ``sigma(t)`` and ``rate(t)``
(time ``t`` in s), a ``period`` (s, or ``None`` when aperiodic), and
``breaks(t0, t1)``: the times where the rate is not smooth (a triangle's
corners, a ramp's end, every sample of a recorded signal).  Integrators put
step boundaries on these so that their order of accuracy is not lost.

Compositions (:class:`Sequence`) evaluate each piece in its own local time,
so the letter's protocol is ``Sequence([(Ramp(0, rate), t_r), (Constant(s0),
t_w), (Sine(s0, delta, f), None)])`` -- see :func:`letter_protocol`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol as _Protocol
from typing import Sequence as _Seq

import numpy as np

from ..errors import InputError, require_finite, require_int, require_positive


class StressHistory(_Protocol):
    """What an integrator needs from an imposed stress history."""

    period: float | None

    def sigma(self, t: np.ndarray) -> np.ndarray:
        """Stress in Pa at times ``t`` (s)."""

    def rate(self, t: np.ndarray) -> np.ndarray:
        """Stress rate in Pa/s at times ``t`` (s)."""

    def breaks(self, t0: float, t1: float) -> np.ndarray:
        """Times in the open interval (t0, t1) where the rate is not smooth."""


_NO_BREAKS = np.empty(0)


def _periodic_breaks(offsets: _Seq[float], period: float, t0: float, t1: float) -> np.ndarray:
    """All ``offset + k * period`` strictly inside (t0, t1)."""
    out = []
    for off in offsets:
        k0 = math.floor((t0 - off) / period)
        k1 = math.ceil((t1 - off) / period)
        ks = np.arange(k0, k1 + 1)
        tk = off + ks * period
        out.append(tk[(tk > t0) & (tk < t1)])
    return np.sort(np.concatenate(out)) if out else _NO_BREAKS


@dataclass(frozen=True)
class Constant:
    """A constant stress ``value`` (Pa): a hold or a step load."""

    value: float
    period: float | None = field(default=None, init=False)

    def __post_init__(self):
        require_finite("value", self.value)

    def sigma(self, t):
        return np.full_like(np.asarray(t, dtype=float), self.value)

    def rate(self, t):
        return np.zeros_like(np.asarray(t, dtype=float))

    def breaks(self, t0, t1):
        return _NO_BREAKS


@dataclass(frozen=True)
class Ramp:
    """A stress ramp ``start + rate * t`` (Pa, Pa/s), for t >= 0 in local time."""

    start: float
    slope: float
    period: float | None = field(default=None, init=False)

    def __post_init__(self):
        require_finite("start", self.start)
        require_finite("slope", self.slope)

    def sigma(self, t):
        return self.start + self.slope * np.asarray(t, dtype=float)

    def rate(self, t):
        return np.full_like(np.asarray(t, dtype=float), self.slope)

    def breaks(self, t0, t1):
        return _NO_BREAKS


@dataclass(frozen=True)
class Sine:
    """``mean + delta * sin(2 pi freq t + phase)``: mean and amplitude in Pa, freq in Hz."""

    mean: float
    delta: float
    freq: float
    phase: float = 0.0

    def __post_init__(self):
        require_finite("mean", self.mean)
        require_positive("delta", self.delta)
        require_positive("freq", self.freq)
        require_finite("phase", self.phase)

    @property
    def period(self) -> float:
        return 1.0 / self.freq

    @property
    def omega(self) -> float:
        """Angular frequency in rad/s."""
        return 2.0 * math.pi * self.freq

    def sigma(self, t):
        return self.mean + self.delta * np.sin(self.omega * np.asarray(t, dtype=float) + self.phase)

    def rate(self, t):
        return self.delta * self.omega * np.cos(self.omega * np.asarray(t, dtype=float) + self.phase)

    def breaks(self, t0, t1):
        return _NO_BREAKS

    def rms_rate(self) -> float:
        """RMS stress rate omega delta / sqrt(2), Pa/s."""
        return self.omega * self.delta / math.sqrt(2.0)


@dataclass(frozen=True)
class Triangle:
    """Triangular modulation of amplitude ``delta`` (Pa) and frequency ``freq`` (Hz).

    Starts at ``mean`` rising, like a sine of phase 0: up to ``mean + delta``
    at a quarter period, down to ``mean - delta`` at three quarters.  The
    stress rate is +-4 delta freq, so the RMS rate equals R_sigma of the letter.
    """

    mean: float
    delta: float
    freq: float

    def __post_init__(self):
        require_finite("mean", self.mean)
        require_positive("delta", self.delta)
        require_positive("freq", self.freq)

    @property
    def period(self) -> float:
        return 1.0 / self.freq

    def _phase(self, t):
        return np.mod(np.asarray(t, dtype=float) * self.freq + 0.25, 1.0)  # 0 at the minimum

    def sigma(self, t):
        p = self._phase(t)
        return self.mean + self.delta * (4.0 * np.minimum(p, 1.0 - p) - 1.0)

    def rate(self, t):
        p = self._phase(t)
        return np.where(p < 0.5, 4.0 * self.delta * self.freq, -4.0 * self.delta * self.freq)

    def breaks(self, t0, t1):
        return _periodic_breaks((0.25 * self.period, 0.75 * self.period), self.period, t0, t1)

    def rms_rate(self) -> float:
        """RMS stress rate 4 delta freq (= R_sigma = 2 omega delta / pi), Pa/s."""
        return 4.0 * self.delta * self.freq


@dataclass(frozen=True)
class BandNoise:
    """Band-limited random stress noise with a flat spectrum from 0 to ``f_cut``.

    Realised as a random-phase multisine: ``n_modes`` sinusoids at the
    frequencies ``k * f_cut / n_modes`` (k = 1..n_modes), equal amplitudes and
    phases drawn from ``numpy.random.default_rng(seed)``, scaled so that the
    standard deviation over a period is exactly ``std`` (Pa).  The signal is
    periodic with period ``n_modes / f_cut``, which lets the exact periodic
    steady state be computed for noise as for a sine.

    Parameters
    ----------
    mean : float
        Mean stress sigma0, Pa.
    std : float
        Standard deviation of the fluctuation, Pa.
    f_cut : float
        Upper edge of the flat band, Hz.
    seed : int
        Seed of the phases.
    n_modes : int
        Number of spectral lines in the band.
    """

    mean: float
    std: float
    f_cut: float
    seed: int
    n_modes: int = 64

    def __post_init__(self):
        require_finite("mean", self.mean)
        require_positive("std", self.std)
        require_positive("f_cut", self.f_cut)
        require_int("seed", self.seed, lo=0)
        require_int("n_modes", self.n_modes, lo=1)

    @property
    def period(self) -> float:
        return self.n_modes / self.f_cut

    def _modes(self):
        rng = np.random.default_rng(self.seed)
        phases = rng.uniform(0.0, 2.0 * math.pi, self.n_modes)
        omegas = 2.0 * math.pi * self.f_cut * np.arange(1, self.n_modes + 1) / self.n_modes
        amp = self.std * math.sqrt(2.0 / self.n_modes)  # each line carries std^2 / n_modes
        return omegas, phases, amp

    def sigma(self, t):
        w, p, amp = self._modes()
        t = np.asarray(t, dtype=float)
        return self.mean + amp * np.sin(np.multiply.outer(t, w) + p).sum(axis=-1)

    def rate(self, t):
        w, p, amp = self._modes()
        t = np.asarray(t, dtype=float)
        return amp * (w * np.cos(np.multiply.outer(t, w) + p)).sum(axis=-1)

    def breaks(self, t0, t1):
        return _NO_BREAKS

    def rms_rate(self) -> float:
        """Standard deviation of the stress rate, Pa/s (exact for this realisation)."""
        w, _, amp = self._modes()
        return amp * math.sqrt(0.5 * float(np.sum(w**2)))


@dataclass(frozen=True)
class Sampled:
    """A recorded stress signal, linearly interpolated between samples.

    Parameters
    ----------
    t : array
        Strictly increasing sample times, s.
    values : array
        Stress at those times, Pa (for example the DEM torque times
        ``stress_per_torque``).  Outside the samples the end values hold.
    """

    t: np.ndarray
    values: np.ndarray
    period: float | None = field(default=None, init=False)

    def __post_init__(self):
        t = np.asarray(self.t, dtype=float)
        v = np.asarray(self.values, dtype=float)
        if t.ndim != 1 or t.shape != v.shape or t.size < 2:
            raise InputError("t/values", (t.shape, v.shape), "must be 1-D arrays of equal length >= 2")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
            raise InputError("t/values", "non-finite entries", "must all be finite")
        if np.any(np.diff(t) <= 0):
            raise InputError("t", "not increasing", "sample times must be strictly increasing")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "values", v)
        object.__setattr__(self, "_slopes", np.diff(v) / np.diff(t))

    def sigma(self, t):
        return np.interp(np.asarray(t, dtype=float), self.t, self.values)

    def rate(self, t):
        t = np.asarray(t, dtype=float)
        i = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.t.size - 2)
        inside = (t >= self.t[0]) & (t <= self.t[-1])
        return np.where(inside, self._slopes[i], 0.0)

    def breaks(self, t0, t1):
        return self.t[(self.t > t0) & (self.t < t1)]


@dataclass(frozen=True)
class Sequence:
    """Histories one after another, each evaluated in its own local time.

    Parameters
    ----------
    pieces : sequence of (history, duration)
        Each duration in s; the last may be ``None`` (it lasts for ever).
        A piece starts at local time 0 when the previous one ends.
    """

    pieces: tuple

    def __post_init__(self):
        pieces = tuple(self.pieces)
        if not pieces:
            raise InputError("pieces", pieces, "needs at least one (history, duration) pair")
        for i, (_, d) in enumerate(pieces):
            last = i == len(pieces) - 1
            if d is None and not last:
                raise InputError(f"pieces[{i}].duration", d, "only the last piece may last for ever")
            if d is not None:
                require_positive(f"pieces[{i}].duration", d)
        object.__setattr__(self, "pieces", pieces)
        starts = np.concatenate([[0.0], np.cumsum([d for _, d in pieces if d is not None])])
        object.__setattr__(self, "_starts", starts[: len(pieces)])

    @property
    def starts(self) -> np.ndarray:
        """Start time of each piece, s."""
        return self._starts

    @property
    def period(self) -> float | None:
        return None if len(self.pieces) > 1 else self.pieces[0][0].period

    def _eval(self, t, which):
        t = np.asarray(t, dtype=float)
        idx = np.clip(np.searchsorted(self._starts, t, side="right") - 1, 0, len(self.pieces) - 1)
        out = np.empty_like(t)
        for i, (h, _) in enumerate(self.pieces):
            m = idx == i
            if np.any(m):
                out[m] = getattr(h, which)(t[m] - self._starts[i])
        return out

    def sigma(self, t):
        return self._eval(t, "sigma")

    def rate(self, t):
        return self._eval(t, "rate")

    def breaks(self, t0, t1):
        out = [self._starts[(self._starts > t0) & (self._starts < t1)]]
        ends = list(self._starts[1:]) + [math.inf]
        for (h, _), s, e in zip(self.pieces, self._starts, ends):
            lo, hi = max(t0, s), min(t1, e)
            if lo < hi:
                out.append(h.breaks(lo - s, hi - s) + s)
        return np.unique(np.concatenate(out))


def modulation(waveform: str, mean: float, delta: float, freq: float, *, seed: int = 0, n_modes: int = 64):
    """Build a modulation by name.

    Parameters
    ----------
    waveform : {"sine", "triangle", "flatband"}
        For ``flatband`` (:class:`BandNoise`, the appendix's random forcing), ``delta`` is the standard deviation (Pa) and ``freq`` the
        cut-off frequency f_c (Hz) of the flat band.
    mean, delta, freq : float
        Mean stress (Pa), amplitude (Pa), frequency (Hz).
    """
    if waveform == "sine":
        return Sine(mean, delta, freq)
    if waveform == "triangle":
        return Triangle(mean, delta, freq)
    if waveform == "flatband":
        return BandNoise(mean, delta, freq, seed, n_modes)
    raise InputError("waveform", waveform, "must be one of sine, triangle, flatband")


def letter_protocol(ramp_rate: float, sigma0: float, t_w: float, mod) -> Sequence:
    """The letter's protocol: ramp at ``ramp_rate`` (Pa/s) from 0 to ``sigma0``, hold ``t_w`` (s), then ``mod``.

    ``ramp_rate = inf`` is a step load (no ramp piece); ``t_w = 0`` skips the hold.
    """
    if not ramp_rate > 0:  # also refuses NaN; inf is allowed
        raise InputError("ramp_rate", ramp_rate, "must be > 0 (inf for a step load)")
    require_positive("t_w", t_w, allow_zero=True)
    pieces = []
    if math.isfinite(ramp_rate) and sigma0 != 0:
        pieces.append((Ramp(0.0, math.copysign(ramp_rate, sigma0)), abs(sigma0) / ramp_rate))
    if t_w > 0:
        pieces.append((Constant(sigma0), t_w))
    pieces.append((mod, None))
    return Sequence(tuple(pieces))


def rms_rate(history) -> float:
    """The characteristic stress rate Sigma_dot of the appendix, Pa/s.

    omega delta / sqrt(2) for a sine, 4 delta f_sigma for a triangle, the
    standard deviation of dsigma/dt for noise.  For any other history it is
    the RMS rate over one period (periodic) and raises otherwise.
    """
    if hasattr(history, "rms_rate"):
        return float(history.rms_rate())
    if history.period is None:
        raise InputError("history", type(history).__name__, "needs a period to define an RMS stress rate")
    t = np.linspace(0.0, history.period, 4097)[:-1]
    return float(np.sqrt(np.mean(history.rate(t) ** 2)))
