"""The Atwood drive: applied torque and immersion of the hanging mass versus time.

One law, two spellings: :func:`torque_formula` writes it as a LAMMPS
equal-style expression of ``time`` (evaluated by LAMMPS at every step, so the
drive is exact between samples; :func:`torque_piece` the same, shortened to
one phase of the protocol), :func:`applied_torque` evaluates the same thing
in numpy for checks, analysis and the contact torque of a record.

``T(t) = T0 min(t / t_ramp, 1) + [t >= t_m] dT w(t - t_m)``, with
``t_m = t_ramp + t_w``, ``dT = r_p rho_w g A z_amp`` and ``w`` a waveform of
peak 1: ``triangle`` (rising first), ``sine``, ``narrowband`` (a sum of
eight sines with seeded random frequencies in [0.5, 1.5] f and phases,
weights summing to one, so the mass never leaves the water), or ``drop``
(-1 once the modulation has started: the tank rises once and stays, so the
load steps down by delta from a flowing state -- the arrest probes of
:mod:`vane_dem.measure.arrest`; it is 0 at the start itself, so that a run
forked there shares every step before it).  ``narrowband``
is a tank motion, not the flat-band noise ``flatband`` of the fluidity
appendix (:class:`vane_dem.fluidity.stress.BandNoise`).  The immersion is
``z_imm = z_mean - z_amp w``: lifting the mass raises the torque.
"""

from __future__ import annotations

import math

import numpy as np

from ..scene import Scene

_NARROWBAND_MODES = 8


def _narrowband_modes(sc: Scene) -> list[tuple[float, float, float]]:
    rng = np.random.default_rng(sc.seed)
    f = sc.atwood.frequency
    freqs = f * rng.uniform(0.5, 1.5, _NARROWBAND_MODES)
    phases = rng.uniform(0.0, 2 * math.pi, _NARROWBAND_MODES)
    w = rng.uniform(0.2, 1.0, _NARROWBAND_MODES)
    w /= w.sum()
    return list(zip(w.tolist(), freqs.tolist(), phases.tolist()))


def modulation_start(sc: Scene) -> float:
    """Time at which the modulation starts (s)."""
    return sc.ramp_time + sc.protocol.t_w


def _has_modulation(sc: Scene) -> bool:
    return sc.protocol.modulation_time > 0 and sc.delta_torque > 0


def _pieces(sc: Scene) -> tuple[str, str, str]:
    """The three spellings of the law, one per phase: (ramp, hold, modulation) (N m).

    Each gives, bit for bit, what the whole formula of :func:`torque_formula`
    gives in its phase: the whole formula's switches are products by 0.0 or
    1.0 and sums with 0.0, which are exact, and the parts that remain are
    spelled alike, so that LAMMPS evaluates the same operations in the same
    order.
    """
    T0, tr = sc.torque0, sc.ramp_time
    ramp = f"{T0!r}*(time/{tr!r})" if tr > 0 else f"{T0!r}"
    hold = f"{T0!r}"
    if not _has_modulation(sc):
        return ramp, hold, hold
    return ramp, hold, f"{T0!r}+{sc.delta_torque!r}*{_waveform_text(sc)}"


def _waveform_text(sc: Scene) -> str:
    """w(time - t_m) as LAMMPS formula text; its products are left unbracketed, as in the whole formula."""
    tau = f"(time-{modulation_start(sc)!r})"
    f = sc.atwood.frequency
    kind = sc.atwood.waveform
    if kind == "triangle":
        return f"(2.0/PI)*asin(sin(2.0*PI*{f!r}*{tau}))"
    if kind == "sine":
        return f"sin(2.0*PI*{f!r}*{tau})"
    if kind == "drop":
        return f"(-1.0*({tau}>0.0))"
    w = "+".join(f"{a!r}*sin(2.0*PI*{fk!r}*{tau}+{ph!r})" for a, fk, ph in _narrowband_modes(sc))
    return f"({w})"


def torque_formula(sc: Scene) -> str:
    """The applied torque as a LAMMPS equal-style formula of ``time`` (N m), valid at every time."""
    T0, tr, tm = sc.torque0, sc.ramp_time, modulation_start(sc)
    # min() is a "special function" in LAMMPS formulas: spell the ramp with logic
    ramp = f"{T0!r}*((time<{tr!r})*time/{tr!r}+(time>={tr!r}))" if tr > 0 else f"{T0!r}"
    if not _has_modulation(sc):
        return ramp
    return f"{ramp}+(time>={tm!r})*{sc.delta_torque!r}*{_waveform_text(sc)}"


def torque_piece(sc: Scene, t_lo: float, t_hi: float, margin: float = 0.0) -> str:
    """The shortest formula equal, bit for bit, to :func:`torque_formula` at every time in [t_lo, t_hi] (N m).

    LAMMPS parses an equal-style formula from its text at every evaluation,
    so the drive costs what its text costs, every step; the ramp's and the
    modulation's switches of the whole formula are wasted outside their
    phase (the hold is a constant).  A span that reaches within ``margin``
    (s) of a phase boundary gets the whole formula.

    Parameters
    ----------
    sc : Scene
    t_lo, t_hi : float
        The times the formula will be evaluated at, s.
    margin : float
        Safety distance from a phase boundary, s (a timestep covers the
        rounding of LAMMPS's ``time``).
    """
    tr, tm = sc.ramp_time, modulation_start(sc)
    ramp, hold, modulation = _pieces(sc)
    lo, hi = t_lo - margin, t_hi + margin
    if hi < min(tr, tm):
        return ramp
    if lo >= tr and hi < tm:
        return hold
    if lo >= tr and lo >= tm:
        return modulation
    return torque_formula(sc)


def waveform(sc: Scene, tau: np.ndarray) -> np.ndarray:
    """w(tau), peak 1, tau = time since the modulation started (s)."""
    tau = np.asarray(tau, dtype=float)
    f = sc.atwood.frequency
    kind = sc.atwood.waveform
    if kind == "triangle":
        return (2 / np.pi) * np.arcsin(np.sin(2 * np.pi * f * tau))
    if kind == "sine":
        return np.sin(2 * np.pi * f * tau)
    if kind == "drop":
        return -(tau > 0).astype(float)
    return sum(a * np.sin(2 * np.pi * fk * tau + ph) for a, fk, ph in _narrowband_modes(sc))


def tank_amplitude(sc: Scene, delta: float) -> float:
    """Tank amplitude z_amp (m) that gives a stress modulation ``delta`` (Pa): delta / (r_p rho_w g A sigma/T)."""
    a = sc.atwood
    return delta / (a.pulley_radius * a.water_density * sc.gravity.g * a.area * sc.stress_per_torque)


def applied_torque(sc: Scene, t: np.ndarray) -> np.ndarray:
    """The applied torque at times ``t`` (N m), same law as :func:`torque_formula`."""
    t = np.asarray(t, dtype=float)
    tr, tm = sc.ramp_time, modulation_start(sc)
    T = sc.torque0 * (np.minimum(t / tr, 1.0) if tr > 0 else np.ones_like(t))
    if _has_modulation(sc):
        T = T + (t >= tm) * sc.delta_torque * waveform(sc, t - tm)
    return T


def immersion(sc: Scene, t: np.ndarray) -> np.ndarray:
    """Immersion depth of the hanging mass at times ``t`` (m)."""
    t = np.asarray(t, dtype=float)
    a = sc.atwood
    z = np.full_like(t, a.immersion)
    if _has_modulation(sc):
        tm = modulation_start(sc)
        z = z - (t >= tm) * a.amplitude * waveform(sc, t - tm)
    return z
