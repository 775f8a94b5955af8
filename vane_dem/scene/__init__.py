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
:func:`vane_dem.measure.threshold.threshold_stress` reads sigma_Y off the record.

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

Layout
------
* :mod:`~vane_dem.scene.schema`: the frozen dataclasses (one per section);
* :mod:`~vane_dem.scene.loading`: TOML in, validated :class:`Scene` out;
* :mod:`~vane_dem.scene.derived`: quantities that follow from a scene.

Use :func:`load_scene` (``"default"``, ``"tiny"`` and ``"demo"`` name the
bundled scenes) and :func:`derive` for the quantities ``vane-dem scene show``
prints.
"""

from .derived import (
    COST_PER_ATOM_STEP,
    DEFAULT_MAX_CORE_HOURS,
    MAX_RUN_STEPS,
    Derived,
    HertzLinearisation,
    check_run_cost,
    derive,
    dt_fraction,
    hertz_history_coeffs,
    hertz_linearisation,
    inertia_eff,
    lithostatic_pressure,
    mean_grain_volume,
    packing_key,
    packing_mismatch,
    rayleigh_time,
    run_core_hours,
    run_steps,
    same_packing,
    sample_count,
    sample_steps,
    timestep,
    vane_mass_inertia,
    vane_spheres,
)
from .loading import (
    BUNDLED,
    LEGACY_TANGENTIAL,
    SceneSource,
    apply_override,
    build_scene,
    differences,
    from_dict,
    load_scene,
    parse_override,
    read_raw,
    read_toml,
    scene_path,
    with_overrides,
)
from .schema import (
    SECTIONS,
    TANGENTIAL,
    Atwood,
    Cell,
    Grains,
    Gravity,
    Numerics,
    Protocol,
    RunContact,
    Sampling,
    Scene,
    Vane,
)

__all__ = [
    "Atwood", "BUNDLED", "COST_PER_ATOM_STEP", "Cell", "DEFAULT_MAX_CORE_HOURS", "Derived", "Grains", "Gravity",
    "HertzLinearisation", "LEGACY_TANGENTIAL", "MAX_RUN_STEPS", "Numerics", "Protocol", "RunContact", "SECTIONS", "Sampling", "Scene",
    "SceneSource", "TANGENTIAL", "Vane", "apply_override", "build_scene", "check_run_cost", "derive", "differences",
    "dt_fraction", "from_dict", "hertz_history_coeffs", "hertz_linearisation", "inertia_eff", "lithostatic_pressure",
    "load_scene", "mean_grain_volume", "packing_key", "packing_mismatch", "parse_override", "rayleigh_time", "read_raw", "read_toml",
    "run_core_hours", "run_steps", "same_packing", "sample_count", "sample_steps", "scene_path", "timestep",
    "vane_mass_inertia", "vane_spheres", "with_overrides",
]
