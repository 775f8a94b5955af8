"""The one module that talks to LAMMPS: packing preparation and the driven run.

Python API
----------
>>> from vane_dem import scene, engine
>>> sc = scene.load_scene("default", overrides={"protocol.sigma0": 5.0})
>>> packing = engine.prepare(sc)          # cached, see below
>>> engine.run(sc, "run.h5", progress=True)

* creep hold: ``protocol.modulation_time = 0`` (ramp, then hold ``t_w``);
* threshold search: ``protocol.ramp_rate`` finite, ``sigma0`` above the
  expected threshold, ``t_w = 0``, ``modulation_time = 0`` and
  ``protocol.stop_strain`` e.g. 0.05; then
  :func:`vane_dem.analysis.threshold.threshold_stress` on the record.

Packing preparation (:func:`prepare`)
-------------------------------------
LAMMPS runs ``lammps_inputs/pack.in``: grains are inserted at random without
overlap in a tall cylinder (at most 30 % volume fraction of exclusion
spheres, far from the random-insertion jamming limit) and the count created
is checked against the count asked.  They fall and settle under gravity
until the kinetic energy per grain is below ``numerics.settle_ke * m g d``.
The free surface is measured (median of the top grain in 1.5 d columns), the
packing fraction in the bulk (centres in a core cylinder 2 d away from walls,
floor and surface).  The vane spheres are then created with their mid-height
at depth ``h`` below that surface; grains overlapping them are deleted
(``lammps_inputs/vane.in``) and the rest resettle around the still vane.
The packing is written with ``write_data`` to ``$VANE_DEM_CACHE`` (default
``~/.cache/vane_dem/packings``) as ``<key>.data`` plus ``<key>.json``
(statistics), ``key`` = :func:`vane_dem.scene.packing_key`, so a sweep over
protocol parameters prepares once.  ``write_data`` keeps no contact history:
the run starts with fresh tangential springs, the ramp rebuilds them.

The run (:func:`run`)
---------------------
``lammps_inputs/run.in`` reads the packing; the vane becomes one rigid body
(``fix rigid single``, rotation about z only) whose I_zz in the body file is
the vane's plus ``m r_p^2``, so ``I_eff alpha'' = T_applied(t) + T_contact``.
``fix addtorque`` applies the drive, an equal-style formula of ``time`` from
:mod:`vane_dem.dem.drive`.  LAMMPS runs in chunks of one sampling interval
(``run N pre no post no``); after each chunk one row is appended and flushed
to the HDF5 record.

Checkpoints and resume
----------------------
Every ``Scene.checkpoint_samples`` samples (``numerics.checkpoint_interval``
of simulated time rounded to whole samples; 0 = duration / 50, ``inf`` =
none) the run writes a checkpoint into ``<out>.ckpt/`` beside the record:

* ``ckpt-<n>.restart``: LAMMPS ``write_restart``: atoms (x, v, omega,
  radius, mass, image flags, in memory order), box, groups, step counter,
  simulated time, timestep, and the tangential contact history of the pair
  style (fix neigh/history) and of the wall (fix wall/gran/region);
* ``ckpt-<n>.restart.rigid``: written by fix rigid next to it (because the
  body comes from an ``infile``): centre, inertia tensor, centre velocity
  and angular momentum to 17 digits;
* ``state.json``: the Python side: samples done, step, time, the unwrapped
  angle alpha and the last raw angle, wall time, tip atom, names of the two
  files, byte length of the trajectory dump.

Atomicity: the two LAMMPS files get new names; ``state.json`` is replaced
atomically (temp + rename) once both are complete; only then are the
previous checkpoint's files deleted.  A kill at any moment leaves one
complete checkpoint that ``state.json`` points to.

Resume (``run(..., resume=True)``, ``vane-dem run ... --resume``):
``lammps_inputs/resume.in`` reads the restart and defines regions, fixes and
computes again in the same order as a fresh start (``stage.in``); fix rigid
reads the ``.rigid`` file.  The record is reopened and truncated to the
checkpoint's sample count (a killed SWMR writer leaves the file flagged open,
so :meth:`vane_dem.storage.RecordWriter.reopen` copies it to a fresh file
first), the dump is truncated to its length at the checkpoint, and the loop
continues with the saved alpha.  So that the resumed run is the
uninterrupted run *bit for bit*, the uninterrupted run does at each
checkpoint what a resume does: it re-reads the ``.rigid`` file (fix rigid
redefined in place, ``reinit no``) and sets the next chunk up (``pre yes``:
neighbour lists rebuilt, atoms sorted).  Consequence: runs of one scene with
different checkpoint intervals agree only statistically (round-off at each
checkpoint, amplified by the chaotic dynamics), runs with the same interval
agree exactly.  A completed run deletes its checkpoint; a failed run keeps
it.  Resuming a complete record does nothing; a record without checkpoint
(killed before the first) is run again from t = 0; a record of another
scene is refused (:class:`InputError`).  Never resume while the first run
is still going.

Under MPI (``mpiexec -n 2 vane-dem run ...``) every rank runs this code, the
LAMMPS instance spans all ranks, and only rank 0 writes files.
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib.metadata
import importlib.resources
import json
import math
import os
import platform
import sys
import time as _time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__, storage
from ..errors import InputError, RunError
from . import drive
from ..scene import (
    Scene,
    derive,
    hertz_history_coeffs,
    mean_grain_volume,
    packing_key,
    timestep,
    vane_mass_inertia,
    vane_spheres,
)

def _inputs_dir() -> Path:
    """The LAMMPS input files: inside the installed package (a wheel), else the source tree's top level."""
    packaged = Path(str(importlib.resources.files("vane_dem") / "lammps_inputs"))
    return packaged if (packaged / "pack.in").is_file() else Path(__file__).resolve().parents[2] / "lammps_inputs"


