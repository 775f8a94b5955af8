"""A DEM record as a rheometer-style table: ``vane-dem export RUN.h5 --out RUN.csv``.

The table a commercial rheometer's software exports: one row per measuring
point, the segment of the protocol it belongs to, the raw torque and angle
and the rheological quantities derived from them, each column named with its
unit.  A ``# ``-prefixed header block says how torque and angle were turned
into stress and strain (geometry, ``stress_per_torque``,
``strain_per_angle``) and where the numbers come from (scene, versions,
seed).  The study's per-run CSVs use the same table.

Columns, in this order: ``point``, ``segment`` (``ramp``, ``hold`` or
``modulation``), ``time [s]``, ``torque_applied [N m]``, ``torque_contact [N
m]``, ``angle [rad]``, ``angular_velocity [rad/s]``, ``shear_stress [Pa]``,
``shear_strain [%]``, ``shear_rate [1/s]``, ``viscosity [Pa s]`` (shear
stress / shear rate, empty where the rate is zero).

The ``viscosity`` column is instantaneous, sample by sample, as a
rheometer's software gives it: under a modulated or creeping load the vane
rocks, its rate passes through zero and changes sign, so this quotient swings
over decades and turns negative.  It is not the study's viscosity: that is
eta_DEM = sigma0 / gamma_dot_inf, from the secular drift over whole periods
(``summary.json``).  The file's header block says so too (``# viscosity:``).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import storage
from .errors import InputError

#: the exported columns: (header, record column or derived name, format)
COLUMNS = (
    ("point", "point", "d"),
    ("segment", "segment", "s"),
    ("time [s]", "time", ".10g"),
    ("torque_applied [N m]", "torque_applied", ".10g"),
    ("torque_contact [N m]", "torque_contact", ".10g"),
    ("angle [rad]", "alpha", ".10g"),
    ("angular_velocity [rad/s]", "omega", ".10g"),
    ("shear_stress [Pa]", "sigma", ".10g"),
    ("shear_strain [%]", "strain_percent", ".10g"),
    ("shear_rate [1/s]", "gamma_dot", ".10g"),
    ("viscosity [Pa s]", "viscosity", ".10g"),
)


@dataclass(frozen=True)
class RheometerTable:
    """The rows and header of a rheometer-style export (SI units, strain in per cent).

    Attributes
    ----------
    header : tuple of (str, str)
        ``(key, value)`` lines of the ``# `` block.
    columns : dict of str to array
        One array per exported column (``segment`` holds strings).
    """

    header: tuple[tuple[str, str], ...]
    columns: dict[str, np.ndarray]

    def __len__(self) -> int:
        return len(self.columns["time"])


def segments(time: np.ndarray, scene: dict[str, Any]) -> np.ndarray:
    """The protocol segment of each sample time (s): ``ramp``, ``hold`` or ``modulation``.

    ``scene`` is the scene as stored in a record's metadata; the ramp lasts
    sigma0 / ramp_rate (0 for a step load, ``"inf"``), the hold t_w, and a
    run without modulation holds to its end.  A record that stores no
    protocol (a runner that wrote no scene) gets empty segments: its samples
    cannot be placed, and a guess would mislabel them.
    """
    p = scene.get("protocol")
    if not p:
        return np.full(len(time), "", dtype=object)
    rate = float(p["ramp_rate"])
    t_ramp = 0.0 if math.isinf(rate) else float(p["sigma0"]) / rate
    t_mod = t_ramp + float(p["t_w"])
    seg = np.full(len(time), "hold", dtype=object)
    seg[time < t_ramp] = "ramp"
    if float(p["modulation_time"]) > 0:
        seg[time >= t_mod] = "modulation"
    return seg


def rheometer_table(rec: storage.Record) -> RheometerTable:
    """Build the export table of a DEM record (``kind == "dem_run"``).

    Raises
    ------
    InputError
        The record is not a DEM run, or lacks a column the table needs.
    """
    if rec.kind != "dem_run":
        raise InputError("RUN", str(rec.path), f"is a {rec.kind!r} record; export takes a DEM run (dem_run)")
    need = ["time", "torque_applied", "alpha", "sigma", "gamma"]
    missing = [c for c in need if c not in rec.timeseries]
    if missing:
        raise InputError("RUN", str(rec.path), f"lacks the columns {', '.join(missing)}")
    scene = rec.meta.get("scene") or {}
    derived = rec.meta.get("derived") or {}
    t = rec["time"]
    # a record without a column (a runner that does not measure it) leaves its cells empty
    cols = {src: rec.timeseries.get(src, np.full(len(t), np.nan)) for _, src, _ in COLUMNS}
    rate = cols["gamma_dot"]
    with np.errstate(divide="ignore", invalid="ignore"):
        viscosity = np.where(rate != 0, rec["sigma"] / rate, np.nan)
    cols.update(point=np.arange(1, len(t) + 1), segment=segments(t, scene), strain_percent=100.0 * rec["gamma"],
                viscosity=viscosity)
    prov = rec.meta.get("provenance") or {}
    header = (
        ("scene", str((prov.get("scene") or {}).get("name") or rec.meta.get("scene_name") or Path(rec.path).stem)),
        ("seed", str(rec.meta.get("seed", scene.get("seed", "")))),
        ("R [m]", _g(scene.get("cell", {}).get("R"))),
        ("R0 [m]", _g(scene.get("vane", {}).get("R0"))),
        ("H0 [m]", _g(scene.get("vane", {}).get("H0"))),
        ("stress_per_torque [Pa/(N m)]", _g(derived.get("stress_per_torque"))),
        ("strain_per_angle [1/rad]", _g(derived.get("strain_per_angle"))),
        ("shear_stress", "torque_applied * stress_per_torque = T / (2 pi R0^2 H0)"),
        ("shear_strain", "100 * angle * strain_per_angle = 100 alpha R0 / (R - R0)"),
        ("viscosity", "shear_stress / shear_rate sample by sample (instantaneous): it swings and changes sign as "
                      "the vane rocks; the study's eta_DEM = sigma0 / gamma_dot_inf over whole periods is in its "
                      "summary.json"),
        ("vane_dem", str(prov.get("vane_dem", ""))),
        ("lammps", str(prov.get("lammps_version", ""))),
        ("status", rec.status),
    )
    return RheometerTable(header, cols)


def _g(x: Any) -> str:
    return "" if x is None else f"{float(x):.10g}"


def write_table(table: RheometerTable, path: str | os.PathLike) -> Path:
    """Write a :class:`RheometerTable` as CSV (atomically, through :mod:`vane_dem.storage`)."""
    lines = [f"# {k}: {v}" for k, v in table.header]
    lines.append(",".join(name for name, _, _ in COLUMNS))
    cols = [(table.columns[src], fmt) for _, src, fmt in COLUMNS]
    for i in range(len(table)):
        lines.append(",".join(_cell(col[i], fmt) for col, fmt in cols))
    return storage.write_text(path, "\n".join(lines) + "\n")


def _cell(v: Any, fmt: str) -> str:
    if fmt == "s":
        return str(v)
    x = float(v)
    return "" if not math.isfinite(x) else format(int(x) if fmt == "d" else x, fmt)


def export_record(run: str | os.PathLike, out: str | os.PathLike) -> Path:
    """Read the DEM record ``run`` and write its rheometer-style CSV to ``out``."""
    try:
        rec = storage.read_record(run)
    except (OSError, ValueError, KeyError) as exc:
        raise InputError("RUN", str(run), f"not a readable vane_dem record ({exc})") from None
    return write_table(rheometer_table(rec), out)
