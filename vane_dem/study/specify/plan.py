"""The runs of a study, each a scene of its own, all from the one prepared packing.

* ``ramp``: a stress ramp up to ``threshold_sigma_max`` stopped at
  ``threshold_strain`` -> sigma_Y (:func:`vane_dem.measure.threshold.threshold_stress`);
* ``creep_s<sigma0>``: load as the scene's protocol says, then hold for
  ``t_w`` plus the longest first segment of the points
  (:meth:`~vane_dem.study.specify.spec.StudySpec.first_hold`: as long as the
  longest modulated run);
* ``mod_s<sigma0>_d<delta>_f<freq>``: load, hold ``t_w``, modulate.  The
  tank amplitude is derived from delta (:func:`vane_dem.dem.drive.tank_amplitude`);
* ``probe_s<sigma>``: with ``sigma_D_probes``, a hold as long as the creep
  holds, stopped at ``sigma_D_flow_strain``: does a constant load flow
  (:mod:`vane_dem.measure.flow_threshold`)?  Planned one wave at a time, from
  the probes before it.
* ``flow_s<load>_t<time>`` and ``arrest_s<load>_t<time>_to<sigma>``: with
  ``arrest_probes``, a flow at the flow load for the flow time, and drops
  from it to a lower load, one wave at a time
  (:mod:`vane_dem.measure.arrest`, :mod:`vane_dem.study.running.arrest`).

Every modulated run is planned for one segment
(:meth:`~vane_dem.study.specify.spec.StudySpec.segment`: ``modulation_time``, or
``segment_periods`` of its own periods); in a segmented study
(``max_periods`` > 0) a run is lengthened by :func:`lengthen`.  Its holds and modulated runs then
checkpoint every :func:`segment_checkpoint_interval`, so that every
segment's end is a checkpoint: an extended record is the uninterrupted
longer run bit for bit (:mod:`vane_dem.dem.checkpoint`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ... import dem
from ... import scene as scene_mod
from ...errors import InputError
from .spec import StudySpec

RAMP = "ramp"
CREEP = "creep"
MODULATED = "modulated"
PROBE = "probe"
FLOW = "flow"
ARREST = "arrest"


@dataclass(frozen=True)
class RunSpec:
    """One run of the study.

    Attributes
    ----------
    name : str
        File stem of its record (``runs/<name>.h5``).
    role : str
        ``"ramp"``, ``"creep"``, ``"modulated"``, ``"probe"``, ``"flow"`` or ``"arrest"``.
    sigma0 : float
        Mean stress, Pa (the ramp's ceiling for the ramp).
    delta, freq : float
        Modulation amplitude (Pa) and frequency (Hz); 0 without modulation.
    scene : Scene
        The scene the run executes.
    level : float
        The sigma0 level as the study names it (a fraction of sigma_Y, or Pa);
        what groups the runs of different replicas.  A flow run and its drops
        hold their flow time here instead (s, as ``arrest_flow_times`` names
        it): what groups them is their flow history.
    delta_key : float
        delta as the study names it (a fraction of sigma0, or Pa).
    full_length : bool
        A modulated run that is not stopped once decided nor lengthened: it
        lasts :meth:`~vane_dem.study.specify.spec.StudySpec.full_periods` (the drift's time course).
    """

    name: str
    role: str
    sigma0: float
    delta: float
    freq: float
    scene: scene_mod.Scene
    level: float = 0.0
    delta_key: float = 0.0
    full_length: bool = False


def tag(x: float) -> str:
    """A number as it appears in run names and in the summary's keys (``4``, ``0.5``, ``1e-05``)."""
    return f"{x:g}".replace("+", "")


def creep_name(sigma0: float) -> str:
    """Name of the creep hold at ``sigma0`` (Pa)."""
    return f"creep_s{tag(sigma0)}"


def f0_group(sigma0: float) -> str:
    """The fit's initial-fluidity group of the runs at ``sigma0``: loaded alike, one f0."""
    return f"s{tag(sigma0)}"


def ramp_run(sc: scene_mod.Scene, spec: StudySpec) -> RunSpec:
    """The threshold ramp: up to ``threshold_sigma_max``, stopped at ``threshold_strain``."""
    return RunSpec(RAMP, RAMP, spec.threshold_sigma_max, 0.0, 0.0, scene_mod.with_overrides(sc, {
        "protocol.sigma0": spec.threshold_sigma_max, "protocol.ramp_rate": spec.threshold_ramp_rate,
        "protocol.t_w": 0.0, "protocol.modulation_time": 0.0, "protocol.stop_strain": spec.threshold_strain,
        "atwood.amplitude": 0.0}))


def probe_run(sc: scene_mod.Scene, spec: StudySpec, sigma: float) -> RunSpec:
    """A flow-threshold probe: load to ``sigma`` (Pa) as the holds are loaded, hold as long, stop once it flows."""
    return RunSpec(f"probe_s{tag(sigma)}", PROBE, sigma, 0.0, 0.0, scene_mod.with_overrides(sc, {
        "protocol.sigma0": sigma, "protocol.t_w": spec.t_w + spec.first_hold(), "protocol.modulation_time": 0.0,
        "protocol.stop_strain": spec.sigma_D_flow_strain, "atwood.amplitude": 0.0}))


def drop_sample(sc: scene_mod.Scene, flow_time: float) -> tuple[int, float]:
    """(n, t_w): the flow run's branch is its sample n, and the load drops at ``ramp_time + t_w`` (s).

    The drop falls half a sample after sample n, the one nearest to
    ``flow_time`` after the load, so that a drop probe forked there applies,
    at every step up to the branch, the flow run's own torque.
    """
    span = scene_mod.sample_steps(sc) * scene_mod.timestep(sc, run=True)
    n = max(1, round((sc.ramp_time + flow_time) / span))
    return n, (n + 0.5) * span - sc.ramp_time


def flow_run(sc: scene_mod.Scene, spec: StudySpec, load: float, flow_time: float) -> RunSpec:
    """The flow a replica's drop probes start from: a step load to ``load`` (Pa), flowing ``flow_time`` (s).

    A step, whatever the holds' ramp: a load ramped to a little above the
    from-rest threshold may slip and jam again on the way (2 of 8 letter
    packings at 1.25 x the lowest flowing probe, ramped at 200 Pa/s); a step
    sets the packing flowing at once.
    """
    at = scene_mod.with_overrides(sc, {"protocol.sigma0": load, "protocol.ramp_rate": math.inf})
    n, t_w = drop_sample(at, flow_time)
    return RunSpec(f"flow_s{tag(load)}_t{tag(flow_time)}", FLOW, load, 0.0, 0.0, scene_mod.with_overrides(at, {
        "protocol.t_w": t_w + 2 * at.sampling.interval, "protocol.modulation_time": 0.0, "protocol.stop_strain": 0.0,
        "atwood.amplitude": 0.0, "atwood.waveform": "drop"}), level=flow_time)


def flow_name(run: RunSpec) -> str:
    """The flow run a drop probe (or the flow run itself) belongs to."""
    return run.name.split("_to", 1)[0].replace("arrest_", "flow_", 1)


def arrest_run(flow: RunSpec, spec: StudySpec, sigma: float, strain_at_drop: float) -> RunSpec:
    """A drop probe: the flow ``flow`` continued with its load dropped once to ``sigma`` (Pa) and held.

    It stops once its strain since the drop (``strain_at_drop`` then) passes
    ``arrest_flow_strain``: it flowed.
    """
    sc = flow.scene
    _, t_w = drop_sample(sc, flow.level)
    return RunSpec(f"{flow.name.replace('flow_', 'arrest_', 1)}_to{tag(sigma)}", ARREST, sigma, flow.sigma0 - sigma,
                   0.0, scene_mod.with_overrides(sc, {
                       "protocol.t_w": t_w, "protocol.modulation_time": spec.arrest_hold,
                       "protocol.stop_strain": abs(strain_at_drop) + spec.arrest_flow_strain,
                       "atwood.amplitude": dem.drive.tank_amplitude(sc, flow.sigma0 - sigma)}), level=flow.level)


def fork_sample(run: RunSpec, spec: StudySpec) -> int:
    """The samples a level's runs share with its hold: those up to the modulation's start (the last at or before it).

    Counted on ``run``'s own sampling (the hold's and its modulated runs' are
    the same): ``ramp_time + t_w`` over the span of a sample, rounded down.
    """
    sc = run.scene
    span = scene_mod.sample_steps(sc) * scene_mod.timestep(sc, run=True)
    return int(math.floor((sc.ramp_time + spec.t_w) / span + 1e-9))


def segment_checkpoint_interval(sc: scene_mod.Scene, spec: StudySpec) -> float | None:
    """A checkpoint interval (s) whose checkpoints fall on every segment's end, or None where none is reasonable.

    At frequency f, segment ``k`` ends after ``sample_count`` of ``ramp +
    t_w + k x segment(f)``, and a hold ends where the longest modulated
    run of its level does, so at one of those; checkpoints every g samples
    hit all of them when g divides every frequency's first end and its
    segment's length (with ``modulation_time`` segments: one frequency's
    alone).  None when that g is under 1/64 of the longest segment
    (checkpoints would cost more than they save): the scene's own interval
    stays, and extensions agree with an uninterrupted run only statistically.
    """
    g, longest = 0, 0
    for seg in sorted({spec.segment(f) for _, f in spec.points}):
        first = scene_mod.sample_count(sc, sc.ramp_time + spec.t_w + seg)
        step = scene_mod.sample_count(sc, sc.ramp_time + spec.t_w + 2 * seg) - first
        g, longest = math.gcd(g, first, step), max(longest, step)
    return g * sc.sampling.interval if 64 * g >= longest else None


def lengthen(run: RunSpec, spec: StudySpec, modulation_time: float) -> RunSpec:
    """The run with ``modulation_time`` (s) of modulation -- for a hold, held ``t_w + modulation_time`` -- instead."""
    if run.role == MODULATED:
        over = {"protocol.modulation_time": modulation_time}
    elif run.role == CREEP:
        over = {"protocol.t_w": spec.t_w + modulation_time}
    else:
        raise ValueError(f"the {run.role} run {run.name} has no length to change")
    return replace(run, scene=scene_mod.with_overrides(run.scene, over))


def run_length(run: RunSpec, spec: StudySpec) -> float:
    """How long the run modulates (a hold: how long it holds past ``t_w``), s."""
    p = run.scene.protocol
    return p.modulation_time if run.role == MODULATED else p.t_w - spec.t_w


def check_amplitudes(sc: scene_mod.Scene, spec: StudySpec, sigma0_max: float) -> None:
    """Refuse, before anything runs, a point whose delta needs the mass out of the water at ``sigma0_max`` (Pa)."""
    for d, f in spec.points:
        delta = d * sigma0_max if spec.delta_fraction else d
        amp = dem.drive.tank_amplitude(sc, delta)
        if amp >= sc.atwood.immersion:
            raise InputError("study.points", [d, f], f"delta = {delta:.4g} Pa needs atwood.amplitude = {amp:.3g} m, "
                                                     f"beyond atwood.immersion = {sc.atwood.immersion:g} m; raise "
                                                     f"atwood.area or atwood.immersion")


def plan_runs(sc: scene_mod.Scene, spec: StudySpec, *, full_length: bool = False) -> list[RunSpec]:
    """Every run of the study, validated: an impossible point is refused before anything runs.

    With relative stresses not yet resolved (:func:`vane_dem.study.specify.spec.resolve`)
    the plan is the threshold ramp alone.  ``full_length``: this replica runs
    ``spec.full_length_point`` at full length.

    Raises
    ------
    InputError
        When a point's delta needs a tank amplitude beyond ``atwood.immersion``.
    """
    runs = [ramp_run(sc, spec)]
    for s0, level in zip(spec.sigma0, spec.levels()):
        runs += _level_runs(sc, spec, s0, level, full_length)
    return runs


def _level_runs(sc: scene_mod.Scene, spec: StudySpec, s0: float, level: float,
                full_length: bool = False) -> list[RunSpec]:
    """The hold and the modulated runs at one sigma0 (Pa)."""
    if spec.segmented:  # the load's length depends on sigma0 (a finite ramp): align per level
        at = scene_mod.with_overrides(sc, {"protocol.sigma0": s0})
        if (ci := segment_checkpoint_interval(at, spec)) is not None:
            sc = scene_mod.with_overrides(sc, {"numerics.checkpoint_interval": ci})
    runs = [RunSpec(creep_name(s0), CREEP, s0, 0.0, 0.0, scene_mod.with_overrides(sc, {
        "protocol.sigma0": s0, "protocol.t_w": spec.t_w + spec.first_hold(), "protocol.modulation_time": 0.0,
        "protocol.stop_strain": 0.0, "atwood.amplitude": 0.0}), level=level)]
    check_amplitudes(sc, spec, s0)
    for dk, f in spec.points:
        d = dk * s0 if spec.delta_fraction else dk
        amp = dem.drive.tank_amplitude(sc, d)
        full = full_length and spec.full_length_point == (dk, f)
        length = spec.full_periods(level, dk) / f if full else spec.segment(f)
        runs.append(RunSpec(f"mod_s{tag(s0)}_d{tag(d)}_f{tag(f)}", MODULATED, s0, d, f, scene_mod.with_overrides(sc, {
            "protocol.sigma0": s0, "protocol.t_w": spec.t_w, "protocol.modulation_time": length,
            "protocol.stop_strain": 0.0, "atwood.amplitude": amp, "atwood.frequency": f}), level=level,
            delta_key=dk, full_length=full))
    return runs