INPUTS = _inputs_dir()

#: columns of the record and their units
COLUMNS = {
    "time": "s",
    "step": "1",
    "torque_applied": "N m",
    "torque_contact": "N m",
    "alpha": "rad",
    "omega": "rad/s",
    "sigma": "Pa",
    "gamma": "1",
    "gamma_dot": "1/s",
    "immersion": "m",
    "kinetic_energy": "J",
    "coordination": "1",
    "wall_time": "s",
}
COLUMN_DOC = {
    "torque_applied": "r_p (m g - B(t)) at the sample instant",
    "torque_contact": "torque of the grains on the vane, mean over the preceding sampling interval",
    "alpha": "vane angle, unwrapped, from one blade-tip sphere",
    "omega": "vane angular velocity at the sample instant",
    "sigma": "torque_applied / (2 pi R0^2 H0)",
    "gamma": "alpha R0 / (R - R0)",
    "gamma_dot": "omega R0 / (R - R0)",
    "immersion": "immersion depth of the hanging mass",
    "kinetic_energy": "translational + rotational kinetic energy of the grains",
    "coordination": "mean number of contacts per grain (pair contacts, walls excluded)",
    "wall_time": "wall-clock time since the first chunk started (cost measurements)",
}

_MPI_LOADED = False


# --------------------------------------------------------------------------
# the LAMMPS instance


def _load_libmpi() -> None:
    """Load MPICH's libmpi.so.12 globally so that the lammps wheel finds it."""
    global _MPI_LOADED
    if _MPI_LOADED:
        return
    try:
        files = importlib.metadata.files("mpich") or []
    except importlib.metadata.PackageNotFoundError:
        files = []
    for f in files:
        if str(f).endswith("libmpi.so.12"):
            ctypes.CDLL(str(f.locate()), mode=ctypes.RTLD_GLOBAL)
            break
    _MPI_LOADED = True


def new_lammps():
    """Create a LAMMPS instance (on MPI_COMM_WORLD), quiet: no screen, no log."""
    _load_libmpi()
    import lammps

    return lammps.lammps(cmdargs=["-screen", "none", "-log", "none", "-nocite"])


def mpi_rank() -> int:
    """This process's MPI rank, known before LAMMPS starts (0 when serial)."""
    for var in ("PMI_RANK", "OMPI_COMM_WORLD_RANK"):
        if var in os.environ:
            return int(os.environ[var])
    return 0


class _Lmp:
    """A LAMMPS instance whose errors become :class:`RunError` with advice."""

    def __init__(self, sc: Scene):
        self.sc = sc
        self.lmp = new_lammps()
        self.rank = self.lmp.extract_setting("world_rank")
        self.nprocs = self.lmp.extract_setting("world_size")

    def cmd(self, line: str) -> None:
        try:
            self.lmp.command(line)
        except Exception as exc:  # LAMMPS raises plain Exception subclasses
            raise RunError(_explain(str(exc), self.sc)) from None

    def file(self, name: str) -> None:
        try:
            self.lmp.file(str(INPUTS / name))
        except Exception as exc:
            raise RunError(_explain(str(exc), self.sc)) from None

    def set_vars(self, values: dict[str, Any]) -> None:
        for k, v in values.items():
            text = repr(float(v)) if isinstance(v, float) else str(v)
            self.cmd(f'variable {k} string "{text}"')

    def thermo(self) -> dict[str, float]:
        return dict(self.lmp.last_thermo())

    def close(self) -> None:
        try:
            self.lmp.close()
        except Exception:
            pass


