"""Scene files: a TOML description of one scaled-down vane shear cell.

A scene is loaded into frozen, validated dataclasses; nothing downstream ever
sees an unchecked value.  All values are SI (m, kg, s, Pa, N m, rad).

Lengths in grain diameters
--------------------------
Any *length* field may be written either as a number of metres
(``R = 0.0016``) or as a string ``"<number> d"`` meaning that many mean grain
diameters ``grains.diameter`` (``R = "8 d"``).  The resolved scene always
holds metres.

The Atwood drive and the stress protocol
----------------------------------------
The applied torque is ``T(t) = r_p (m g - B(t))`` with buoyancy
``B = rho_w g A z_imm(t)``.  The hanging mass is *derived* from the target
stress: ``m = (sigma0 * 2 pi R0^2 H0 / r_p + rho_w g A z_mean) / g``, so the
torque at mean immersion is exactly ``sigma0 * 2 pi R0^2 H0``.  ``atwood.mass``
may be written in the file; it must then be positive and agree with sigma0
to 0.1 % (it is a check, never a second source of truth).

The protocol follows the letter:

1. ramp: ``sigma = ramp_rate * t`` until sigma0 (the mass is lowered onto the
   string at constant rate; ``ramp_rate = inf`` is a step load);
2. hold: ``sigma = sigma0`` during ``t_w`` (mass at mean immersion);
3. modulation: the tank moves the mass, ``z_imm = z_mean - z_amp w(t)`` with
   ``w`` a triangle, sine or band-limited noise of peak 1, so
   ``sigma = sigma0 + delta w(t)`` with ``delta = r_p rho_w g A z_amp /
   (2 pi R0^2 H0)``, during ``modulation_time``.

A pure creep hold is ``modulation_time = 0``.  A threshold search is a slow
ramp with a large sigma0, ``t_w = 0``, ``modulation_time = 0`` and
``protocol.stop_strain > 0``: the run stops once gamma exceeds it and
:func:`vane_dem.dem_analysis.threshold_stress` reads sigma_Y off the record.

Geometry conventions
--------------------
The cell is a cylinder of radius ``cell.R``, height ``cell.H``, floor at z=0.
``vane.depth`` (h) is the depth of the blades' *mid-height* below the free
surface of the settled packing; the blades span ``h +- H0/2``.  The vane is
made of spheres of diameter ``vane.thickness`` on a grid that reaches R0 and
+-H0/2 exactly.  ``grains.fill_height`` and ``grains.count`` convert into each
other through the nominal packing fraction ``grains.phi_nominal`` (the
measured one is in the packing statistics).  The grain diameter is uniform in
``d (1 +- polydispersity)``.

A scene may also hold a ``[study]`` table (the sigma0 values and modulation
points of a sweep); the scene itself ignores it and :mod:`vane_dem.study`
validates it (``--set study.sigma0=[2.0,4.0]`` reaches it too).

Use :func:`load_scene` (``"default"``, ``"tiny"`` and ``"demo"`` name the bundled scenes)
and :func:`derived` for the quantities ``vane-dem scene show`` prints.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.resources
import json
import math
import os
import re
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

from .errors import InputError

BUNDLED = ("default", "tiny", "demo")
_LENGTH_RE = re.compile(r"^\s*([-+0-9.eE]+)\s*d\s*$")

# field kinds: "length", "float", "int", "str", "bool", "optfloat", "optint", "optlength"


def _f(kind: str, default: Any = dataclasses.MISSING, *, doc: str = "", unit: str = "", choices=None):
    md = {"kind": kind, "doc": doc, "unit": unit, "choices": choices}
    if default is dataclasses.MISSING:
        return field(metadata=md)
    return field(default=default, metadata=md)


@dataclass(frozen=True)
class Cell:
    R: float = _f("length", unit="m", doc="cell radius")
    H: float = _f("length", unit="m", doc="cell height")


@dataclass(frozen=True)
class Grains:
    diameter: float = _f("float", unit="m", doc="mean grain diameter d")
    count: int | None = _f("optint", None, doc="number of grains (0: calibration run, bare vane)")
    fill_height: float | None = _f("optlength", None, unit="m", doc="fill height instead of count")
    polydispersity: float = _f("float", 0.15, doc="half-width of the uniform diameter distribution / d")
    density: float = _f("float", 2500.0, unit="kg/m^3")
    youngs_modulus: float = _f("float", 1.0e7, unit="Pa")
    poisson_ratio: float = _f("float", 0.3)
    friction: float = _f("float", 0.5)
    restitution: float = _f("float", 0.5)
    tangential: str = _f("str", "mindlin", choices=("mindlin", "linear_history"))
    pair_style: str = _f("str", "granular", choices=("granular", "gran/hertz/history"),
                         doc="contact formulation: LAMMPS pair_style granular (hertz/material, grains.tangential, "
                             "velocity-independent restitution) or the classic gran/hertz/history (Hertz + "
                             "Mindlin-type tangential spring, damping matched to grains.restitution at the "
                             "vane-depth load; ~1.8x cheaper, has an /omp variant; grains.tangential ignored)")
    phi_nominal: float = _f("float", 0.6, doc="packing fraction assumed before the packing exists")


@dataclass(frozen=True)
class Vane:
    R0: float = _f("length", unit="m", doc="blade radius")
    H0: float = _f("length", unit="m", doc="blade height")
    depth: float = _f("length", unit="m", doc="depth h of the blades' mid-height below the free surface")
    thickness: float = _f("length", unit="m", doc="blade thickness = diameter of the vane spheres")
    blades: int = _f("int", 4)
    density: float = _f("float", 7800.0, unit="kg/m^3")
    spacing: float = _f("float", 1.0, doc="grid spacing of the vane spheres / thickness, in [0.25, 1]: 1 = touching "
                                          "spheres (a rough clump), smaller = overlapping spheres (a smoother "
                                          "blade); the vane's mass and inertia do not depend on it")


@dataclass(frozen=True)
class Gravity:
    g: float = _f("float", 9.81, unit="m/s^2")


@dataclass(frozen=True)
class Atwood:
    pulley_radius: float = _f("length", unit="m", doc="r_p")
    area: float = _f("float", unit="m^2", doc="immersed cross-section A of the hanging mass")
    immersion: float = _f("length", unit="m", doc="mean immersion depth z_mean")
    amplitude: float = _f("length", 0.0, unit="m", doc="immersion oscillation amplitude z_amp")
    frequency: float = _f("float", 0.0, unit="Hz", doc="oscillation frequency f_sigma")
    waveform: str = _f("str", "triangle", choices=("triangle", "sine", "noise"))
    water_density: float = _f("float", 1000.0, unit="kg/m^3")
    mass: float | None = _f("optfloat", None, unit="kg", doc="hanging mass (derived from sigma0 if absent)")


@dataclass(frozen=True)
class Protocol:
    sigma0: float = _f("float", unit="Pa", doc="mean stress")
    ramp_rate: float = _f("float", math.inf, unit="Pa/s", doc="stress rate of the ramp (inf: step)")
    t_w: float = _f("float", 0.0, unit="s", doc="hold at sigma0 before the modulation")
    modulation_time: float = _f("float", 0.0, unit="s", doc="duration of the modulation (0: creep only)")
    stop_strain: float = _f("float", 0.0, doc="stop the run once gamma exceeds this (0: never)")
    sigma_Y: float | None = _f("optfloat", None, unit="Pa",
                               doc="measured static threshold of this packing (from a threshold search)")
    below_threshold: bool = _f("bool", False, doc="refuse a sigma0 >= protocol.sigma_Y (creep below threshold)")


@dataclass(frozen=True)
class Sampling:
    interval: float = _f("float", unit="s", doc="time between recorded samples")
    dump_interval: float = _f("float", 0.0, unit="s", doc="trajectory dump interval (0: no dumps)")


@dataclass(frozen=True)
class Numerics:
    dt_fraction: float = _f("float", 0.2, doc="timestep / Rayleigh time (<= 0.3)")
    skin: float = _f("length", "0.2 d", unit="m", doc="neighbour skin")
    max_omega: float = _f("float", 0.0, unit="rad/s", doc="vane runaway limit (0: derived from the sampling)")
    settle_ke: float = _f("float", 1.0e-6, doc="settled when KE per grain < settle_ke * m_grain g d")
    settle_max_time: float = _f("float", 1.0, unit="s", doc="give up settling after this simulated time")
    checkpoint_interval: float = _f("float", 0.0, unit="s",
                                    doc="simulated time between checkpoints (0: duration/50; inf: none)")
    neigh_one: int = _f("int", 2000, doc="most neighbours per grain (LAMMPS neigh_modify one)")
    omp_threads: int = _f("int", 0, doc="OpenMP threads per MPI rank (0: no OPENMP package; >= 1: 'package omp N' "
                                        "+ 'suffix omp', needs grains.pair_style = gran/hertz/history)")


_SECTIONS: dict[str, type] = {
    "cell": Cell,
    "grains": Grains,
    "vane": Vane,
    "gravity": Gravity,
    "atwood": Atwood,
    "protocol": Protocol,
    "sampling": Sampling,
    "numerics": Numerics,
}


@dataclass(frozen=True)
class Scene:
    """A resolved, validated scene (SI units; lengths in metres)."""

    cell: Cell
    grains: Grains
    vane: Vane
    gravity: Gravity
    atwood: Atwood
    protocol: Protocol
    sampling: Sampling
    numerics: Numerics
    seed: int
    name: str = "scene"

    # --- quantities everybody needs -------------------------------------
    @property
    def n_grains(self) -> int:
        return int(self.grains.count)

    @property
    def fill_height(self) -> float:
        """Nominal fill height (m), from the count and phi_nominal."""
        return float(self.grains.fill_height)

    @property
    def stress_per_torque(self) -> float:
        """sigma / T = 1 / (2 pi R0^2 H0), in Pa/(N m) = 1/m^3."""
        return 1.0 / (2.0 * math.pi * self.vane.R0**2 * self.vane.H0)

    @property
    def strain_per_angle(self) -> float:
        """gamma / alpha = R0 / (R - R0), in 1/rad."""
        return self.vane.R0 / (self.cell.R - self.vane.R0)

    @property
    def torque0(self) -> float:
        """Applied torque at sigma0 (N m)."""
        return self.protocol.sigma0 / self.stress_per_torque

    @property
    def buoyancy_mean(self) -> float:
        """Buoyancy at mean immersion (N)."""
        a = self.atwood
        return a.water_density * self.gravity.g * a.area * a.immersion

    @property
    def mass(self) -> float:
        """Hanging mass m (kg) making r_p (m g - B_mean) = T0."""
        return (self.torque0 / self.atwood.pulley_radius + self.buoyancy_mean) / self.gravity.g

    @property
    def max_omega(self) -> float:
        """Runaway limit on |omega| (rad/s): the scene's, or a quarter turn per sample."""
        return self.numerics.max_omega or 0.5 * math.pi / self.sampling.interval

    @property
    def checkpoint_samples(self) -> int:
        """Samples between checkpoints (0: no checkpoints); see :mod:`vane_dem.engine`."""
        ci = self.numerics.checkpoint_interval
        if math.isinf(ci):
            return 0
        ci = ci or self.duration / 50
        return max(1, int(round(ci / self.sampling.interval)))

    @property
    def delta_torque(self) -> float:
        """Torque modulation amplitude r_p rho_w g A z_amp (N m)."""
        a = self.atwood
        return a.pulley_radius * a.water_density * self.gravity.g * a.area * a.amplitude

    @property
    def delta(self) -> float:
        """Stress modulation amplitude (Pa)."""
        return self.delta_torque * self.stress_per_torque

    @property
    def ramp_time(self) -> float:
        """Duration of the ramp (s); 0 for a step load."""
        r = self.protocol.ramp_rate
        return 0.0 if math.isinf(r) else self.protocol.sigma0 / r

    @property
    def duration(self) -> float:
        """Total simulated time of the run (s)."""
        p = self.protocol
        return self.ramp_time + p.t_w + p.modulation_time

    def to_dict(self) -> dict[str, Any]:
        """The resolved scene as plain data (``inf`` written as the string ``"inf"``)."""
        out: dict[str, Any] = {}
        for name in _SECTIONS:
            sec = getattr(self, name)
            out[name] = {f.name: _jsonable(getattr(sec, f.name)) for f in fields(sec)}
        out["seed"] = self.seed
        return out


