"""Packing preparation: pour, settle, place the vane, cache (:func:`prepare`).

LAMMPS runs ``lammps_inputs/pack.in``: grains are inserted at random without
overlap in a tall cylinder (at most 30 % volume fraction of exclusion
spheres, far from the random-insertion jamming limit) and the count created
is checked against the count asked.  They fall and settle under gravity
until the *translational* kinetic energy per grain is below
``numerics.settle_ke * m g d``; then every grain's velocity and spin are set
to zero.  Rotation is left out of the test because a rattler resting on the
floor alone (one contact) can spin about the vertical for most of a second:
no contact resists a spin about its own normal (the contact model has no
twisting friction), so that one grain's spin kept a settled bed of
seed 1812779509 (letter scene, replica 3) "moving" four times longer than
its translation took to die out.  A rolling grain moves its centre, so the
translational test still sees it.  The poured bed is only settled to
:data:`SURFACE_KE_FACTOR` times that energy before the vane goes in.
The free surface is measured (median of the top grain in 1.5 d columns), the
packing fraction in the bulk (centres in a core cylinder 2 d away from walls,
floor and surface).  The vane spheres are then created with their mid-height
at depth ``h`` below that surface; grains overlapping them are deleted
(``lammps_inputs/vane.in``) and the rest resettle around the still vane.
The packing is written with ``write_data`` to ``$VANE_DEM_CACHE`` (default
``~/.cache/vane_dem/packings``) as ``<key>.data`` plus ``<key>.json``
(statistics, with the data file's size and SHA-256), ``key`` =
:func:`vane_dem.scene.packing_key`, so a sweep over protocol parameters
prepares once.  The data file is published only once it is whole (atom
count, sections); an entry is checked against its checksum on each use and
prepared again when damaged.  ``write_data`` keeps no contact history:
the run starts with fresh tangential springs, the ramp rebuilds them.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import storage
from ..errors import InputError, RunError
from ..progress import progress as progress_bar
from ..scene import Scene, mean_grain_volume, packing_key, timestep, vane_spheres
from .contact import contact_variables
from .profile import Lammps, check_log_path, lammps_path, say_once
from .templates import COORDINATION, PACK, TOPUP, VANE, VANE_SPHERE

#: the poured bed, before the vane goes in, counts as settled at this multiple of
#: numerics.settle_ke (the final resettling uses 1).  With the translational test it
#: took the letter's 8 replicas 0.062 + 0.036 s of simulated time to prepare instead
#: of 0.081 + 0.047 s (medians), with the same distributions of packing fraction,
#: coordination and sigma_Y (analysis/bench_prepare/)
SURFACE_KE_FACTOR = 10.0

# RanMars (create_atoms random, random() in variables) wants seeds in [1, 9e8]
_SEED_MODULUS = 899_999_999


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
        ``vane_center_z`` m, ...).  The grain counts: ``n_requested``
        (:attr:`vane_dem.scene.Scene.n_grains_inserted`) and ``n_created``
        (what LAMMPS inserted, checked equal), ``n_deleted`` (overlapped by
        the vane) and ``n_grains``, what is left and every run simulates:
        ``n_grains = n_created - n_deleted``.  ``settle_time`` and
        ``resettle_time`` (s simulated), ``settle_ke`` (J, translational,
        per grain), ``rest_spin_ke`` (J per grain, the rotational energy
        left when the packing came to rest and was stopped), ``wall_s``
        (s of wall time of the phases ``pour``, ``settle``, ``vane`` and
        ``total``).
    """

    key: str
    data_file: Path
    stats: dict[str, Any]


@dataclass(frozen=True)
class _Column:
    """Where the grains are inserted (m) and how high the box is."""

    dmax: float
    radius: float
    z_lo: float
    z_hi: float
    box_height: float

    @classmethod
    def of(cls, sc: Scene) -> _Column:
        g, c, d = sc.grains, sc.cell, sc.grains.diameter
        dmax = d * (1 + g.polydispersity)
        rins = c.R - 0.5 * dmax - 0.05 * d
        zlo = 0.5 * dmax + 0.05 * d
        # tall enough for the count at <= 30 % volume fraction of the exclusion spheres
        zhi = zlo + sc.n_grains_inserted * math.pi * dmax**3 / 6 / (0.30 * math.pi * rins**2) + dmax
        return cls(dmax, rins, zlo, zhi, max(c.H, zhi + dmax))


