"""Scene files in, validated :class:`~vane_dem.scene.schema.Scene` out.

One TOML reader (:func:`read_toml`), one override syntax
(:func:`parse_override`, :func:`apply_override`), one validation path
(:func:`build_scene`) and one comparison of scenes (:func:`differences`).
Every refusal is an :class:`~vane_dem.errors.InputError` naming the field,
the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import json
import math
import os
import re
import tomllib
from dataclasses import MISSING, dataclass, fields
from pathlib import Path
from typing import Any, Mapping

from ..errors import InputError, require_choice, require_int, require_number, require_positive
from .derived import MAX_RUN_STEPS, duration_field, mean_grain_volume, timestep, vane_mass_inertia
from .schema import SECTIONS, Scene, _jsonable

BUNDLED = ("default", "tiny", "demo", "letter", "threshold")
_LENGTH_RE = re.compile(r"^\s*([-+0-9.eE]+)\s*d\s*$")
#: the strings that stand for an infinite float field (as :meth:`Scene.to_dict` and the provenance write it)
_INF_TEXT = ("inf", "+inf", "-inf")

#: densest packing fraction a pour can reach (random close packing of spheres, ~0.64): more grains do not fit
PHI_MAX = 0.64

#: fewest samples per modulation period: the study's bound (vane_dem.study.specify.spec), so that a run is refused where a
#: study point would be; fewer and the recorded signal aliases
MIN_SAMPLES_PER_PERIOD = 4


def scene_path(name_or_path: str | os.PathLike) -> Path:
    """Resolve ``default``/``tiny`` to the bundled files, anything else to a path."""
    s = str(name_or_path)
    if s in BUNDLED:
        return Path(str(importlib.resources.files("vane_dem.scene") / "bundled" / f"{s}.toml"))
    p = Path(s)
    if not p.is_file():
        raise InputError("SCENE", s, f"no such scene file (or use one of the bundled names {', '.join(BUNDLED)})")
    return p



def scene_text(path: str | os.PathLike) -> str:
    """A scene file's text, UTF-8; a byte-order mark at its start (as some Windows editors write) is dropped.

    TOML forbids the mark, but it is no part of the scene: refusing the file
    for it would name "line 1, column 1" and leave the user guessing.
    """
    return Path(path).read_text(encoding="utf-8-sig")


def read_toml(path: str | os.PathLike) -> dict[str, Any]:
    """Parse a scene file into a raw dict; an unreadable or malformed file is an :class:`InputError`."""
    try:
        return tomllib.loads(scene_text(path))
    except tomllib.TOMLDecodeError as exc:
        raise InputError("SCENE", str(path), f"not valid TOML ({exc})") from None
    except UnicodeDecodeError as exc:
        raise InputError("SCENE", str(path), f"not a UTF-8 text file ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise InputError("SCENE", str(path), f"cannot be read ({exc.strerror})") from None


@dataclass(frozen=True)
class SceneSource:
    """Where a scene was read from: its name, the path as resolved, and the file's text."""

    name: str
    origin: str
    text: str