def _explain(msg: str, sc: Scene) -> str:
    msg = " ".join(msg.split())
    if "Lost atoms" in msg:
        return (f"LAMMPS lost atoms (grains left the cell: the packing exploded or escaped): {msg}. "
                f"Lower numerics.dt_fraction (now {sc.numerics.dt_fraction}) or the drive (protocol.sigma0), or "
                f"raise the hanging mass's inertia (atwood.pulley_radius, now {sc.atwood.pulley_radius:.3g} m). "
                f"The record keeps the samples so far.")
    if "Neighbor list overflow" in msg or "neigh_modify one" in msg:
        return (f"LAMMPS neighbour list overflow: {msg}. Raise numerics.neigh_one (now {sc.numerics.neigh_one}), "
                f"lower numerics.skin or grains.polydispersity, or check that the packing is not collapsing "
                f"onto itself. The record keeps the samples so far.")
    if "Out of range atoms" in msg or "Non-numeric" in msg or "nan" in msg.lower():
        return f"LAMMPS failed, the dynamics diverged: {msg}. Lower numerics.dt_fraction."
    return f"LAMMPS failed: {msg}"


# --------------------------------------------------------------------------
# contact-model variables


def _contact_vars(sc: Scene, Hbox: float) -> dict[str, Any]:
    g = sc.grains
    if g.tangential == "mindlin":
        tang = "mindlin NULL"
    else:
        # linear springs equivalent to Mindlin at the load P d^2 of the vane depth
        E_star = g.youngs_modulus / (2 * (1 - g.poisson_ratio**2))
        R_star = g.diameter / 4
        F = max(derive(sc).lithostatic_pressure, 1e-12) * g.diameter**2
        delta = (3 * F / (4 * E_star * math.sqrt(R_star))) ** (2 / 3)
        kn = 2 * E_star * math.sqrt(R_star * delta)
        tang = f"linear_history {kn * 2 * (1 - g.poisson_ratio) / (2 - g.poisson_ratio)!r}"
    if g.pair_style == "granular":
        model = (f"hertz/material {float(g.youngs_modulus)!r} {float(g.restitution)!r} {float(g.poisson_ratio)!r} "
                 f"tangential {tang} 1.0 {float(g.friction)!r} damping coeff_restitution")
        pair, coeff, wall = "granular", f"* * {model}", f"granular {model}"
    else:  # gran/hertz/history: coefficients from vane_dem.scene.hertz_history_coeffs
        c = hertz_history_coeffs(sc)
        args = f"{c['kn']!r} {c['kt']!r} {c['gamma_n']!r} {c['gamma_t']!r} {float(g.friction)!r} 1"
        pair, coeff, wall = f"gran/hertz/history {args}", "* *", f"hertz/history {args}"
    return {
        "inputs": str(INPUTS),
        "pairstyle": pair,
        "paircoeff": coeff,
        "wallmodel": wall,
        "omp": int(sc.numerics.omp_threads),
        "E": float(g.youngs_modulus),
        "e": float(g.restitution),
        "nu": float(g.poisson_ratio),
        "mu": float(g.friction),
        "tangential": tang,
        "R": float(sc.cell.R),
        "Hbox": float(Hbox),
        "g": float(sc.gravity.g),
        "dt": float(timestep(sc)),
        "skin": float(sc.numerics.skin),
        "neigh_one": int(sc.numerics.neigh_one),
        "neigh_page": max(100_000, 10 * int(sc.numerics.neigh_one)),
    }


# --------------------------------------------------------------------------
# packing


@dataclass(frozen=True)
class Packing:
    """A prepared packing in the cache.

    Attributes
    ----------
    key : str
        :func:`vane_dem.scene.packing_key` of the scene.
    data_file : Path
        LAMMPS data file (grains type 1, vane spheres type 2).
    stats : dict
        Packing statistics (``phi``, ``coordination``, ``surface_height`` m,
        ``vane_center_z`` m, ``n_grains``, ``n_deleted`` ...).
    """

    key: str
    data_file: Path
    stats: dict[str, Any]