def cache_dir() -> Path:
    """The packing cache: ``$VANE_DEM_CACHE`` or ``~/.cache/vane_dem/packings``."""
    env = os.environ.get("VANE_DEM_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "vane_dem" / "packings"


def data_file_damage(path: str | os.PathLike) -> str | None:
    """Why a data file of ``write_data`` is not whole (cut short: LAMMPS ignores a full disk), or None.

    Whole means: an atom count in its header, as many lines in its
    ``Atoms`` and ``Velocities`` sections, and a last line that ends.
    """
    try:
        text = Path(path).read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        return f"unreadable ({exc})"
    m = re.search(r"^\s*(\d+)\s+atoms\s*$", text, re.M)
    if m is None:
        return "no atom count in its header"
    if not text.endswith("\n"):
        return "its last line is cut"
    counts: dict[str, int] = {}
    section = None
    for line in text.splitlines():
        word = line.split("#")[0].strip()
        if word in ("Atoms", "Velocities"):
            section = word
            counts[section] = 0
        elif word and section is not None:
            if word[0].isalpha():
                section = None  # a section this check does not count
            else:
                counts[section] += 1
    n = int(m.group(1))
    for name in ("Atoms", "Velocities") if n else ():
        if counts.get(name, 0) != n:
            return f"{counts.get(name, 0)} lines under {name}, not its {n} atoms"
    return None


def _entry_damage(data: Path, stats: Any) -> str | None:
    """Why a cache entry is not whole, or None: its data file against the size and checksum written with it."""
    if not isinstance(stats, dict):
        return "its statistics file holds no statistics"
    if "data_sha256" not in stats:  # an entry of vane_dem < 0.2 carries no checksum: check its structure
        return data_file_damage(data)
    size = data.stat().st_size
    if size != stats.get("data_bytes"):
        return f"{data.name} holds {size} bytes, not the {stats.get('data_bytes')} written"
    with open(data, "rb") as fh:
        if hashlib.file_digest(fh, "sha256").hexdigest() != stats["data_sha256"]:
            return f"{data.name} differs from the checksum written with it"
    return None


def cached_packing(sc: Scene) -> Packing | None:
    """The cached packing of this scene, or None (also when the entry is damaged: it is then prepared again).

    An entry is checked on every use against the size and SHA-256 written
    with it; a damaged or partial one is reported in one line on stderr
    (rank 0) and treated as absent, so that :func:`prepare` heals it.
    """
    key = packing_key(sc)
    data, js = cache_dir() / f"{key}.data", cache_dir() / f"{key}.json"
    if not (data.is_file() and js.is_file()):
        return None
    try:
        stats = json.loads(js.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        why = f"its statistics file {js.name} is unreadable ({type(exc).__name__})"
    else:
        why = _entry_damage(data, stats)
    if why is None:
        return Packing(key, data, stats)
    say_once(f"packing cache entry {key} in {cache_dir()} is damaged ({why}); it is prepared again")
    return None


def prepare(sc: Scene, *, progress: bool = False, force: bool = False,
            lammps_log: str | os.PathLike | None = None) -> Packing:
    """Prepare (or fetch from the cache) the settled packing with the vane in place.

    Parameters
    ----------
    sc : Scene
    progress : bool
        Show a tqdm bar of the settling (stderr, rank 0).
    force : bool
        Prepare again even if cached.
    lammps_log : path-like, optional
        Keep the LAMMPS log of the preparation there (replaced).  A packing
        taken from the cache runs no LAMMPS and writes no log.

    Raises
    ------
    InputError
        The cache is not writable (before LAMMPS starts).
    RunError
        Too few grains inserted, no rest within ``numerics.settle_max_time``,
        a vane that would touch the floor, or a LAMMPS failure.
    """
    if not force:
        hit = cached_packing(sc)
        if hit is not None:
            return hit
    try:
        storage.check_writable(cache_dir() / "probe")
    except OSError as exc:
        raise InputError("VANE_DEM_CACHE", str(cache_dir()), f"packing cache not writable ({exc})") from None
    log = None if lammps_log is None else check_log_path(lammps_log)
    with Lammps(sc, log=log) as lmp:
        return _prepare(lmp, sc, progress)


def _prepare(lmp: Lammps, sc: Scene, progress: bool) -> Packing:
    col = _Column.of(sc)
    clock = [time.perf_counter()]

    def lap() -> float:
        clock.append(time.perf_counter())
        return clock[-1] - clock[-2]

    stats = _pour(lmp, sc, col)
    wall = {"pour": lap()}
    if sc.n_grains_inserted > 0:
        stats.update(_settled(lmp, sc, col, progress))
        zc = stats["surface_height"] - sc.vane.depth
        if zc - sc.vane.H0 / 2 < 0.5 * col.dmax:
            raise RunError(f"the settled packing is {stats['surface_height']:.4g} m high: the vane at vane.depth = "
                           f"{sc.vane.depth:.4g} m would touch the floor; lower vane.depth or add grains")
    else:
        stats.update(settle_time=0.0, settle_ke=0.0, phi=0.0, surface_height=0.0)
        zc = sc.cell.H / 2
    stats["vane_center_z"] = zc
    wall["settle"] = lap()
    stats.update(_place_vane(lmp, sc, col, zc, progress))
    wall["vane"] = lap()
    # what each phase cost here (s of wall time, this machine's load included)
    stats["wall_s"] = {**wall, "total": clock[-1] - clock[0]}
    stats["lammps_version"] = lmp.version()
    key = packing_key(sc)
    data = cache_dir() / f"{key}.data"
    with storage.lammps_output(data, root=lmp.root) as tmp:
        lmp.command(f"write_data {lammps_path(tmp)} nocoeff")
        if lmp.root:  # published only whole: write_data reports no failed write
            why = data_file_damage(tmp)
            if why is not None:
                raise RunError(f"LAMMPS wrote an incomplete packing file to {cache_dir()} ({why}): is the disk "
                               f"full? Nothing was cached")
            stats["data_bytes"] = tmp.stat().st_size
            with open(tmp, "rb") as fh:
                stats["data_sha256"] = hashlib.file_digest(fh, "sha256").hexdigest()
    if lmp.root:
        storage.write_json(cache_dir() / f"{key}.json", stats)
    return Packing(key, data, stats)


def _pour(lmp: Lammps, sc: Scene, col: _Column) -> dict[str, Any]:
    """Create the box and insert the grains; statistics of the insertion."""
    g, n = sc.grains, sc.n_grains_inserted
    PACK.run(lmp, {
        **contact_variables(sc, col.box_height),
        "rins": col.radius, "zins_lo": col.z_lo, "zins_hi": col.z_hi, "n_grains": n, "seed": sc.seed,
        "seed2": (sc.seed * 7919) % _SEED_MODULUS + 1, "overlap": col.dmax * 1.001,
        "d": float(g.diameter), "poly": float(g.polydispersity), "rho": float(g.density),
    })
    created = lmp.natoms()
    # random insertion now and then gives up on a grain or two of a large count
    # (seen: 19,999 of 20,000 at 30 % exclusion fraction); top up with a derived
    # seed, deterministic for a given scene
    for k in range(1, 4):
        if created >= n:
            break
        TOPUP.run(lmp, count=n - created, seed=(sc.seed + 104729 * k) % _SEED_MODULUS + 1,
                  overlap=col.dmax * 1.001, rho=float(g.density))
        created = lmp.natoms()
    if created != n:
        raise RunError(f"asked for grains.count = {n} grains, LAMMPS inserted {created}: the insertion column "
                       f"is too dense; lower grains.count / fill_height or raise cell.H")
    return {"n_requested": n, "n_created": created, "key": packing_key(sc)}


def _settled(lmp: Lammps, sc: Scene, col: _Column, progress: bool) -> dict[str, Any]:
    """Let the poured grains settle; the surface height and bulk packing fraction."""
    d, R = sc.grains.diameter, sc.cell.R
    # by t_fall the highest grain would have reached the floor in free fall: every grain has
    # landed, and what moves then is the bed's own motion (at t = 0 nothing moves yet)
    t_fall = math.sqrt(2 * col.z_hi / sc.gravity.g)
    # this bed need only be still enough for its surface to stay put (grains ~1e-3 d/ms at 10x):
    # the vane's placement disturbs it anyway, and the resettling after it applies the full test
    settle_time, settle_ke, _ = settle(lmp, sc, sc.n_grains_inserted, t_fall, "settling", progress,
                                    factor=SURFACE_KE_FACTOR)
    x, r, _ = lmp.gather()
    surface = surface_height(x, r, d)
    core = (np.hypot(x[:, 0], x[:, 1]) < R - 2 * d) & (x[:, 2] > 2 * d) & (x[:, 2] < surface - 2 * d)
    vol_core = math.pi * (R - 2 * d) ** 2 * max(surface - 4 * d, 1e-30)
    phi = float(np.sum(4 / 3 * math.pi * r[core] ** 3) / vol_core) if core.any() else float("nan")
    return {"settle_time": settle_time, "settle_ke": settle_ke, "phi": phi, "surface_height": surface}


def _place_vane(lmp: Lammps, sc: Scene, col: _Column, zc: float, progress: bool) -> dict[str, Any]:
    """Create the vane spheres centred at height ``zc``, delete the grains they overlap, resettle."""
    v, n = sc.vane, sc.n_grains_inserted
    spheres = vane_spheres(sc)
    for (x0, y0, z0) in spheres:
        VANE_SPHERE.run(lmp, x=x0, y=y0, z=zc + z0)
    VANE.run(lmp, {"vt": float(v.thickness), "vrho": float(v.density), "vcut": 0.5 * (col.dmax + v.thickness)})
    stats: dict[str, Any] = {"vane_spheres": len(spheres), "n_grains": lmp.natoms() - len(spheres)}
    stats["n_deleted"] = n - stats["n_grains"]
    if n > 0:
        # the grains resettle around the still vane; KE was disturbed by the deletion
        stats["resettle_time"], _, stats["rest_spin_ke"] = settle(lmp, sc, stats["n_grains"], 2e-3, "resettling",
                                                                  progress)
        COORDINATION.run(lmp)
        lmp.run(0, post=False)
        stats["coordination"] = float(lmp.thermo()["c_zm"])
    else:
        stats["resettle_time"], stats["coordination"], stats["rest_spin_ke"] = 0.0, 0.0, 0.0
    return stats


def settle(lmp: Lammps, sc: Scene, n: int, t_min: float, label: str, progress: bool, *,
           factor: float = 1.0) -> tuple[float, float, float]:
    """Run until the translational kinetic energy per grain is below ``factor settle_ke m g d``, at least ``t_min`` s.

    With ``factor = 1`` (the packing at rest) the grains' velocities and
    angular velocities are then set to zero: what is left is a spin about a
    lone contact's normal, which nothing damps (see the module's docstring).
    Above 1 the grains keep moving: stopping a bed that still rearranges
    would freeze it with fewer contacts (seen: coordination 3.8 instead of
    3.93 in the letter's cell).

    Parameters
    ----------
    lmp : Lammps
        An instance whose thermo yields ``c_kg`` and ``c_rg`` (J).
    sc : Scene
    n : int
        Number of grains the energy is shared by.
    t_min : float
        Least simulated time, s.
    label : str
        Name of the phase, in the progress bar and in the error.
    progress : bool
        tqdm bar on stderr (rank 0).
    factor : float
        Multiple of ``numerics.settle_ke`` that counts as settled here.

    Returns
    -------
    (time, ke, spin)
        Simulated time settled (s) and the final translational and
        rotational kinetic energies per grain (J), before the grains were
        stopped.

    Raises
    ------
    RunError
        No rest within ``numerics.settle_max_time``.
    """
    g = sc.grains
    dt = timestep(sc)
    m_grain = g.density * mean_grain_volume(g.diameter, g.polydispersity)
    ke_tol = factor * sc.numerics.settle_ke * m_grain * sc.gravity.g * g.diameter
    chunk = max(100, int(round(5e-4 / dt)))
    t, ke, first = 0.0, math.inf, True
    bar = progress_bar(total=sc.numerics.settle_max_time, desc=label, unit="s sim (at most)",
                       enabled=progress and lmp.root, leave=False,
                       bar_format="{l_bar}{bar}| {n:.3g}/{total:.3g} s sim (at most) [{elapsed}{postfix}]")
    try:
        while t < sc.numerics.settle_max_time:
            # the first chunk sets the fixes up; later ones continue it
            lmp.run(chunk, pre=first, post=first)
            first = False
            th = lmp.thermo()
            t += chunk * dt
            ke, spin = th["c_kg"] / max(n, 1), th["c_rg"] / max(n, 1)
            bar.update(chunk * dt)
            bar.set_postfix(ke_ratio=f"{ke / ke_tol:.2g}")
            if t >= t_min and ke < ke_tol:
                if factor == 1.0:
                    lmp.command("velocity grains set 0.0 0.0 0.0 units box")
                    lmp.command("set group grains omega 0.0 0.0 0.0")
                return t, ke, spin
    finally:
        bar.close()
    raise RunError(f"{label}: the packing did not come to rest within numerics.settle_max_time = "
                   f"{sc.numerics.settle_max_time} s (translational KE per grain {ke:.3g} J > {ke_tol:.3g} J); "
                   f"raise numerics.settle_max_time or numerics.settle_ke, or lower grains.restitution")


def surface_height(x: np.ndarray, r: np.ndarray, d: float) -> float:
    """Free-surface height of a packing: median over 1.5 d columns of the top of the highest grain.

    Parameters
    ----------
    x : ndarray (N, 3)
        Grain centres, m.
    r : ndarray (N,)
        Grain radii, m.
    d : float
        Mean grain diameter, m.

    Returns
    -------
    float
        Height in m (0 for no grains).
    """
    if len(x) == 0:
        return 0.0
    cell = 1.5 * d
    ij = np.floor(x[:, :2] / cell).astype(int)
    tops: dict[tuple[int, int], float] = {}
    for (i, j), top in zip(map(tuple, ij), x[:, 2] + r):
        if top > tops.get((i, j), -math.inf):
            tops[(i, j)] = top
    return float(np.median(list(tops.values())))