def read_raw(name_or_path: str | os.PathLike,
             overrides: Mapping[str, Any] | None = None) -> tuple[dict[str, Any], SceneSource]:
    """The raw scene mapping of a file or bundled name with ``overrides`` applied, and where it came from."""
    path = scene_path(name_or_path)
    raw = read_toml(path)
    for key, value in (overrides or {}).items():
        apply_override(raw, key, value)
    origin = str(name_or_path) if str(name_or_path) in BUNDLED else str(Path(path).resolve())
    return raw, SceneSource(Path(path).stem, origin, scene_text(path))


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
        ``"default"``, ``"tiny"``, ``"demo"`` or a TOML file.
    overrides : mapping of dotted key to value, optional
        E.g. ``{"protocol.sigma0": 50.0, "grains.count": 0}``; values as
        they would be written in TOML (numbers, strings such as ``"8 d"``).

    Raises
    ------
    InputError
        One line naming the field, the value and what is allowed.
    """
    raw, src = read_raw(name_or_path, overrides)
    raw.pop("study", None)  # [study] describes a sweep over this scene; vane_dem.study reads it
    return build_scene(raw, name=src.name, origin=src.origin, source=src.text)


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
        # absolute and relative mean stresses are two spellings of one field: setting one drops the other
        other = {"sigma0": "sigma0_fraction", "sigma0_fraction": "sigma0"}.get(parts[1])
        if other:
            raw["study"].pop(other, None)
        return
    if len(parts) != 2 or parts[0] not in SECTIONS:
        raise InputError(key, value, f"unknown scene key; use section.field with section in {sorted(SECTIONS)} or 'seed'")
    sec, fname = parts
    if fname not in {f.name for f in fields(SECTIONS[sec])}:
        raise InputError(key, value, f"unknown field of [{sec}]; known: {', '.join(f.name for f in fields(SECTIONS[sec]))}")
    raw.setdefault(sec, {})
    if not isinstance(raw[sec], dict):
        raise InputError(sec, raw[sec], "must be a table")
    raw[sec][fname] = value
    # count and fill_height are two spellings of one thing: setting one drops the other
    other = {"count": "fill_height", "fill_height": "count"}.get(fname) if sec == "grains" else None
    if other:
        raw[sec].pop(other, None)


def _convert(fieldname: str, kind: str, v: Any, d: float | None, choices) -> Any:
    if v is None and kind.startswith("opt"):
        return None
    base = kind[3:] if kind.startswith("opt") else kind
    if base == "bool":
        if not isinstance(v, bool):
            raise InputError(fieldname, v, "must be true or false")
        return v
    if base == "int":
        return require_int(fieldname, v)
    if base == "str":
        if choices:
            return require_choice(fieldname, v, choices)
        if not isinstance(v, str):
            raise InputError(fieldname, v, "must be a string")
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
    elif base == "float" and isinstance(v, str) and v.strip().lower() in _INF_TEXT:
        # how JSON data (a record's provenance, Scene.to_dict) spells infinity: its overrides load again
        x = float(v.strip().lower())
    else:
        x = require_number(fieldname, v)
    return x


def build_scene(raw: Mapping[str, Any], *, name: str = "scene", origin: str = "", source: str = "") -> Scene:
    """Validate a raw mapping (parsed TOML) into a :class:`Scene`.

    ``origin`` (bundled name or file path) and ``source`` (the file's text)
    travel with the scene for provenance; they are not part of its identity.
    """
    raw = dict(raw)
    # [study] describes a sweep over this scene; vane_dem.study reads and validates it
    unknown = set(raw) - set(SECTIONS) - {"seed", "study"}
    if unknown:
        k = sorted(unknown)[0]
        raise InputError(k, raw[k], f"unknown scene key; allowed sections: {', '.join(SECTIONS)}, study, seed")
    if "seed" not in raw:
        raise InputError("seed", None, "every scene needs an integer seed in [1, 2^31)")
    seed = raw["seed"]
    require_int("seed", seed, lo=1, hi=2**31 - 1)

    # the grain diameter is the unit of "<x> d" lengths, so read it first
    g_raw = raw.get("grains", {})
    if not isinstance(g_raw, dict):
        raise InputError("grains", g_raw, "must be a table")
    d = None
    if "diameter" in g_raw:
        d = require_number("grains.diameter", g_raw["diameter"])
        if not (math.isfinite(d) and d > 0):
            raise InputError("grains.diameter", g_raw["diameter"], "must be finite and > 0")

    sections: dict[str, Any] = {}
    for sname, cls in SECTIONS.items():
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
    scene = Scene(**{k: SECTIONS[k](**v) for k, v in sections.items()}, seed=seed, name=name, origin=origin,
                  source=source)
    _validate_scene(scene)
    return scene


def _finite_pos(name: str, x: float | None, *, zero: bool = False, inf: bool = False) -> None:
    """An optional field, already a float, must be > 0 (>= 0 with ``zero``, +inf with ``inf``)."""
    if x is not None:
        require_positive(name, x, allow_zero=zero, allow_inf=inf)


def _validate_values(s: dict[str, dict[str, Any]]) -> None:
    for name in ("cell.R", "cell.H", "vane.R0", "vane.H0", "vane.depth", "vane.thickness", "vane.density",
                 "grains.density", "grains.youngs_modulus", "gravity.g", "atwood.pulley_radius", "atwood.area",
                 "atwood.immersion", "atwood.water_density", "protocol.sigma0", "sampling.interval",
                 "numerics.dt_fraction", "numerics.run_dt_fraction", "numerics.skin", "numerics.run_skin",
                 "numerics.settle_ke",
                 "numerics.settle_max_time",
                 "grains.fill_height", "atwood.mass", "grains.phi_nominal"):
        sec, f = name.split(".")
        _finite_pos(name, s[sec][f])
    for name in ("atwood.amplitude", "atwood.frequency", "protocol.t_w", "protocol.modulation_time",
                 "protocol.stop_strain", "sampling.dump_interval", "numerics.max_omega", "grains.friction",
                 "protocol.sigma_Y", "run_contact.friction"):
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
    for name, e in (("grains.restitution", g["restitution"]),
                    ("run_contact.restitution", s["run_contact"]["restitution"])):
        if e is not None and not 0 < e <= 1:
            raise InputError(name, e, "must be in (0, 1]")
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
    _validate_pair_style(s)
    if s["vane"]["blades"] < 2 or s["vane"]["blades"] > 12:
        raise InputError("vane.blades", s["vane"]["blades"], "must be an integer in [2, 12] (the letter's vane has 4)")
    for name in ("dt_fraction", "run_dt_fraction"):
        if (s["numerics"][name] or 0.0) > 0.3:
            raise InputError(f"numerics.{name}", s["numerics"][name],
                             "must be <= 0.3 of the Rayleigh time (0.1-0.2 is safe)")


def _validate_pair_style(s: dict[str, dict[str, Any]]) -> None:
    """Refuse a ``[grains]`` / ``[run_contact]`` contact setting the chosen ``grains.pair_style`` would not honour.

    Of the contact fields, only the tangential model depends on the pair
    style: pair_style granular takes any of :data:`~vane_dem.scene.schema.TANGENTIAL`,
    gran/hertz/history has one tangential spring, Mindlin's no-slip stiffness
    (:func:`~vane_dem.scene.hertz_history_coeffs`), which ``mindlin`` names.
    Friction, restitution, Young's modulus and Poisson's ratio enter both.
    """
    if s["grains"]["pair_style"] != "gran/hertz/history":
        return
    for name, value in (("grains.tangential", s["grains"]["tangential"]),
                        ("run_contact.tangential", s["run_contact"]["tangential"])):
        if value not in (None, "mindlin"):
            raise InputError(name, value, "is not honoured by grains.pair_style = gran/hertz/history, whose one "
                                          "tangential model is Mindlin's no-slip spring: allowed mindlin"
                                          + (" or unset" if name.startswith("run_contact") else "")
                                          + ", or the other tangential models with grains.pair_style = granular")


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
    if sc.n_grains_inserted > 0:
        if v.depth < v.H0 / 2:
            raise InputError("vane.depth", v.depth, f"the blades stick out of the packing: must be >= H0/2 = {v.H0 / 2:.6g} m")
        if v.depth + v.H0 / 2 > sc.fill_height - dmax:
            raise InputError("vane.depth", v.depth, f"depth greater than the packing: must be <= fill height - H0/2 - d_max "
                                                    f"= {sc.fill_height - v.H0 / 2 - dmax:.6g} m")
    elif v.H0 > c.H:
        raise InputError("vane.H0", v.H0, f"must be <= cell.H = {c.H:.6g} m")
    if a.amplitude >= a.immersion and a.waveform != "drop":  # a drop lowers the mass deeper: it stays in the water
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
    _validate_cost_bounds(sc)
    _validate_contacts(sc)
    if sc.sampling.sliding and sc.grains.pair_style == "granular":
        # measured: pair granular's single(), which compute pair/local calls, writes into the contacts' tangential
        # history in this LAMMPS (22 Jul 2025): it clears the history-update flag of models[i][j], i and j being
        # atom indices, not types, and hands the model its history pointer before it has looked the contact's up.
        # Observed, the run is no longer the run: a tiny cell's vane rate differs by 3e-3 rad/s from the same run
        # unobserved.  gran/hertz/history's single() only reads, and its observed run is bit for bit the same.
        raise InputError("sampling.sliding", "true", "is refused with grains.pair_style = granular: its per-contact "
                                                     "forces come through a LAMMPS routine that changes the contacts' "
                                                     "tangential springs (the observed run is not the run); allowed "
                                                     "with pair_style gran/hertz/history, or set it false")


def _validate_contacts(sc: Scene) -> None:
    """Refuse a contact observation (``sampling.contacts_from/to``) that would observe nothing, or not the run."""
    s = sc.sampling
    if s.contacts_to <= 0:
        if s.contacts_from != 0:
            raise InputError("sampling.contacts_from", s.contacts_from, "is set without sampling.contacts_to: give "
                                                                        "the window's end (s), or set both 0")
        return
    if not 0 <= s.contacts_from < s.contacts_to:
        raise InputError("sampling.contacts_from", s.contacts_from, f"must be >= 0 and < sampling.contacts_to = "
                                                                    f"{s.contacts_to:.6g} s")
    if s.contacts_from > sc.duration:
        raise InputError("sampling.contacts_from", s.contacts_from, f"is after the run's end ({sc.duration:.6g} s)")
    if sc.grains.pair_style != "granular":  # the copy reads single()'s tangential force and centre vector
        raise InputError("sampling.contacts_to", s.contacts_to, "needs grains.pair_style = granular (the forces "
                                                                "are read as pair granular gives them)")
    if sc.checkpoint_samples == 0:  # the forces come from the checkpoints' restarts
        raise InputError("numerics.checkpoint_interval", sc.numerics.checkpoint_interval,
                         "is inf, but a contact observation reads the forces at the checkpoints: give a finite "
                         "interval (e.g. one modulation period)")
    if s.contacts_to - s.contacts_from < sc.checkpoint_samples * s.interval * (1 - 1e-9):
        raise InputError("sampling.contacts_to", s.contacts_to, f"leaves a window shorter than one checkpoint "
                                                                f"interval ({sc.checkpoint_samples * s.interval:.6g} "
                                                                f"s): no force would be read; widen it")


def _validate_cost_bounds(sc: Scene) -> None:
    """Refuse what would run without end, without output, or record something other than what it says.

    Each refusal names the field to change; all of them come before any
    LAMMPS instance exists (the cost of a run as such is bounded by
    :func:`vane_dem.scene.derived.check_run_cost`, where the run starts).
    """
    c, g, n, s, a, p = sc.cell, sc.grains, sc.numerics, sc.sampling, sc.atwood, sc.protocol
    dt = timestep(sc, run=True)
    steps = sc.duration / dt  # a float: inf or beyond any int a run could count is refused, not computed with
    if not steps <= MAX_RUN_STEPS:
        name, value = duration_field(sc)
        raise InputError(name, value, f"the run would take {steps:.3g} DEM steps of {dt:.3g} s "
                                      f"({sc.duration:.3g} s simulated); at most {MAX_RUN_STEPS:.0e} steps")
    if s.interval < dt * (1 - 1e-9):
        raise InputError("sampling.interval", s.interval, f"is under one run timestep ({dt:.3g} s): a run samples "
                                                          f"at most once a step; allowed >= {dt:.3g} s")
    if 0 < s.dump_interval < dt * (1 - 1e-9):  # it would dump every step while the metadata says otherwise
        raise InputError("sampling.dump_interval", s.dump_interval, f"is under one run timestep ({dt:.3g} s): a "
                                                                    f"run dumps at most once a step; allowed 0 (no "
                                                                    f"dumps) or >= {dt:.3g} s")
    if p.modulation_time > 0 and a.amplitude > 0 and 1.0 / a.frequency < MIN_SAMPLES_PER_PERIOD * s.interval:
        raise InputError("atwood.frequency", a.frequency, f"period {1 / a.frequency:.3g} s is under "
                                                          f"{MIN_SAMPLES_PER_PERIOD} samples of sampling.interval = "
                                                          f"{s.interval:g} s (the record would alias it); at most "
                                                          f"{1 / (MIN_SAMPLES_PER_PERIOD * s.interval):.6g} Hz, or "
                                                          f"shorten the interval")
    # the skin is how far a grain may move between two neighbour-list builds (0.2 d by default; LAMMPS rebuilds
    # once one moved half of it); beyond half the cell's radius a grain's neighbour sphere (radius d_max + skin)
    # is wider than the cell's radius, so in these cells of a few grain diameters the lists hold most pairs,
    # costing N^2 a build (measured: skin 100 d made the tiny scene's settling 100x slower per step, 0.65 s against
    # 0.0065 s per 272 steps, with no output for minutes)
    for name, skin in (("numerics.skin", n.skin), ("numerics.run_skin", n.run_skin)):
        if skin is not None and skin > 0.5 * c.R:
            raise InputError(name, skin, f"must be <= half the cell radius, {0.5 * c.R:.6g} m "
                                         f"({0.5 * c.R / g.diameter:.3g} d): beyond it the neighbour lists "
                                         f"hold nearly every pair of grains")
    if sc.n_grains_inserted > 0:
        vane_volume = vane_mass_inertia(sc)[0] / sc.vane.density
        free = math.pi * c.R**2 * c.H - vane_volume
        grains = sc.n_grains_inserted * mean_grain_volume(g.diameter, g.polydispersity)
        if grains > PHI_MAX * free:
            most = int(PHI_MAX * free / mean_grain_volume(g.diameter, g.polydispersity))
            raise InputError("grains.count", sc.n_grains_inserted,
                             f"the grains' volume {grains:.3g} m^3 exceeds {PHI_MAX} (random close packing) of the "
                             f"cell's volume less the vane's, {free:.3g} m^3: at most {most} grains fit")


def with_overrides(sc: Scene, overrides: Mapping[str, Any]) -> Scene:
    """Re-validate ``sc`` with more overrides applied."""
    return from_dict(sc.to_dict(), overrides, name=sc.name, origin=sc.origin, source=sc.source)


#: the tangential law of records written before ``grains.tangential`` was stored (the default until then)
LEGACY_TANGENTIAL = "mindlin"


def from_dict(data: Mapping[str, Any], overrides: Mapping[str, Any] | None = None, *, name: str = "scene",
              origin: str = "", source: str = "") -> Scene:
    """A :class:`Scene` again from :meth:`Scene.to_dict` data, e.g. a record's ``meta["scene"]`` (SI).

    ``"inf"`` strings become floats again; the hanging mass is derived again
    from sigma0 and the fill height from the grain count (both are resolved
    in the data), unless ``overrides`` set them.  A field the data lacks (a
    record written before it existed) takes its default, except the grains'
    tangential law: data without one was written when ``mindlin`` was the
    default (:data:`LEGACY_TANGENTIAL`), and is read as what it ran under.
    """
    overrides = dict(overrides or {})
    raw = json.loads(json.dumps(dict(data)))  # a deep copy of plain data: the caller's stays as it was
    for sec in raw.values():
        if isinstance(sec, dict):
            for k, val in list(sec.items()):
                if val in ("inf", "-inf"):
                    sec[k] = float(val)
    if "atwood.mass" not in overrides and isinstance(raw.get("atwood"), dict):
        raw["atwood"]["mass"] = None  # derived again from the (new) sigma0
    if isinstance(raw.get("grains"), dict):
        raw["grains"].setdefault("tangential", LEGACY_TANGENTIAL)
    for k, val in overrides.items():
        apply_override(raw, k, val)
    # count and fill_height are both resolved in to_dict(); keep the count unless overridden
    g = raw.get("grains")
    if isinstance(g, dict) and "grains.fill_height" not in overrides and g.get("count") is not None:
        g["fill_height"] = None
    return build_scene(raw, name=name, origin=origin, source=source)



def _defaults(section: str) -> dict[str, Any] | None:
    """A section's fields at their defaults, as JSON data (None: not a section, or one without defaults)."""
    cls = SECTIONS.get(section)
    if cls is None:
        return None
    fd = _field_defaults(section)
    return fd if len(fd) == len(fields(cls)) else None  # else a required field


def _field_defaults(section: str) -> dict[str, Any]:
    """The defaults of a section's fields that have one, as JSON data."""
    cls = SECTIONS.get(section)
    if cls is None:
        return {}
    out = {}
    for f in fields(cls):
        if f.default is not MISSING:
            out[f.name] = _jsonable(f.default)
        elif f.default_factory is not MISSING:
            out[f.name] = _jsonable(f.default_factory())
    return json.loads(json.dumps(out))


def differences(a: Scene | Mapping[str, Any], b: Scene | Mapping[str, Any]) -> list[str]:
    """Dotted names of the fields in which two scenes differ (``[]``: the same scene).

    Either side may be a :class:`Scene` or its :meth:`Scene.to_dict` as read
    back from a record's JSON metadata; both are compared as JSON data, so a
    float and its JSON round trip compare equal.
    """
    da, db = (json.loads(json.dumps(x.to_dict() if isinstance(x, Scene) else x, sort_keys=True)) for x in (a, b))
    out = []
    for sec in sorted(set(da) | set(db)):
        # a record written before a section, or a field, existed holds its defaults
        default = _defaults(sec)
        va, vb = da.get(sec, default), db.get(sec, default)
        if isinstance(va, dict) and isinstance(vb, dict):
            fd = _field_defaults(sec)
            out += [f"{sec}.{k}" for k in sorted(set(va) | set(vb)) if va.get(k, fd.get(k)) != vb.get(k, fd.get(k))]
        elif va != vb:
            out.append(sec)
    return out