def cache_dir() -> Path:
    """The packing cache: ``$VANE_DEM_CACHE`` or ``~/.cache/vane_dem/packings``."""
    env = os.environ.get("VANE_DEM_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "vane_dem" / "packings"


def cached_packing(sc: Scene) -> Packing | None:
    """The cached packing of this scene, or None."""
    key = packing_key(sc)
    data, js = cache_dir() / f"{key}.data", cache_dir() / f"{key}.json"
    if data.is_file() and js.is_file():
        return Packing(key, data, json.loads(js.read_text()))
    return None


def prepare(sc: Scene, *, progress: bool = False, force: bool = False) -> Packing:
    """Prepare (or fetch from the cache) the settled packing with the vane in place.

    Parameters
    ----------
    sc : Scene
    progress : bool
        Show a tqdm bar of the settling (stderr, rank 0).
    force : bool
        Prepare again even if cached.
    """
    if not force:
        hit = cached_packing(sc)
        if hit is not None:
            return hit
    try:
        storage.check_writable(cache_dir() / "probe")
    except OSError as exc:
        raise InputError("VANE_DEM_CACHE", str(cache_dir()), f"packing cache not writable ({exc})") from None
    L = _Lmp(sc)
    try:
        return _prepare(L, sc, progress)
    finally:
        L.close()


def _gather(L: _Lmp) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = L.lmp.get_natoms()
    x = np.ctypeslib.as_array(L.lmp.gather_atoms("x", 1, 3)).reshape(n, 3).copy()
    r = np.ctypeslib.as_array(L.lmp.gather_atoms("radius", 1, 1)).copy()
    t = np.ctypeslib.as_array(L.lmp.gather_atoms("type", 0, 1)).copy()
    return x, r, t


def _settle(L: _Lmp, sc: Scene, n: int, t_min: float, label: str, progress: bool) -> tuple[float, float]:
    """Run until KE per grain < settle_ke m g d (and at least t_min). Returns (time, ke)."""
    from tqdm import tqdm

    g = sc.grains
    dt = timestep(sc)
    ke_tol = sc.numerics.settle_ke * g.density * mean_grain_volume(g.diameter, g.polydispersity) * sc.gravity.g * g.diameter
    chunk = max(100, int(round(5e-4 / dt)))
    t, ke, first = 0.0, math.inf, True
    bar = tqdm(total=sc.numerics.settle_max_time, desc=label, file=sys.stderr, mininterval=0.5,
               disable=not progress or L.rank != 0, leave=False,
               bar_format="{l_bar}{bar}| {n:.3g}/{total:.3g} s sim (at most) [{elapsed}{postfix}]")
    try:
        while t < sc.numerics.settle_max_time:
            L.cmd(f"run {chunk}" + ("" if first else " pre no post no"))
            first = False
            th = L.thermo()
            t += chunk * dt
            ke = (th["c_kg"] + th["c_rg"]) / max(n, 1)
            bar.update(chunk * dt)
            bar.set_postfix(ke_ratio=f"{ke / ke_tol:.2g}")
            if t >= t_min and ke < ke_tol:
                return t, ke
    finally:
        bar.close()
    raise RunError(f"{label}: the packing did not come to rest within numerics.settle_max_time = "
                   f"{sc.numerics.settle_max_time} s (KE per grain {ke:.3g} J > {ke_tol:.3g} J); "
                   f"raise numerics.settle_max_time or numerics.settle_ke, or lower grains.restitution")


def _surface(x: np.ndarray, r: np.ndarray, d: float) -> float:
    """Median over 1.5 d columns of the top of the highest grain (m)."""
    if len(x) == 0:
        return 0.0
    cell = 1.5 * d
    ij = np.floor(x[:, :2] / cell).astype(int)
    tops: dict[tuple[int, int], float] = {}
    for (i, j), top in zip(map(tuple, ij), x[:, 2] + r):
        if top > tops.get((i, j), -math.inf):
            tops[(i, j)] = top
    return float(np.median(list(tops.values())))


def _prepare(L: _Lmp, sc: Scene, progress: bool) -> Packing:
    g, c, v = sc.grains, sc.cell, sc.vane
    d, n = g.diameter, sc.n_grains
    dmax = d * (1 + g.polydispersity)
    rins = c.R - 0.5 * dmax - 0.05 * d
    zlo = 0.5 * dmax + 0.05 * d
    # insertion column at <= 30 % volume fraction of the exclusion spheres
    zhi = zlo + n * math.pi * dmax**3 / 6 / (0.30 * math.pi * rins**2) + dmax
    Hbox = max(c.H, zhi + dmax)
    L.set_vars(_contact_vars(sc, Hbox))
    L.set_vars({
        "rins": rins, "zins_lo": zlo, "zins_hi": zhi, "n_grains": n, "seed": sc.seed,
        "seed2": (sc.seed * 7919) % 899_999_999 + 1, "overlap": dmax * 1.001,  # RanMars wants seeds <= 9e8
        "d": float(d), "poly": float(g.polydispersity), "rho": float(g.density),
    })
    L.file("pack.in")
    created = L.lmp.get_natoms()
    # random insertion now and then gives up on a grain or two of a large count
    # (seen: 19,999 of 20,000 at 30 % exclusion fraction); top up with a derived
    # seed, deterministic for a given scene, then redo the per-grain diameters
    for k in range(1, 4):
        if created >= n:
            break
        L.cmd(f"create_atoms 1 random {n - created} {(sc.seed + 104729 * k) % 899_999_999 + 1} ins "
              f"overlap {dmax * 1.001!r} maxtry 1000 units box")
        L.cmd("set type 1 diameter v_dd")
        L.cmd(f"set type 1 density {float(g.density)!r}")
        L.cmd("group grains type 1")  # groups are static: add the new grains
        created = L.lmp.get_natoms()
    if created != n:
        raise RunError(f"asked for grains.count = {n} grains, LAMMPS inserted {created}: the insertion column "
                       f"is too dense; lower grains.count / fill_height or raise cell.H")
    stats: dict[str, Any] = {"n_requested": n, "n_created": created, "key": packing_key(sc)}
    t_fall = math.sqrt(2 * zhi / sc.gravity.g)
    if n > 0:
        stats["settle_time"], stats["settle_ke"] = _settle(L, sc, n, 1.5 * t_fall, "settling", progress)
        x, r, _ = _gather(L)
        surface = _surface(x, r, d)
        core = (np.hypot(x[:, 0], x[:, 1]) < c.R - 2 * d) & (x[:, 2] > 2 * d) & (x[:, 2] < surface - 2 * d)
        vol_core = math.pi * (c.R - 2 * d) ** 2 * max(surface - 4 * d, 1e-30)
        stats["phi"] = float(np.sum(4 / 3 * math.pi * r[core] ** 3) / vol_core) if core.any() else float("nan")
        stats["surface_height"] = surface
        zc = surface - v.depth
        if zc - v.H0 / 2 < 0.5 * dmax:
            raise RunError(f"the settled packing is {surface:.4g} m high: the vane at vane.depth = {v.depth:.4g} m "
                           f"would touch the floor; lower vane.depth or add grains")
    else:
        stats.update(settle_time=0.0, settle_ke=0.0, phi=0.0, surface_height=0.0)
        zc = c.H / 2
    stats["vane_center_z"] = zc
    for (x0, y0, z0) in vane_spheres(sc):
        L.cmd(f"create_atoms 2 single {x0!r} {y0!r} {zc + z0!r} units box")
    L.set_vars({"vt": float(v.thickness), "vrho": float(v.density), "vcut": 0.5 * (dmax + v.thickness)})
    L.file("vane.in")
    natoms = L.lmp.get_natoms()
    nv = len(vane_spheres(sc))
    stats["vane_spheres"] = nv
    stats["n_grains"] = natoms - nv
    stats["n_deleted"] = n - stats["n_grains"]
    if n > 0:
        # the grains resettle around the still vane; KE was disturbed by the deletion
        stats["resettle_time"], _ = _settle(L, sc, stats["n_grains"], 2e-3, "resettling", progress)
        L.cmd("compute zc grains contact/atom")
        L.cmd("compute zm grains reduce ave c_zc")
        L.cmd("thermo_style custom step time c_kg c_rg c_zm atoms")
        L.cmd("run 0 post no")
        stats["coordination"] = float(L.thermo()["c_zm"])
    else:
        stats["resettle_time"], stats["coordination"] = 0.0, 0.0
    stats["lammps_version"] = L.lmp.version()
    key = packing_key(sc)
    data = cache_dir() / f"{key}.data"
    root = L.rank == 0
    with storage.lammps_output(data, root=root) as tmp:
        L.cmd(f"write_data {tmp} nocoeff")
    if root:
        storage.write_json(cache_dir() / f"{key}.json", stats)
    return Packing(key, data, stats)


# --------------------------------------------------------------------------
# the run


def _body_file(sc: Scene, packing: Packing, root: bool) -> Path:
    mv, ixx, iyy, izz = vane_mass_inertia(sc)
    izz_eff = izz + sc.mass * sc.atwood.pulley_radius**2
    zc = packing.stats["vane_center_z"]
    line = " ".join(repr(float(x)) for x in (mv, 0.0, 0.0, zc, ixx, iyy, izz_eff, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    text = ("# vane_dem rigid body: vane mass, centre, inertia (I_zz includes m r_p^2)\n"
            "1\n" f"1 {line} 0 0 0\n")
    path = cache_dir() / f"{packing.key}.body-{hashlib.sha256(text.encode()).hexdigest()[:12]}.txt"
    if root and not path.exists():
        storage.write_text(path, text)
    return path


def provenance(lammps_version: int | None = None, nprocs: int = 1) -> dict[str, Any]:
    """Versions of everything that shaped a record."""
    vers = {}
    for pkg in ("lammps", "mpich", "numpy", "h5py", "scipy"):
        try:
            vers[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            vers[pkg] = None
    return {"vane_dem": __version__, "lammps_version": lammps_version, "packages": vers,
            "python": platform.python_version(), "platform": platform.platform(), "mpi_ranks": nprocs}


def checkpoint_dir(out_path: str | os.PathLike) -> Path:
    """The checkpoint folder of a record: ``<out>.ckpt/`` beside it."""
    out = Path(out_path)
    return out.parent / f"{out.name}.ckpt"


def read_checkpoint(out_path: str | os.PathLike) -> dict[str, Any] | None:
    """The committed checkpoint state of a record (``<out>.ckpt/state.json``), or None."""
    path = checkpoint_dir(out_path) / "state.json"
    if not path.is_file():
        return None
    try:
        state = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    ck = checkpoint_dir(out_path)
    if not all((ck / state.get(k, "")).is_file() for k in ("restart", "rigid")):
        return None
    return state


def _scene_differences(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    out = []
    for sec in sorted(set(a) | set(b)):
        va, vb = a.get(sec), b.get(sec)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += [f"{sec}.{k}" for k in sorted(set(va) | set(vb)) if va.get(k) != vb.get(k)]
        elif va != vb:
            out.append(sec)
    return out


def resume_plan(sc: Scene, out_path: str | os.PathLike) -> tuple[str, dict[str, Any] | None]:
    """What ``run(..., resume=True)`` will do, decided before LAMMPS starts.

    Returns
    -------
    (action, state)
        ``("fresh", None)``: no record, or a record without a usable
        checkpoint (killed before the first one): the run starts from t = 0
        and rewrites the record.  ``("complete", None)``: the record is
        complete, nothing to do.  ``("resume", state)``: continue from the
        checkpoint ``state``.

    Raises
    ------
    InputError
        The record is not a vane_dem DEM record, or was written for another
        scene (resuming must reproduce the uninterrupted run).
    """
    out = Path(out_path)
    if not out.exists():
        return "fresh", None
    try:
        rec = storage.read_record(out)
    except (OSError, ValueError, KeyError) as exc:
        raise InputError("--out", str(out), f"cannot be resumed: not a readable vane_dem record ({exc})") from None
    if rec.kind != "dem_run":
        raise InputError("--out", str(out), f"cannot be resumed: a {rec.kind!r} record, not a DEM run")
    if rec.status.startswith("complete"):
        return "complete", None
    diff = _scene_differences(json.loads(storage.to_json(sc.to_dict())), rec.meta.get("scene", {}))
    if diff:
        raise InputError("SCENE", ", ".join(diff[:4]), f"differs from the scene of the record {out} being resumed; "
                                                        f"resume with the same scene and --set options")
    state = read_checkpoint(out)
    if state is None:
        return "fresh", None
    if len(rec) < state["n_samples"]:
        raise InputError("--out", str(out), f"holds {len(rec)} samples, fewer than its checkpoint's "
                                            f"{state['n_samples']}; run again with --overwrite")
    return "resume", state


def run(sc: Scene, out_path: str | os.PathLike, *, progress: bool = False, overwrite: bool = False,
        packing: Packing | None = None, resume: bool = False) -> Path:
    """Run the Atwood-driven vane in the prepared packing; record to HDF5.

    Parameters
    ----------
    sc : Scene
    out_path : path-like
        HDF5 record to write (layout in :mod:`vane_dem.storage`).
    progress : bool
        tqdm bar (stderr, rank 0) with simulated time, steps/s and ETA.
    overwrite : bool
        Replace an existing record (and drop its checkpoint).
    packing : Packing, optional
        Defaults to :func:`prepare` (cached).
    resume : bool
        Continue an interrupted run of the same scene from its checkpoint
        (see "Checkpoints and resume" above); a complete record is left as
        it is, a record without checkpoint is started again from t = 0.

    Returns
    -------
    Path
        ``out_path``.

    Raises
    ------
    InputError
        Unwritable or existing output, before LAMMPS starts.
    RunError
        LAMMPS failure or runaway vane; the record keeps every sample so far
        and its status says ``failed: ...``.
    """
    out = Path(out_path)
    try:
        storage.check_writable(out)
    except OSError as exc:
        raise InputError("--out", str(out), f"cannot write the record there ({exc})") from None
    state = None
    if resume:
        action, state = resume_plan(sc, out)
        if action == "complete":
            return out
        overwrite = True  # "fresh" rewrites an unfinished record of the same scene
    elif out.exists() and not overwrite:  # every rank refuses, or the others would wait forever
        raise InputError("--out", str(out), "exists; choose another path, pass overwrite, or resume it")
    packing = packing or prepare(sc, progress=progress)
    if state is None and mpi_rank() == 0:
        storage.remove_tree(checkpoint_dir(out))
    L = _Lmp(sc)
    try:
        return _run(L, sc, out, packing, progress, overwrite, state)
    finally:
        L.close()


def _read_row(th: dict[str, float]) -> tuple[float, float, float, float]:
    return th["v_ax"], th["v_ay"], th["v_avx"], th["v_avy"]


def _run(L: _Lmp, sc: Scene, out: Path, packing: Packing, progress: bool, overwrite: bool,
         state: dict[str, Any] | None) -> Path:
    from tqdm import tqdm

    root = L.rank == 0
    dt = timestep(sc)
    nsample = max(1, int(round(sc.sampling.interval / dt)))
    n_chunks = max(1, int(math.ceil(sc.duration / (nsample * dt) - 1e-9)))
    every = sc.checkpoint_samples
    ckdir = checkpoint_dir(out)
    dpk = derive(sc).as_dict()
    L.set_vars(_contact_vars(sc, sc.cell.H))
    formula = drive.torque_formula(sc)
    L.cmd(f'variable T equal "{formula}"')
    if state is None:
        body = _body_file(sc, packing, root)
        L.set_vars({"datafile": str(packing.data_file), "bodyfile": str(body), "nsample": nsample})
        L.file("run.in")
    else:
        L.set_vars({"restartfile": str(ckdir / state["restart"]), "bodyfile": str(ckdir / state["rigid"]),
                    "nsample": nsample})
        L.file("resume.in")
    x, r, t = _gather(L)
    vane_idx = np.flatnonzero(t == 2)
    n_grains = int(np.sum(t == 1))
    if state is None:
        # the blade-tip sphere of blade 0 (along +x) tracks the angle
        zc = packing.stats["vane_center_z"]
        score = x[vane_idx, 0] - 1e-3 * np.abs(x[vane_idx, 2] - zc)
        tip = int(vane_idx[np.argmax(score)]) + 1  # gather_atoms orders by atom ID 1..N
        alpha, prev_raw, k0, wall_before = 0.0, math.atan2(x[tip - 1, 1], x[tip - 1, 0]), 0, 0.0
    else:
        tip, alpha, prev_raw = int(state["tip"]), float(state["alpha"]), float(state["prev_raw"])
        k0, wall_before = int(state["n_samples"]), float(state["wall_time"])
        if int(L.lmp.get_thermo("step")) != int(state["step"]):
            raise RunError(f"checkpoint {ckdir} is inconsistent (step {L.lmp.get_thermo('step')} in the restart, "
                           f"{state['step']} in state.json); run again with --overwrite")
    L.set_vars({"tip": tip})
    L.file("record.in")
    dump_path = out.with_suffix(".dump")
    # LAMMPS commands are collective: every rank defines the dump, LAMMPS writes it from rank 0
    if sc.sampling.dump_interval > 0:
        nd = max(1, int(round(sc.sampling.dump_interval / dt)))
        # only the grains (group "grains" = type 1; the vane's spheres are type 2) and only the columns the
        # rearrangement analysis reads (vane_dem.analysis.trajectory.DUMP_COLUMNS), in its format
        from ..analysis.trajectory import dump_command

        for line in dump_command(group="grains", every=nd, path=dump_path, dump_id="traj").splitlines():
            L.cmd(line)
        if state is not None:
            # drop frames written after the checkpoint; the checkpoint's own frame is already there
            if root and dump_path.exists():
                os.truncate(dump_path, min(int(state.get("dump_bytes") or 0), dump_path.stat().st_size))
            L.cmd(f"dump_modify traj append yes delay {int(state['step']) + 1}")
    meta = {
        "scene": sc.to_dict(),
        "derived": dpk,
        "provenance": provenance(L.lmp.version(), L.nprocs),
        "seed": sc.seed,
        "packing": packing.stats,
        "columns": COLUMN_DOC,
        "torque_formula": formula,
        "run": {"dt": dt, "steps_per_sample": nsample, "n_samples": n_chunks, "tip_atom": tip,
                "checkpoint_every_samples": every},
    }
    spt, gpa = sc.stress_per_torque, sc.strain_per_angle
    writer = None
    if root:
        if state is None:
            writer = storage.RecordWriter(out, kind="dem_run", columns=COLUMNS, meta=meta, overwrite=overwrite)
        else:
            old = storage.read_record(out).meta.get("resumes", [])
            resumes = [*old, {"from_sample": k0, "time": float(state["time"]), "at": storage.now()}]
            writer = storage.RecordWriter.reopen(out, meta={"resumes": resumes})
            writer.truncate(k0)
    bar = tqdm(total=n_chunks * nsample * dt, initial=k0 * nsample * dt, desc="run", file=sys.stderr,
               mininterval=0.5, disable=not progress or not root,
               bar_format="{l_bar}{bar}| {n:.4g}/{total:.4g} s sim [{elapsed}<{remaining}{postfix}]")
    wall0 = _time.perf_counter() - wall_before
    wall_start = _time.perf_counter()
    status = "complete"
    setup_next = True  # the first chunk, and the first after a checkpoint, must set the new fixes up
    try:
        for k in range(k0, n_chunks):
            L.cmd(f"run {nsample} post no" if setup_next else f"run {nsample} pre no post no")
            setup_next = False
            th = L.thermo()
            ax, ay, vx, vy = _read_row(th)
            raw = math.atan2(ay, ax)
            alpha += (raw - prev_raw + math.pi) % (2 * math.pi) - math.pi
            prev_raw = raw
            omega = (ax * vy - ay * vx) / (ax * ax + ay * ay)
            tnow = float(th["Time"])
            T = float(th["v_T"])
            zm = float(th["c_zm"]) if n_grains and math.isfinite(th["c_zm"]) else 0.0
            row = {
                "time": tnow, "step": float(th["Step"]), "torque_applied": T, "torque_contact": float(th["f_avt"]),
                "alpha": alpha, "omega": omega, "sigma": T * spt, "gamma": alpha * gpa, "gamma_dot": omega * gpa,
                "immersion": float(drive.immersion(sc, np.array([tnow]))[0]),
                "kinetic_energy": float(th["c_kg"] + th["c_rg"]) if n_grains else 0.0, "coordination": zm,
                "wall_time": _time.perf_counter() - wall0,
            }
            if writer is not None:
                writer.append(row)
            if not all(math.isfinite(x) for x in row.values()):
                raise RunError(f"non-finite values at t = {tnow:.6g} s: the dynamics diverged; lower numerics.dt_fraction")
            if abs(omega) > sc.max_omega:
                raise RunError(f"vane runaway at t = {tnow:.6g} s: |omega| = {abs(omega):.4g} rad/s exceeds the limit "
                               f"{sc.max_omega:.4g} rad/s (numerics.max_omega); lower protocol.sigma0 (the packing "
                               f"flows) or raise numerics.max_omega / shorten sampling.interval")
            if int(th["Atoms"]) != n_grains + len(vane_idx):
                raise RunError(f"atom count changed to {int(th['Atoms'])} at t = {tnow:.6g} s; lower numerics.dt_fraction")
            wall = _time.perf_counter() - wall_start
            bar.update(nsample * dt)
            bar.set_postfix_str(f"{(k + 1 - k0) * nsample / max(wall, 1e-9):.0f} steps/s")
            if sc.protocol.stop_strain > 0 and abs(row["gamma"]) > sc.protocol.stop_strain:
                status = f"complete (stopped: gamma > protocol.stop_strain = {sc.protocol.stop_strain} at t = {tnow:.6g} s)"
                break
            if every and (k + 1) % every == 0 and k + 1 < n_chunks:
                _checkpoint(L, ckdir, dump_path if sc.sampling.dump_interval > 0 else None, {
                    "n_samples": k + 1, "step": int(th["Step"]), "time": tnow, "alpha": alpha,
                    "prev_raw": prev_raw, "wall_time": row["wall_time"], "tip": tip})
                setup_next = True
    except BaseException as exc:
        if writer is not None:
            writer.set_status(f"failed: {exc}"[:500])
            writer.close()
        raise
    finally:
        bar.close()
    if writer is not None:
        writer.set_status(status)
        writer.close()
        storage.remove_tree(ckdir)  # the record is complete: the checkpoint has served
    return out


def _checkpoint(L: _Lmp, ckdir: Path, dump_path: Path | None, state: dict[str, Any]) -> None:
    """Write a checkpoint after sample ``state["n_samples"]`` and continue from it.

    The restart and body files get new names; ``state.json`` is replaced
    atomically once both are complete, and only then are the previous
    checkpoint's files removed: a kill at any moment leaves one complete
    checkpoint.  The running instance then re-reads the body state exactly
    as a resumed one would (same fix ID, same place in the fix list).
    """
    root = L.rank == 0
    name = f"ckpt-{state['n_samples']:09d}.restart"
    if root:
        ckdir.mkdir(parents=True, exist_ok=True)
    L.cmd(f"write_restart \"{ckdir / name}\"")  # fix rigid (infile) adds <name>.rigid
    state = {**state, "restart": name, "rigid": f"{name}.rigid", "written": storage.now(),
             "dump_bytes": dump_path.stat().st_size if (dump_path is not None and root and dump_path.exists()) else None}
    L.set_vars({"bodyfile": str(ckdir / state["rigid"])})
    L.file("rigid.in")
    if root:
        if not (ckdir / state["rigid"]).is_file():
            raise RunError(f"checkpoint: LAMMPS wrote no rigid-body file {ckdir / state['rigid']}")
        storage.write_json(ckdir / "state.json", state)
        keep = {"state.json", state["restart"], state["rigid"]}
        for p in ckdir.iterdir():
            if p.name not in keep:
                storage.remove_file(p)


def bare_cost(sc: Scene, packing: Packing, nsteps: int) -> dict[str, float]:
    """Wall time of a bare LAMMPS run of the same packing (benchmark reference).

    Same atoms, contact model, walls, gravity and timestep; no rigid vane
    (its spheres sit still), no drive, no recording, one ``run``.

    Returns
    -------
    dict
        ``seconds`` (wall), ``steps``, ``atoms``, ``ns_per_atom_step``.
    """
    L = _Lmp(sc)
    try:
        L.set_vars(_contact_vars(sc, sc.cell.H))
        L.set_vars({"datafile": str(packing.data_file)})
        L.file("common.in")
        L.cmd("read_data ${datafile}")
        L.cmd("group grains type 1")
        L.cmd("group vane type 2")
        L.file("contact.in")
        L.cmd("thermo_style custom step atoms")
        L.cmd("thermo 0")
        L.cmd("run 0 post no")
        t0 = _time.perf_counter()
        L.cmd(f"run {nsteps} pre no post no")
        wall = _time.perf_counter() - t0
        natoms = L.lmp.get_natoms()
    finally:
        L.close()
    return {"seconds": wall, "steps": nsteps, "atoms": natoms, "ns_per_atom_step": 1e9 * wall / (nsteps * natoms)}