def _jsonable(v: Any) -> Any:
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return v


# --------------------------------------------------------------------------
# loading


def scene_path(name_or_path: str | os.PathLike) -> Path:
    """Resolve ``default``/``tiny`` to the bundled files, anything else to a path."""
    s = str(name_or_path)
    if s in BUNDLED:
        return Path(str(importlib.resources.files("vane_dem") / "scenes" / f"{s}.toml"))
    p = Path(s)
    if not p.is_file():
        raise InputError("SCENE", s, f"no such scene file (or use one of the bundled names {', '.join(BUNDLED)})")
    return p


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``key=value`` (value in TOML syntax, bare words as strings)."""
    if "=" not in text:
        raise InputError("--set", text, "must be dotted.key=value")
    key, raw = text.split("=", 1)
    key = key.strip()
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def load_scene(name_or_path: str | os.PathLike, overrides: Mapping[str, Any] | None = None) -> Scene:
    """Load, override and validate a scene.

    Parameters
    ----------
    name_or_path : str or path
        ``"default"``, ``"tiny"`` or a TOML file.
    overrides : mapping of dotted key to value, optional
        E.g. ``{"protocol.sigma0": 50.0, "grains.count": 0}``; values as
        they would be written in TOML (numbers, strings such as ``"8 d"``).

    Raises
    ------
    InputError
        One line naming the field, the value and what is allowed.
    """
    path = scene_path(name_or_path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise InputError("SCENE", str(path), f"not valid TOML ({exc})") from None
    except OSError as exc:
        raise InputError("SCENE", str(path), f"cannot be read ({exc.strerror})") from None
    for key, value in (overrides or {}).items():
        apply_override(raw, key, value)
    name = Path(path).stem
    return build_scene(raw, name=name)


def apply_override(raw: dict, key: str, value: Any) -> None:
    """Set the dotted ``key`` (``section.field``, ``seed`` or ``study.field``) to ``value`` in a raw scene dict.

    Raises :class:`InputError` for a key that names no section or field.
    """
    parts = key.split(".")
    if key == "seed":
        raw["seed"] = value
        return
    if len(parts) == 2 and parts[0] == "study":
        # the [study] table belongs to vane_dem.study, which validates it
        raw.setdefault("study", {})
        if not isinstance(raw["study"], dict):
            raise InputError("study", raw["study"], "must be a table")
        raw["study"][parts[1]] = value
        return
    if len(parts) != 2 or parts[0] not in _SECTIONS:
        raise InputError(key, value, f"unknown scene key; use section.field with section in {sorted(_SECTIONS)} or 'seed'")
    sec, fname = parts
    if fname not in {f.name for f in fields(_SECTIONS[sec])}:
        raise InputError(key, value, f"unknown field of [{sec}]; known: {', '.join(f.name for f in fields(_SECTIONS[sec]))}")
    raw.setdefault(sec, {})
    if not isinstance(raw[sec], dict):
        raise InputError(sec, raw[sec], "must be a table")
    raw[sec][fname] = value
    # count and fill_height are two spellings of one thing: setting one drops the other
    other = {"count": "fill_height", "fill_height": "count"}.get(fname) if sec == "grains" else None
    if other:
        raw[sec].pop(other, None)


def _number(fieldname: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InputError(fieldname, v, "must be a number")
    x = float(v)
    if math.isnan(x):
        raise InputError(fieldname, v, "must be a number, not NaN")
    return x


def _convert(fieldname: str, kind: str, v: Any, d: float | None, choices) -> Any:
    if v is None and kind.startswith("opt"):
        return None
    base = kind[3:] if kind.startswith("opt") else kind
    if base == "bool":
        if not isinstance(v, bool):
            raise InputError(fieldname, v, "must be true or false")
        return v
    if base == "int":
        if isinstance(v, bool) or not isinstance(v, int):
            raise InputError(fieldname, v, "must be an integer")
        return int(v)
    if base == "str":
        if not isinstance(v, str):
            raise InputError(fieldname, v, f"must be a string, one of {', '.join(choices or ())}")
        if choices and v not in choices:
            raise InputError(fieldname, v, f"must be one of {', '.join(choices)}")
        return v
    if base == "length" and isinstance(v, str):
        m = _LENGTH_RE.match(v)
        if not m:
            raise InputError(fieldname, v, "must be metres (a number) or '<number> d' (grain diameters)")
        try:
            x = float(m.group(1))
        except ValueError:
            raise InputError(fieldname, v, "must be metres (a number) or '<number> d' (grain diameters)") from None
        if d is None:
            raise InputError(fieldname, v, "grain-diameter lengths need grains.diameter")
        x *= d
    else:
        x = _number(fieldname, v)
    return x


def build_scene(raw: Mapping[str, Any], *, name: str = "scene") -> Scene:
    """Validate a raw mapping (parsed TOML) into a :class:`Scene`."""
    raw = dict(raw)
    # [study] describes a sweep over this scene; vane_dem.study reads and validates it
    unknown = set(raw) - set(_SECTIONS) - {"seed", "study"}
    if unknown:
        k = sorted(unknown)[0]
        raise InputError(k, raw[k], f"unknown scene key; allowed sections: {', '.join(_SECTIONS)}, study, seed")
    if "seed" not in raw:
        raise InputError("seed", None, "every scene needs an integer seed in [1, 2^31)")
    seed = raw["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or not 1 <= seed < 2**31:
        raise InputError("seed", seed, "must be an integer in [1, 2^31)")

    # the grain diameter is the unit of "<x> d" lengths, so read it first
    g_raw = raw.get("grains", {})
    if not isinstance(g_raw, dict):
        raise InputError("grains", g_raw, "must be a table")
    d = None
    if "diameter" in g_raw:
        d = _number("grains.diameter", g_raw["diameter"])
        if not (math.isfinite(d) and d > 0):
            raise InputError("grains.diameter", g_raw["diameter"], "must be finite and > 0")

    sections: dict[str, Any] = {}
    for sname, cls in _SECTIONS.items():
        sraw = raw.get(sname, {})
        if not isinstance(sraw, dict):
            raise InputError(sname, sraw, "must be a table")
        known = {f.name: f for f in fields(cls)}
        for k in sraw:
            if k not in known:
                raise InputError(f"{sname}.{k}", sraw[k], f"unknown field of [{sname}]; known: {', '.join(known)}")
        values = {}
        for fname, f in known.items():
            full = f"{sname}.{fname}"
            if fname in sraw:
                v = sraw[fname]
            elif f.default is not dataclasses.MISSING:
                v = f.default
            else:
                raise InputError(full, None, f"is required ({f.metadata['doc'] or f.metadata['kind']})")
            values[fname] = _convert(full, f.metadata["kind"], v, d, f.metadata["choices"])
        sections[sname] = values

    _validate_values(sections)
    _resolve_fill(sections)
    scene = Scene(**{k: _SECTIONS[k](**v) for k, v in sections.items()}, seed=seed, name=name)
    _validate_scene(scene)
    return scene


def _finite_pos(name: str, x: float | None, *, zero: bool = False, inf: bool = False) -> None:
    if x is None:
        return
    if math.isinf(x) and not inf:
        raise InputError(name, x, "must be finite")
    if x < 0 or (x == 0 and not zero):
        raise InputError(name, x, "must be >= 0" if zero else "must be > 0")


def _validate_values(s: dict[str, dict[str, Any]]) -> None:
    for name in ("cell.R", "cell.H", "vane.R0", "vane.H0", "vane.depth", "vane.thickness", "vane.density",
                 "grains.density", "grains.youngs_modulus", "gravity.g", "atwood.pulley_radius", "atwood.area",
                 "atwood.immersion", "atwood.water_density", "protocol.sigma0", "sampling.interval",
                 "numerics.dt_fraction", "numerics.skin", "numerics.settle_ke", "numerics.settle_max_time",
                 "grains.fill_height", "atwood.mass", "grains.phi_nominal"):
        sec, f = name.split(".")
        _finite_pos(name, s[sec][f])
    for name in ("atwood.amplitude", "atwood.frequency", "protocol.t_w", "protocol.modulation_time",
                 "protocol.stop_strain", "sampling.dump_interval", "numerics.max_omega", "grains.friction",
                 "protocol.sigma_Y"):
        sec, f = name.split(".")
        _finite_pos(name, s[sec][f], zero=True)
    _finite_pos("protocol.ramp_rate", s["protocol"]["ramp_rate"], inf=True)
    _finite_pos("numerics.checkpoint_interval", s["numerics"]["checkpoint_interval"], zero=True, inf=True)
    if not 1 <= s["numerics"]["neigh_one"] <= 100_000:
        raise InputError("numerics.neigh_one", s["numerics"]["neigh_one"], "must be an integer in [1, 100000]")
    g = s["grains"]
    if g["count"] is not None and g["count"] < 0:
        raise InputError("grains.count", g["count"], "must be an integer >= 0")
    if not 0 <= g["polydispersity"] < 0.5:
        raise InputError("grains.polydispersity", g["polydispersity"], "must be in [0, 0.5)")
    if not -1 < g["poisson_ratio"] < 0.5:
        raise InputError("grains.poisson_ratio", g["poisson_ratio"], "must be in (-1, 0.5)")
    if not 0 < g["restitution"] <= 1:
        raise InputError("grains.restitution", g["restitution"], "must be in (0, 1]")
    if not 0 < g["phi_nominal"] < 0.74:
        raise InputError("grains.phi_nominal", g["phi_nominal"], "must be in (0, 0.74)")
    if not 0.25 <= s["vane"]["spacing"] <= 1.0:
        raise InputError("vane.spacing", s["vane"]["spacing"], "must be in [0.25, 1] (grid spacing / thickness; "
                                                               "1 = touching spheres)")
    if not 0 <= s["numerics"]["omp_threads"] <= 64:
        raise InputError("numerics.omp_threads", s["numerics"]["omp_threads"], "must be an integer in [0, 64]")
    if s["numerics"]["omp_threads"] > 0 and s["grains"]["pair_style"] == "granular":
        raise InputError("numerics.omp_threads", s["numerics"]["omp_threads"],
                         "needs grains.pair_style = gran/hertz/history: pair_style granular has no /omp variant "
                         "(parallelise it with MPI ranks instead)")
    if s["vane"]["blades"] < 2 or s["vane"]["blades"] > 12:
        raise InputError("vane.blades", s["vane"]["blades"], "must be an integer in [2, 12] (the letter's vane has 4)")
    if s["numerics"]["dt_fraction"] > 0.3:
        raise InputError("numerics.dt_fraction", s["numerics"]["dt_fraction"],
                         "must be <= 0.3 of the Rayleigh time (0.1-0.2 is safe)")


def mean_grain_volume(d: float, p: float) -> float:
    """<pi D^3/6> for D uniform in d(1 +- p) (m^3)."""
    # <D^3> of a uniform law on [a, b] is (b^4 - a^4) / (4 (b - a))
    if p == 0:
        return math.pi * d**3 / 6
    a, b = d * (1 - p), d * (1 + p)
    return math.pi / 6 * (b**4 - a**4) / (4 * (b - a))


def _resolve_fill(s: dict[str, dict[str, Any]]) -> None:
    g, c = s["grains"], s["cell"]
    vol = mean_grain_volume(g["diameter"], g["polydispersity"])
    area = math.pi * c["R"] ** 2
    if g["count"] is not None and g["fill_height"] is not None:
        raise InputError("grains.fill_height", g["fill_height"], "give grains.count or grains.fill_height, not both")
    if g["count"] is None and g["fill_height"] is None:
        raise InputError("grains.count", None, "give grains.count or grains.fill_height")
    if g["count"] is None:
        g["count"] = int(round(g["phi_nominal"] * area * g["fill_height"] / vol))
    else:
        g["fill_height"] = g["count"] * vol / (g["phi_nominal"] * area)


def _validate_scene(sc: Scene) -> None:
    d, c, v, a, p = sc.grains.diameter, sc.cell, sc.vane, sc.atwood, sc.protocol
    dmax = d * (1 + sc.grains.polydispersity)
    if v.R0 + v.thickness / 2 > c.R - dmax:
        raise InputError("vane.R0", v.R0, f"vane wider than the cell: must be <= cell.R - d_max - thickness/2 = "
                                          f"{c.R - dmax - v.thickness / 2:.6g} m")
    if v.thickness > v.H0 or v.thickness > v.R0:
        raise InputError("vane.thickness", v.thickness, f"must be <= R0 and <= H0 ({min(v.R0, v.H0):.6g} m)")
    if sc.fill_height > c.H:
        raise InputError("grains.count" if sc.grains.count else "grains.fill_height", sc.grains.count,
                         f"the packing (nominal height {sc.fill_height:.6g} m) does not fit in cell.H = {c.H:.6g} m")
    if sc.n_grains > 0:
        if v.depth < v.H0 / 2:
            raise InputError("vane.depth", v.depth, f"the blades stick out of the packing: must be >= H0/2 = {v.H0 / 2:.6g} m")
        if v.depth + v.H0 / 2 > sc.fill_height - dmax:
            raise InputError("vane.depth", v.depth, f"depth greater than the packing: must be <= fill height - H0/2 - d_max "
                                                    f"= {sc.fill_height - v.H0 / 2 - dmax:.6g} m")
    elif v.H0 > c.H:
        raise InputError("vane.H0", v.H0, f"must be <= cell.H = {c.H:.6g} m")
    if a.amplitude >= a.immersion:
        raise InputError("atwood.amplitude", a.amplitude, f"takes the mass out of the water: must be < atwood.immersion "
                                                          f"= {a.immersion:.6g} m")
    if p.modulation_time > 0 and a.amplitude > 0 and a.frequency <= 0:
        raise InputError("atwood.frequency", a.frequency, "must be > 0 when the modulation has an amplitude")
    if a.mass is not None and not math.isclose(a.mass, sc.mass, rel_tol=1e-3):
        raise InputError("atwood.mass", a.mass, f"inconsistent with protocol.sigma0: must be {sc.mass:.6g} kg "
                                                f"(or omit it, it is derived)")
    if sc.delta >= p.sigma0 and p.modulation_time > 0:
        raise InputError("atwood.amplitude", a.amplitude, f"modulation delta = {sc.delta:.6g} Pa must stay below sigma0")
    if p.sigma0 > 0 and sc.duration <= 0:
        raise InputError("protocol.t_w", p.t_w, "the run has zero duration: give t_w, a finite ramp or a modulation")
    if sc.numerics.max_omega > math.pi / sc.sampling.interval:
        raise InputError("numerics.max_omega", sc.numerics.max_omega, f"must be <= pi / sampling.interval = "
                                                                      f"{math.pi / sc.sampling.interval:.6g} rad/s (the angle is unwrapped from samples)")
    if p.below_threshold:
        if p.sigma_Y is None:
            raise InputError("protocol.sigma_Y", None, "is required when protocol.below_threshold = true "
                                                       "(the packing's measured static threshold, Pa)")
        if p.sigma0 >= p.sigma_Y:
            raise InputError("protocol.sigma0", p.sigma0, f"must be < protocol.sigma_Y = {p.sigma_Y:.6g} Pa, the "
                                                          f"measured threshold (protocol.below_threshold = true)")
    if sc.sampling.interval > sc.duration:
        raise InputError("sampling.interval", sc.sampling.interval, f"must be <= the run duration {sc.duration:.6g} s")


# --------------------------------------------------------------------------
# derived quantities


def rayleigh_time(sc: Scene) -> float:
    """Rayleigh time of the smallest grain (s): pi r sqrt(rho/G) / (0.1631 nu + 0.8766)."""
    g = sc.grains
    r = 0.5 * g.diameter * (1 - g.polydispersity)
    shear = g.youngs_modulus / (2 * (1 + g.poisson_ratio))
    return math.pi * r * math.sqrt(g.density / shear) / (0.1631 * g.poisson_ratio + 0.8766)


def timestep(sc: Scene) -> float:
    """The DEM timestep (s)."""
    return sc.numerics.dt_fraction * rayleigh_time(sc)


def vane_spheres(sc: Scene) -> list[tuple[float, float, float]]:
    """Centres (x, y, z) of the vane spheres relative to the vane centre (m).

    One column on the axis plus, for each blade, columns out to R0; the grid
    spacing is at most ``vane.spacing`` times the thickness (1: touching
    spheres, a rough blade; smaller: overlapping spheres, a smoother one), and
    the outer and top/bottom edges sit exactly at R0 and +-H0/2.
    """
    v = sc.vane
    t = v.thickness
    step = v.spacing * t
    nr = max(1, math.ceil((v.R0 - t / 2) / step))
    dr = (v.R0 - t / 2) / nr
    nz = max(2, math.ceil((v.H0 - t) / step) + 1)
    zs = [-(v.H0 - t) / 2 + k * (v.H0 - t) / (nz - 1) for k in range(nz)]
    pts = [(0.0, 0.0, z) for z in zs]
    for b in range(v.blades):
        th = 2 * math.pi * b / v.blades
        for i in range(1, nr + 1):
            r = i * dr
            pts.extend((r * math.cos(th), r * math.sin(th), z) for z in zs)
    return pts


def vane_mass_inertia(sc: Scene) -> tuple[float, float, float, float]:
    """Vane (mass kg, I_xx, I_yy, I_zz kg m^2) about its centre, from its spheres.

    Each sphere weighs ``density pi t^3 / 6`` times ``N(spacing 1) / N``, so
    that a vane of overlapping spheres (``vane.spacing < 1``) has the mass of
    the touching-sphere vane of the same size: its roughness changes, not its
    inertia (to a few per cent, from the denser grid).
    """
    t = sc.vane.thickness
    pts = vane_spheres(sc)
    n_touching = len(vane_spheres(sc)) if sc.vane.spacing == 1.0 else len(
        vane_spheres(dataclasses.replace(sc, vane=dataclasses.replace(sc.vane, spacing=1.0))))
    m = sc.vane.density * math.pi * t**3 / 6 * n_touching / len(pts)
    own = 0.4 * m * (t / 2) ** 2
    ixx = sum(m * (y * y + z * z) + own for x, y, z in pts)
    iyy = sum(m * (x * x + z * z) + own for x, y, z in pts)
    izz = sum(m * (x * x + y * y) + own for x, y, z in pts)
    return m * len(pts), ixx, iyy, izz


def inertia_eff(sc: Scene) -> float:
    """I_eff = vane I_zz + m r_p^2 (kg m^2)."""
    return vane_mass_inertia(sc)[3] + sc.mass * sc.atwood.pulley_radius**2


def hertz_history_coeffs(sc: Scene) -> dict[str, float]:
    """Coefficients of ``pair_style gran/hertz/history`` matching the scene's grains (SI).

    LAMMPS's force is ``sqrt(delta R*) [kn delta - m* gamma_n v_n]`` normally
    and ``sqrt(delta R*) [-kt xi - m* gamma_t v_t]`` tangentially (Coulomb
    capped), with ``R* = Ri Rj/(Ri+Rj)`` and ``m*`` alike.  Hertz gives
    ``kn = 4/3 E*``, ``E* = E / (2 (1 - nu^2))``; Mindlin's no-slip stiffness
    ``8 G* a`` gives ``kt = 4 G / (2 - nu)``.  This damping (proportional to
    sqrt(delta)) makes the restitution depend on the impact speed, so
    ``gamma_n`` is chosen to give ``grains.restitution`` for two mean grains
    linearised about the overlap of the vane-depth load ``P d^2``
    (:func:`lithostatic_pressure`): stiffness ``k = 2 E* sqrt(R* delta0)``,
    damping ratio ``beta = -ln e / sqrt(pi^2 + ln^2 e)``, ``gamma_n =
    2 beta sqrt(k/m*) / sqrt(R* delta0)``; ``gamma_t = gamma_n / 2``.
    """
    g = sc.grains
    e_star = g.youngs_modulus / (2 * (1 - g.poisson_ratio**2))
    shear = g.youngs_modulus / (2 * (1 + g.poisson_ratio))
    r_star = g.diameter / 4
    m_star = 0.5 * g.density * math.pi * g.diameter**3 / 6
    force = max(lithostatic_pressure(sc), 1e-12) * g.diameter**2
    delta0 = (3 * force / (4 * e_star * math.sqrt(r_star))) ** (2 / 3)
    k = 2 * e_star * math.sqrt(r_star * delta0)
    lne = math.log(g.restitution)
    beta = -lne / math.sqrt(math.pi**2 + lne**2)
    gamma_n = 2 * beta * math.sqrt(k / m_star) / math.sqrt(r_star * delta0)
    return {"kn": 4 / 3 * e_star, "kt": 4 * shear / (2 - g.poisson_ratio), "gamma_n": gamma_n,
            "gamma_t": 0.5 * gamma_n}


def lithostatic_pressure(sc: Scene) -> float:
    """rho phi g h at the vane depth h (Pa), with the nominal packing fraction."""
    g = sc.grains
    return g.density * g.phi_nominal * sc.gravity.g * sc.vane.depth


def derived(sc: Scene) -> dict[str, Any]:
    """Derived quantities printed by ``vane-dem scene show`` (SI)."""
    P = lithostatic_pressure(sc)
    g = sc.grains
    dt = timestep(sc)
    return {
        "rayleigh_time": rayleigh_time(sc),
        "dt": dt,
        "stiffness_number": (g.youngs_modulus / P) ** (2 / 3),
        "inertial_time": g.diameter * math.sqrt(g.density / P),
        "lithostatic_pressure": P,
        "inertia_eff": inertia_eff(sc),
        "inertia_vane": vane_mass_inertia(sc)[3],
        "vane_mass": vane_mass_inertia(sc)[0],
        "vane_spheres": len(vane_spheres(sc)),
        "stress_per_torque": sc.stress_per_torque,
        "strain_per_angle": sc.strain_per_angle,
        "n_grains": sc.n_grains,
        "fill_height": sc.fill_height,
        "mass": sc.mass,
        "torque0": sc.torque0,
        "buoyancy_mean": sc.buoyancy_mean,
        "delta_torque": sc.delta_torque,
        "delta": sc.delta,
        "ramp_time": sc.ramp_time,
        "duration": sc.duration,
        "n_steps": int(math.ceil(sc.duration / dt)),
        "units": "SI",
    }


def packing_key(sc: Scene) -> str:
    """Hash of everything that shapes the prepared packing (cell, grains, vane, g, numerics, seed)."""
    d = sc.to_dict()
    relevant = {k: d[k] for k in ("cell", "grains", "vane", "gravity")}
    # the count is what LAMMPS sees; fill_height is only its other spelling (and rounds differently)
    relevant["grains"] = {k: v for k, v in relevant["grains"].items() if k not in ("fill_height", "phi_nominal")}
    relevant["numerics"] = {k: d["numerics"][k] for k in ("dt_fraction", "skin", "settle_ke", "settle_max_time")}
    relevant["seed"] = sc.seed
    relevant["format"] = 2  # bump when the preparation procedure changes
    blob = json.dumps(relevant, sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def with_overrides(sc: Scene, overrides: Mapping[str, Any]) -> Scene:
    """Re-validate ``sc`` with more overrides applied."""
    raw = sc.to_dict()
    for sec in raw.values():
        if isinstance(sec, dict):
            for k, val in list(sec.items()):
                if val in ("inf", "-inf"):
                    sec[k] = float(val)
    if "atwood.mass" not in overrides:
        raw["atwood"]["mass"] = None  # derived again from the (new) sigma0
    for k, val in overrides.items():
        apply_override(raw, k, val)
    # count and fill_height are both resolved in to_dict(); keep the count unless overridden
    g = raw["grains"]
    if "grains.fill_height" not in overrides:
        g["fill_height"] = None
    return build_scene(raw, name=sc.name)
