"""Quantities that follow from a scene alone (SI units), computed once per scene.

:func:`derive` returns one frozen :class:`Derived` per scene (cached: a
scene is immutable); ``vane-dem scene show`` prints it.  The contact
linearisation that several contact models share is :func:`hertz_linearisation`.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..errors import InputError, require_positive

if TYPE_CHECKING:  # the schema imports nothing from here; only type hints point back
    from .schema import Scene


def mean_grain_volume(d: float, p: float) -> float:
    """<pi D^3/6> for D uniform in d(1 +- p) (m^3)."""
    # <D^3> of a uniform law on [a, b] is (b^4 - a^4) / (4 (b - a))
    if p == 0:
        return math.pi * d**3 / 6
    a, b = d * (1 - p), d * (1 + p)
    return math.pi / 6 * (b**4 - a**4) / (4 * (b - a))


def rayleigh_time(sc: Scene) -> float:
    """Rayleigh time of the smallest grain (s): pi r sqrt(rho/G) / (0.1631 nu + 0.8766)."""
    g = sc.grains
    r = 0.5 * g.diameter * (1 - g.polydispersity)
    shear = g.youngs_modulus / (2 * (1 + g.poisson_ratio))
    return math.pi * r * math.sqrt(g.density / shear) / (0.1631 * g.poisson_ratio + 0.8766)


def dt_fraction(sc: Scene, *, run: bool = False) -> float:
    """The DEM timestep in Rayleigh times: the preparation's, or with ``run`` the runs'.

    The runs' is ``numerics.run_dt_fraction`` where set, else ``numerics.dt_fraction``.
    """
    n = sc.numerics
    return n.run_dt_fraction if run and n.run_dt_fraction is not None else n.dt_fraction


def timestep(sc: Scene, *, run: bool = False) -> float:
    """The DEM timestep (s): :func:`dt_fraction` Rayleigh times."""
    return dt_fraction(sc, run=run) * rayleigh_time(sc)


def sample_steps(sc: Scene) -> int:
    """DEM steps per sample of a run: ``sampling.interval`` in whole run timesteps (>= 1)."""
    return max(1, int(round(sc.sampling.interval / timestep(sc, run=True))))


def sample_count(sc: Scene, duration: float | None = None) -> int:
    """Samples a driven run of ``duration`` (s; default the scene's) records: whole samples covering it (>= 1)."""
    d = sc.duration if duration is None else duration
    return max(1, int(math.ceil(d / (sample_steps(sc) * timestep(sc, run=True)) - 1e-9)))


#: wall time of one atom-step of a driven run on this project's 2-core machine, s: 386 ns, measured over the
#: ``letter`` study's 120 modulated runs (460 grains + 68 vane spheres, both cores busy; docs/benchmarks.md "The
#: cost of a study", docs/study.md, analysis/letter_mindlin/).  The highest of the measured values (270 ns at 2,800 atoms
#: alone, 312 ns at 20,000 grains on two ranks), so that a run let through costs no more than its estimate.
COST_PER_ATOM_STEP = 386e-9

#: most DEM steps a run may take, whatever its cost bound: 1e10 steps of the bundled scenes' 1.8 us are 5 hours of
#: simulated time, 600 core-hours in the tiny cell and 73 with no grains at all (the vane's 68 spheres alone)
MAX_RUN_STEPS = 10**10

#: the cost a run may have unless told otherwise (``vane-dem run --max-core-hours``, ``dem.run(max_core_hours=)``)
DEFAULT_MAX_CORE_HOURS = 24.0


def run_steps(sc: Scene) -> int:
    """DEM steps of a whole run of ``sc``: :func:`sample_count` samples of :func:`sample_steps` steps.

    An upper bound where ``protocol.stop_strain`` may stop the run sooner, or
    where a resume starts it from a checkpoint.
    """
    return sample_count(sc) * sample_steps(sc)


def run_core_hours(sc: Scene) -> float:
    """Estimated cost of a whole run of ``sc``, core-hours: steps x atoms x :data:`COST_PER_ATOM_STEP`.

    The atoms are the grains poured and the vane's spheres: an upper bound,
    since placing the vane deletes the grains it overlaps.
    """
    return run_steps(sc) * (sc.n_grains_inserted + len(vane_spheres(sc))) * COST_PER_ATOM_STEP / 3600.0


def duration_field(sc: Scene) -> tuple[str, float]:
    """The protocol field behind the longest phase of the run, and its value (what to change to shorten it)."""
    p = sc.protocol
    phases = (("protocol.ramp_rate", sc.ramp_time, p.ramp_rate), ("protocol.t_w", p.t_w, p.t_w),
              ("protocol.modulation_time", p.modulation_time, p.modulation_time))
    name, _, value = max(phases, key=lambda ph: ph[1])
    return name, value


def check_run_cost(sc: Scene, max_core_hours: float = DEFAULT_MAX_CORE_HOURS) -> float:
    """Refuse a run of ``sc`` estimated to cost more than ``max_core_hours``; the estimate otherwise (core-hours).

    Parameters
    ----------
    sc : Scene
    max_core_hours : float
        Bound on :func:`run_core_hours`, core-hours (> 0; ``inf``: no bound).

    Returns
    -------
    float
        The estimate, core-hours.

    Raises
    ------
    InputError
        One line with the estimate, naming the grain count where the atoms
        outnumber the steps and the longest phase's protocol field otherwise.
    """
    limit = require_positive("--max-core-hours", max_core_hours, allow_inf=True)
    steps = run_steps(sc)
    atoms = sc.n_grains_inserted + len(vane_spheres(sc))
    hours = run_core_hours(sc)
    if hours > limit:
        # the larger factor is the one out of scale: a run is 1e4-1e6 steps of 1e2-1e5 atoms
        field, value = ("grains.count", sc.grains.count) if atoms > steps else duration_field(sc)
        raise InputError(field, value, f"the run would cost about {hours:.3g} core-hours ({steps:.3g} steps x "
                                       f"{atoms} atoms x {COST_PER_ATOM_STEP * 1e9:.0f} ns per atom-step, as "
                                       f"measured here), beyond --max-core-hours = {limit:g}: shorten the "
                                       f"protocol, use fewer grains, or raise --max-core-hours")
    return hours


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



@dataclass(frozen=True)
class HertzLinearisation:
    """Two mean grains pressed by the vane-depth load ``F = P d^2`` (Hertz), linearised about that overlap.

    Attributes
    ----------
    e_star : float
        Contact modulus E* = E / (2 (1 - nu^2)), Pa.
    r_star : float
        Reduced radius R* = d/4, m.
    m_star : float
        Reduced mass of two mean grains, kg.
    overlap : float
        Hertz overlap delta0 under F, m.
    k_normal : float
        Tangent normal stiffness 2 E* sqrt(R* delta0), N/m.
    k_tangential : float
        Mindlin's no-slip tangential stiffness at that overlap,
        k_normal 2 (1 - nu) / (2 - nu), N/m.
    """

    e_star: float
    r_star: float
    m_star: float
    overlap: float
    k_normal: float
    k_tangential: float


def hertz_linearisation(sc: Scene) -> HertzLinearisation:
    """The Hertz/Mindlin contact of two mean grains linearised at the vane-depth load (:func:`lithostatic_pressure`)."""
    g = sc.grains
    e_star = g.youngs_modulus / (2 * (1 - g.poisson_ratio**2))
    r_star = g.diameter / 4
    m_star = 0.5 * g.density * math.pi * g.diameter**3 / 6
    force = max(lithostatic_pressure(sc), 1e-12) * g.diameter**2
    overlap = (3 * force / (4 * e_star * math.sqrt(r_star))) ** (2 / 3)
    kn = 2 * e_star * math.sqrt(r_star * overlap)
    return HertzLinearisation(e_star, r_star, m_star, overlap, kn, kn * 2 * (1 - g.poisson_ratio) / (2 - g.poisson_ratio))


def hertz_history_coeffs(sc: Scene, restitution: float | None = None) -> dict[str, float]:
    """Coefficients of ``pair_style gran/hertz/history`` matching the scene's grains (SI).

    ``restitution`` replaces ``grains.restitution`` where given (a run's
    ``[run_contact]``).

    LAMMPS's force is ``sqrt(delta R*) [kn delta - m* gamma_n v_n]`` normally
    and ``sqrt(delta R*) [-kt xi - m* gamma_t v_t]`` tangentially (Coulomb
    capped), with ``R* = Ri Rj/(Ri+Rj)`` and ``m*`` alike.  Hertz gives
    ``kn = 4/3 E*``, ``E* = E / (2 (1 - nu^2))``; Mindlin's no-slip stiffness
    ``8 G* a`` gives ``kt = 4 G / (2 - nu)``.  This damping (proportional to
    sqrt(delta)) makes the restitution depend on the impact speed, so
    ``gamma_n`` is chosen to give ``grains.restitution`` for two mean grains
    linearised about the overlap of the vane-depth load
    (:func:`hertz_linearisation`): damping ratio ``beta = -ln e / sqrt(pi^2 +
    ln^2 e)``, ``gamma_n = 2 beta sqrt(k/m*) / sqrt(R* delta0)``;
    ``gamma_t = gamma_n / 2``.
    """
    g = sc.grains
    lin = hertz_linearisation(sc)
    shear = g.youngs_modulus / (2 * (1 + g.poisson_ratio))
    lne = math.log(g.restitution if restitution is None else restitution)
    beta = -lne / math.sqrt(math.pi**2 + lne**2)
    gamma_n = 2 * beta * math.sqrt(lin.k_normal / lin.m_star) / math.sqrt(lin.r_star * lin.overlap)
    return {"kn": 4 / 3 * lin.e_star, "kt": 4 * shear / (2 - g.poisson_ratio), "gamma_n": gamma_n,
            "gamma_t": 0.5 * gamma_n}


def lithostatic_pressure(sc: Scene) -> float:
    """rho phi g h at the vane depth h (Pa), with the nominal packing fraction."""
    g = sc.grains
    return g.density * g.phi_nominal * sc.gravity.g * sc.vane.depth



@dataclass(frozen=True)
class Derived:
    """Everything ``vane-dem scene show`` prints beside the scene (SI units).

    Times in s, lengths in m, masses in kg, inertias in kg m^2, stresses in
    Pa, torques in N m; ``stress_per_torque`` in 1/m^3, ``strain_per_angle``
    in 1/rad; ``stiffness_number`` = (E/P)^(2/3) is dimensionless.

    ``n_grains_inserted`` is the count poured (``grains.count``, or
    ``fill_height`` converted); placing the vane deletes the grains it
    overlaps, so the count the runs simulate, ``n_grains`` of the packing
    statistics (:class:`vane_dem.dem.Packing`), is smaller and known only
    once the packing is prepared.  ``dt`` is the runs' time step (the
    preparation's unless ``numerics.run_dt_fraction`` is set).
    """

    rayleigh_time: float
    dt: float
    stiffness_number: float
    inertial_time: float
    lithostatic_pressure: float
    inertia_eff: float
    inertia_vane: float
    vane_mass: float
    vane_spheres: int
    stress_per_torque: float
    strain_per_angle: float
    n_grains_inserted: int
    fill_height: float
    mass: float
    torque0: float
    buoyancy_mean: float
    delta_torque: float
    delta: float
    ramp_time: float
    duration: float
    n_steps: int
    units: str = "SI"

    def as_dict(self) -> dict[str, Any]:
        """The fields as a plain dict, in declaration order."""
        return dataclasses.asdict(self)


@functools.lru_cache(maxsize=256)
def derive(sc: Scene) -> Derived:
    """The derived quantities of a scene, computed once (a :class:`Scene` is frozen and hashable)."""
    P = lithostatic_pressure(sc)
    g = sc.grains
    dt = timestep(sc, run=True)
    mass_v, _, _, izz = vane_mass_inertia(sc)
    return Derived(
        rayleigh_time=rayleigh_time(sc), dt=dt, stiffness_number=(g.youngs_modulus / P) ** (2 / 3),
        inertial_time=g.diameter * math.sqrt(g.density / P), lithostatic_pressure=P,
        inertia_eff=izz + sc.mass * sc.atwood.pulley_radius**2, inertia_vane=izz, vane_mass=mass_v,
        vane_spheres=len(vane_spheres(sc)), stress_per_torque=sc.stress_per_torque,
        strain_per_angle=sc.strain_per_angle, n_grains_inserted=sc.n_grains_inserted,
        fill_height=sc.fill_height, mass=sc.mass,
        torque0=sc.torque0, buoyancy_mean=sc.buoyancy_mean, delta_torque=sc.delta_torque, delta=sc.delta,
        ramp_time=sc.ramp_time, duration=sc.duration, n_steps=int(math.ceil(sc.duration / dt)))


def packing_key(sc: Scene) -> str:
    """Hash of everything that shapes the prepared packing (cell, grains, vane, g, numerics, seed)."""
    d = sc.to_dict()
    relevant = {k: d[k] for k in ("cell", "grains", "vane", "gravity")}
    # the count is what LAMMPS sees; fill_height is only its other spelling (and rounds differently)
    relevant["grains"] = {k: v for k, v in relevant["grains"].items() if k not in ("fill_height", "phi_nominal")}
    relevant["numerics"] = {k: d["numerics"][k] for k in ("dt_fraction", "skin", "settle_ke", "settle_max_time")}
    relevant["seed"] = sc.seed
    relevant["format"] = 3  # bump when the preparation procedure changes
    blob = json.dumps(relevant, sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()[:16]



def same_packing(sc: Scene, meta: dict) -> bool:
    """False when a record's metadata names a packing other than this scene's (the preparation changed since).

    Records without a packing key (not from the DEM) count as the same.
    """
    key = (meta.get("packing") or {}).get("key")
    return key is None or key == packing_key(sc)


def packing_mismatch(meta: dict, stats: dict | None) -> str | None:
    """Why a record's metadata names other packing content than ``stats`` (a cache entry's statistics), or None.

    The packing key names the recipe; the same recipe prepared again (another
    LAMMPS, another MPI layout, ``prepare --force``) can settle the grains
    differently, so the key alone does not tie a record to the grains it ran
    on.  The SHA-256 of the packing's data file does.  Where either side has
    no checksum (records of vane_dem < 0.2, runs that are not DEM), there is
    nothing to compare and the answer is None.
    """
    ran = (meta.get("packing") or {}).get("data_sha256")
    have = (stats or {}).get("data_sha256")
    if ran is None or have is None or ran == have:
        return None
    return (f"ran on packing {ran[:12]}, not on the {have[:12]} that the cache now holds under the same key "
            f"{(stats or {}).get('key', '?')} (prepared again since)")
