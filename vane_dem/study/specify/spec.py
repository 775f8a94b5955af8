"""The ``[study]`` table of a scene: what to measure, validated against the scene (SI units).

::

    [study]
    sigma0 = [4.0, 7.0]                  # Pa, mean stresses
    points = [[0.5, 100.0], [1.0, 100.0]]  # (delta Pa, frequency Hz) modulation points
    t_w = 0.05                           # s, hold before the modulation (default protocol.t_w)
    modulation_time = 0.25               # s (default protocol.modulation_time)
    threshold_ramp_rate = 1000.0         # Pa/s, the threshold ramp
    threshold_sigma_max = 40.0           # Pa, ceiling of that ramp (default 10 max sigma0)
    threshold_strain = 0.01              # yield criterion on gamma
    fit_skip = 0.01                      # s after the load left out of the fluidity fit (default t_w / 4)
    fit_samples = 0                      # thin each fitted record to at most this many samples (0: all)
    fit_evaluations = 400                # evaluation budget of each start of the fit
    fit_target = "samples"               # what the fit compares: every sample, or "period_mean" (bin means)
    events_threshold = "hold"            # D2min event threshold: "hold", or d^2 (only with sampling.dump_interval > 0)
    events_tail = 1e-3                   # with "hold": the share of the hold's D2min values above the threshold
    events_lag = 2                       # D2min window, dump frames

Replicas and relative stresses (the verdict, :mod:`vane_dem.study.judging.verdict`)::

    replicas = 4                 # independent packings, seeds derived from the scene's seed
    sigma0_fraction = [0.4, 0.6] # sigma0 / sigma_Y of each replica's own packing (instead of sigma0)
    delta_fraction = true        # the points give delta / sigma0 instead of delta in Pa
    target_ci = 0.3              # a point's drift known to +-30 %: the report says how many replicas
                                 # would give each drifting point that
    run_target_ci = 0.5          # a drifting run's excess drift known to +-50 % (default: target_ci)
    exponent_tolerance = 0.3     # an exponent agrees within +-0.3 of the letter's value
    ratio_tolerance = 2.0        # a ratio agrees within a factor 2 of 1
    max_periods = 32             # lengthen undecided runs, a segment at a time, up to 32 periods
    segment_periods = 8          # a segment is 8 periods at every frequency (instead of modulation_time)
    decide_every = 1             # judge each modulated run every whole period and end it once decided
    sigma_D_probes = 4           # measure each replica's flow threshold sigma_D by 4 bisection holds
    sigma_D_bracket = [0.25, 4.0] # ... between these fractions of its own sigma_Y (halved in log stress)
    sigma_D_flow_strain = 2.0    # a probe past this strain has flowed (its run stops there)
    rest_strain = 2e-7           # a hold (or probe) ends once its strain stays within 2e-7 ...
    rest_window = 0.2            # ... over 0.2 s (s), after the modulation starts: its packing is at rest
    probe_rest_strain = 1e-7     # a probe's own rest rule (default: rest_strain, rest_window): its fate is
    probe_rest_window = 0.1      # all it is asked for, so a shorter window at the same rate bound will do
    fork = true                  # modulated runs start from their hold's state at the modulation's start

The dynamical threshold, from flow (:mod:`vane_dem.measure.arrest`)::

    arrest_probes = 4            # each replica's sigma_D_arrest by 4 bisection drops from a flowing state
    arrest_flow_load = 1.25      # the flow's load, x the lowest from-rest probe that flowed
    arrest_flow_times = [0.05, 0.2]  # s of flow before the drop: one bisection per flow history (the first
                                 # is sigma_D_arrest, the others check that it does not hang on the history)
    arrest_bracket = 0.25        # the lowest drop, x the flow load
    arrest_hold = 0.3            # s after the drop, at most (a probe ends at rest before)
    arrest_flow_strain = 5.0     # a probe past this strain since the drop flowed
    arrest_rest_strain = 1e-4    # a drop has stopped once its strain stays within 1e-4 over probe_rest_window
    sigma0_reference = "sigma_D" # sigma0_fraction x each replica's sigma_D_arrest (default "sigma_Y")

The drift's time course (with ``sigma0_reference = "sigma_D"``)::

    full_length_point = [0.12, 40.0]  # this point runs, on the first replicas, without early stop ...
    full_length_replicas = 4          # ... on replicas 0-3 ...
    full_length_tobs = 3.0            # ... for >= 3 T_obs = 3 sigma_D / delta periods (whole segments)

With ``sigma_D_probes`` > 0 each replica's flow threshold (the model's
sigma_D, the load above which a constant stress flows) is measured on its
own packing, without a fit (:mod:`vane_dem.measure.flow_threshold`): holds
as long as the study's creep holds, at loads bisecting ``sigma_D_bracket``
x sigma_Y (the study's own holds count where they fall inside), each of
which either arrests (its strain rate decays) or flows (it does not, or the
strain passes ``sigma_D_flow_strain``).  The fit-free prediction eta_pred = G / f* then takes
it, with the replica's lock-in G and each run's recorded RMS stress rate.

With ``sigma0_fraction`` the threshold ramp runs first on every replica,
and each replica's holds and modulated runs are planned from its own
sigma_Y; ``threshold_sigma_max`` must then be given.

With ``max_periods`` > 0 the run length is set by the state, not fixed:
every modulated run first lasts one segment; a run whose state is still
undecided is extended by one more segment from its final checkpoint, as
long as it then holds at most ``max_periods`` periods, and its replica's
hold at the same sigma0 is extended alike (:mod:`vane_dem.study.running.lengths`).

A segment is ``segment_periods`` periods of the run's own frequency when
that is given (> 0), else ``modulation_time`` seconds at every frequency;
``segment_periods`` wins when both are given (``modulation_time`` then sets
no run's length).  In seconds, a segment of the fastest point already
holds the most periods, so that point is the first to reach the cap; in
periods every frequency starts alike and can be lengthened up to
``max_periods``.  The holds first last the longest first segment of the
points (:meth:`StudySpec.first_hold`).

With ``decide_every`` = k > 0 a modulated run is judged while it runs,
every k whole periods of its modulation, by the same rule the study judges
it with afterwards (:mod:`vane_dem.study.running.early_stop`), and it ends as soon
as it is decided (arrested, drifting to ``target_ci``, or flowing) instead
of at the end of its segment.  Its replica's hold at the same sigma0 then
runs a wave before it, so that the run is compared with the hold over its
own window; past the hold's end a run is not judged until its segment
ends (it is never decided against a shorter hold) -- unless the hold ended
at rest.

With ``rest_strain`` > 0 a hold (and a probe) ends once its packing is at
rest: its strain stayed within ``rest_strain`` over the last
``rest_window`` seconds, counted from the modulation's start at the
earliest (:mod:`vane_dem.study.running.rest`).  A hold at rest is not lengthened;
a run longer than it is judged against its strain carried on, with the
floor's interval widened to ``rest_strain / rest_window`` (1/s), and its
point says so.  A probe is asked only whether it flows, not for a floor:
``probe_rest_strain`` and ``probe_rest_window`` give it its own, shorter
window where set (``analysis/hold_rest/``).

With ``fork`` (and a runner that can, as the LAMMPS one does) each hold
keeps its state at the modulation's start, and the level's modulated runs
start from it instead of loading and holding the packing again
(:mod:`vane_dem.dem.fork`): the same physics to round-off, without the
shared ``t_w`` simulated once per run.
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, replace
from typing import Any, Mapping

from ... import scene as scene_mod
from ...errors import InputError, require_int, require_positive
from .options import SIGMA_D, SIGMA_Y, verdict_options

#: the fields a ``[study]`` table may hold
STUDY_KEYS = ("sigma0", "points", "t_w", "modulation_time", "threshold_ramp_rate", "threshold_sigma_max",
              "threshold_strain", "fit_skip", "fit_samples", "fit_evaluations", "fit_target", "events_threshold", "events_tail", "events_lag", "replicas",
              "sigma0_fraction",
              "delta_fraction", "target_ci", "run_target_ci", "exponent_tolerance", "ratio_tolerance", "max_periods",
              "segment_periods", "sigma_D_probes", "sigma_D_bracket", "sigma_D_flow_strain", "decide_every",
              "rest_strain", "rest_window", "probe_rest_strain", "probe_rest_window", "fork",
              "arrest_probes", "arrest_flow_load", "arrest_flow_times", "arrest_bracket", "arrest_hold",
              "arrest_flow_strain", "arrest_rest_strain", "sigma0_reference", "full_length_point", "full_length_replicas",
              "full_length_tobs")
#: what the fluidity fit compares: every sample, or the mean strain per modulation period (and per log bin of a hold)
SAMPLES, PERIOD_MEAN = "samples", "period_mean"
FIT_TARGETS = (SAMPLES, PERIOD_MEAN)
#: ``events_threshold`` taken from each level's unmodulated hold
HOLD = "hold"


@dataclass(frozen=True)
class StudySpec:
    """A validated ``[study]`` table.

    Attributes
    ----------
    sigma0 : tuple of float
        Mean stresses of the creep holds and modulated runs, Pa.
    points : tuple of (float, float)
        Modulation points (delta in Pa, frequency in Hz), run at every sigma0.
    t_w : float
        Hold before the modulation starts, s.
    modulation_time : float
        Length of the modulation (one segment), s, at every frequency;
        unused where :attr:`segment_periods` is given.
    threshold_ramp_rate : float
        Stress rate of the threshold ramp, Pa/s.
    threshold_sigma_max : float
        Ceiling of that ramp, Pa.
    threshold_strain : float
        Yield criterion on gamma (dimensionless).
    fit_skip : float
        Time after the load left out of the fluidity fit, s.
    fit_samples : int
        Thin each fitted record to at most this many samples (0: every
        sample; the driving stress keeps its resolution).
    fit_evaluations : int
        Evaluation budget of each start of the fit (a start that runs out
        is reported as not converged).
    fit_target : str
        What the fluidity fit compares, model against record: ``"samples"``
        (every sample of the fit window) or ``"period_mean"`` (the mean
        strain of each modulation period, and of log-spaced bins of each
        hold: the secular drift and the creep the model claims to describe,
        not the within-period response; :func:`vane_dem.study.per_replica.analyse.fit_bins`).
    events_threshold : float or str
        D2min event threshold: in squared grain diameters, or ``"hold"``
        (the default): per sigma0, the value that the level's unmodulated
        hold exceeds in a share :attr:`events_tail` of its grains' windows
        after the load (:func:`vane_dem.measure.rearrangements.reference_threshold`).
        A fixed 0.05 d^2 (Amon et al.'s) finds nothing in cells a few grains wide.
    events_tail : float
        That share, 0 < p < 1 (default 1e-3).
    events_lag : int
        D2min window, dump frames.
    replicas : int
        Independent packings (replica 0 is the scene's own seed).
    sigma0_fraction : tuple of float or None
        sigma0 / sigma_Y levels, each replica at its own sigma_Y; :attr:`sigma0`
        is then empty until :func:`resolve` fills it for one replica.
    delta_fraction : bool
        The points' first number is delta / sigma0, not delta in Pa.
    target_ci : float
        Relative half-width of a point's drift over its replicas: a point is
        decided when its geometric mean is known to it, and the report
        estimates the replicas each drifting point's strain per cycle needs
        for it (a plan, not a stop rule).
    run_target_ci : float or None
        Relative half-width a drifting run's excess drift (within the run)
        must reach for the run to be decided; None (the default):
        :attr:`target_ci`.  The point's interval comes from the scatter of
        its replicas, so a run need only be known well below that scatter
        (:attr:`run_target`; ``analysis/decide_replay/``).
    exponent_tolerance, ratio_tolerance : float
        How close an exponent (absolute) or a ratio (factor) must be to the
        letter's value for the verdict ``agrees``.
    max_periods : float
        Cap on the periods of a lengthened run (0: every run lasts one
        segment, nothing is extended).
    segment_periods : float
        A segment (a run's first length and each lengthening) in periods of
        the run's own frequency; 0 (the default): :attr:`modulation_time`
        seconds instead.  It wins over :attr:`modulation_time`.
    sigma_D_probes : int
        Bisection holds measuring each replica's flow threshold (0: none).
    sigma_D_bracket : tuple of float
        The bisection's starting bracket, fractions of the replica's sigma_Y.
    sigma_D_flow_strain : float
        A probe whose strain passes it has flowed (its run stops there).
    decide_every : int
        Judge each modulated run every ``decide_every`` whole periods while it
        runs and end it once decided (0, the default: a run lasts its whole
        segment and is judged after it).
    rest_strain : float
        A hold (or probe) ends once its strain has stayed within this range
        over the last :attr:`rest_window` (0, the default: holds run their
        whole length).
    rest_window : float
        That window, s (used only with :attr:`rest_strain` > 0).
    probe_rest_strain, probe_rest_window : float or None
        The rule of the flow-threshold probes, a strain and a window (s),
        where it differs from the holds' (None, the default: the holds').
    fork : bool
        Modulated runs start from their hold's state at the modulation's
        start (:mod:`vane_dem.dem.fork`; default false: each from t = 0).
    arrest_probes : int
        Bisection drops measuring each replica's dynamical threshold
        sigma_D_arrest from a flowing state (0: none; needs
        :attr:`sigma_D_probes`, whose lowest flowing load sets the flow's).
    arrest_flow_load : float
        The flow's load, a factor (> 1) on the lowest from-rest probe that flowed.
    arrest_flow_times : tuple of float
        How long the packing flows before the load drops, s: one flow
        history each; the first gives sigma_D_arrest.
    arrest_bracket : float
        The lowest load a drop may reach, a fraction of the flow load.
    arrest_hold : float
        How long a drop probe holds its load at most, s.
    arrest_flow_strain : float
        A drop probe whose strain since the drop passes it has flowed.
    arrest_rest_strain : float
        A drop probe ends at rest once its strain stays within this over the
        probes' rest window (a packing stopped after a flow of several strain
        units still settles by ~1e-5 a tenth of a second: far from a flow of
        1-100 1/s, but above a hold's rest criterion).
    sigma0_reference : str
        What :attr:`sigma0_fraction` is a fraction of: ``"sigma_Y"`` (each
        replica's ramp threshold, the default) or ``"sigma_D"`` (its
        sigma_D_arrest, measured first).
    full_length_point : tuple of float or None
        A point (as in :attr:`points`) whose runs on the first
        :attr:`full_length_replicas` replicas are not stopped once decided
        and last :attr:`full_length_tobs` T_obs: the drift's time course
        past the theory's settling time (None, the default: none).
    full_length_replicas : int
        How many replicas run it so.
    full_length_tobs : float
        Its length in T_obs = sigma_D / delta periods (rounded up to whole segments).
    """

    sigma0: tuple[float, ...]
    points: tuple[tuple[float, float], ...]
    t_w: float
    modulation_time: float
    threshold_ramp_rate: float
    threshold_sigma_max: float
    threshold_strain: float
    fit_skip: float = 0.0
    events_threshold: float | str = HOLD
    events_lag: int = 2
    replicas: int = 1
    sigma0_fraction: tuple[float, ...] | None = None
    delta_fraction: bool = False
    target_ci: float = 0.3
    run_target_ci: float | None = None
    exponent_tolerance: float = 0.3
    ratio_tolerance: float = 2.0
    max_periods: float = 0.0
    fit_samples: int = 0
    fit_evaluations: int = 400
    fit_target: str = "samples"
    events_tail: float = 1e-3
    sigma_D_probes: int = 0
    sigma_D_bracket: tuple[float, float] = (0.25, 4.0)
    sigma_D_flow_strain: float = 2.0
    segment_periods: float = 0.0
    decide_every: int = 0
    rest_strain: float = 0.0
    rest_window: float = 0.0
    probe_rest_strain: float | None = None
    probe_rest_window: float | None = None
    fork: bool = False
    arrest_probes: int = 0
    arrest_flow_load: float = 1.25
    arrest_flow_times: tuple[float, ...] = (0.05,)
    arrest_bracket: float = 0.25
    arrest_hold: float = 0.3
    arrest_flow_strain: float = 5.0
    arrest_rest_strain: float = 1e-4
    sigma0_reference: str = SIGMA_Y
    full_length_point: tuple[float, float] | None = None
    full_length_replicas: int = 0
    full_length_tobs: float = 3.0

    def full_periods(self, level: float, delta_key: float) -> float:
        """The periods a full-length run at ``level`` (sigma0 / sigma_D) lasts: >= full_length_tobs T_obs, whole segments.

        T_obs = sigma_D / delta = 1 / (level x delta_key) periods at levels
        of sigma_D and delta given as a fraction of sigma0.
        """
        need = self.full_length_tobs / (level * delta_key)
        seg = self.segment_periods or 1.0
        return seg * math.ceil(need / seg - 1e-9)

    @property
    def rests(self) -> bool:
        """Holds and probes end once at rest (:attr:`rest_strain` > 0, :mod:`vane_dem.study.running.rest`)."""
        return self.rest_strain > 0

    @property
    def rest_bound(self) -> float:
        """The resolution of "at rest" as a strain rate, 1/s: ``rest_strain / rest_window`` (0 without the rule)."""
        return self.rest_strain / self.rest_window if self.rests else 0.0

    def rest_rule(self, probe: bool) -> tuple[float, float]:
        """The at-rest strain and window (s) of a probe (``probe``) or a hold."""
        if probe and self.probe_rest_strain is not None:
            return self.probe_rest_strain, self.probe_rest_window
        return self.rest_strain, self.rest_window

    @property
    def segmented(self) -> bool:
        """Undecided runs are lengthened, a segment (:meth:`segment`) at a time, up to :attr:`max_periods`."""
        return self.max_periods > 0

    def segment(self, freq: float) -> float:
        """One segment of a run modulated at ``freq`` (Hz), s: its first length and each lengthening."""
        return self.segment_periods / freq if self.segment_periods > 0 else self.modulation_time

    def first_hold(self) -> float:
        """How long the holds (and probes) first hold past ``t_w``, s: the longest first segment of the points."""
        return max(self.segment(f) for _, f in self.points)

    @property
    def run_target(self) -> float:
        """Relative half-width that decides a drifting run: :attr:`run_target_ci`, else :attr:`target_ci`."""
        return self.target_ci if self.run_target_ci is None else self.run_target_ci

    @property
    def stops_early(self) -> bool:
        """Modulated runs are judged while they run and end once decided (:attr:`decide_every` > 0)."""
        return self.decide_every > 0

    @property
    def relative(self) -> bool:
        """sigma0 is set per replica from its own threshold (:attr:`sigma0_reference`)."""
        return self.sigma0_fraction is not None

    @property
    def by_sigma_D(self) -> bool:
        """sigma0 is set per replica from its own sigma_D_arrest (measured before any hold)."""
        return self.relative and self.sigma0_reference == SIGMA_D

    def levels(self) -> tuple[float, ...]:
        """The sigma0 levels as the study names them: fractions of sigma_Y, or Pa."""
        return self.sigma0_fraction if self.relative else self.sigma0

    def as_dict(self) -> dict:
        """The table as plain JSON data (lists, not tuples)."""
        d = asdict(self)
        d["sigma0"] = list(self.sigma0)
        d["points"] = [list(p) for p in self.points]
        d["sigma0_fraction"] = None if self.sigma0_fraction is None else list(self.sigma0_fraction)
        d["sigma_D_bracket"] = list(self.sigma_D_bracket)
        d["arrest_flow_times"] = list(self.arrest_flow_times)
        d["full_length_point"] = None if self.full_length_point is None else list(self.full_length_point)
        return d


def resolve(spec: StudySpec, sigma_Y: float) -> StudySpec:
    """The spec of one replica whose threshold is ``sigma_Y`` (Pa): absolute sigma0 levels.

    ``sigma_Y`` is the threshold :attr:`StudySpec.sigma0_reference` names:
    the ramp's, or the replica's sigma_D_arrest.

    Raises
    ------
    InputError
        When a point's delta (in Pa) is not below that replica's smallest sigma0.
    """
    if not spec.relative:
        return spec
    sigma0 = tuple(f * sigma_Y for f in spec.sigma0_fraction)
    if not spec.delta_fraction:
        for d, f in spec.points:
            if d >= min(sigma0):
                raise InputError("study.points", [d, f], f"delta = {d:g} Pa is not below this replica's smallest "
                                                         f"sigma0 = {min(sigma0):.4g} Pa (sigma_Y = {sigma_Y:.4g} Pa); "
                                                         f"give delta as a fraction (delta_fraction = true)")
    return replace(spec, sigma0=sigma0)


def _sigma0(raw: Mapping[str, Any]) -> tuple[float, ...]:
    s0 = raw.get("sigma0")
    if not isinstance(s0, list) or not s0:
        raise InputError("study.sigma0", s0, "must be a non-empty list of mean stresses in Pa")
    sigma0 = tuple(require_positive(f"study.sigma0[{i}]", v) for i, v in enumerate(s0))
    if len(set(sigma0)) != len(sigma0):
        raise InputError("study.sigma0", s0, "must not repeat a value")
    return sigma0


def _points(raw: Mapping[str, Any]) -> tuple[tuple[float, float], ...]:
    pts = raw.get("points")
    if not isinstance(pts, list) or not pts or not all(isinstance(p, list) and len(p) == 2 for p in pts):
        raise InputError("study.points", pts, "must be a non-empty list of [delta (Pa), frequency (Hz)] pairs")
    points = tuple((require_positive(f"study.points[{i}][0]", p[0]), require_positive(f"study.points[{i}][1]", p[1]))
                   for i, p in enumerate(pts))
    if len(set(points)) != len(points):
        raise InputError("study.points", pts, "must not repeat a point")
    return points


def _check_points(sc: scene_mod.Scene, sigma0: tuple[float, ...], points, tm: float, delta_fraction: bool,
                  segment_periods: float = 0.0) -> None:
    """Refuse a point the drift estimate or the sampling cannot resolve, or whose delta reaches sigma0."""
    if 0 < segment_periods < 8:
        raise InputError("study.segment_periods", segment_periods, "the drift estimate needs >= 8 whole periods "
                                                                   "a segment (0: modulation_time instead)")
    for d, f in points:
        if delta_fraction:
            if d >= 1:
                raise InputError("study.points", [d, f], "delta / sigma0 must be < 1 (delta_fraction = true)")
        elif sigma0 and d >= min(sigma0):
            raise InputError("study.points", [d, f], f"delta must stay below every sigma0 (min {min(sigma0):g} Pa)")
        if not segment_periods and tm * f < 8:
            raise InputError("study.modulation_time", tm, f"holds {tm * f:.3g} periods at {f:g} Hz; the drift estimate "
                                                          f"needs >= 8 whole periods (lengthen it or raise the frequency)")
        if 1.0 / f < 4 * sc.sampling.interval:
            raise InputError("study.points", [d, f], f"period {1 / f:.3g} s is under 4 samples of sampling.interval = "
                                                     f"{sc.sampling.interval:g} s; shorten the interval")


def _levels(raw: Mapping[str, Any]) -> tuple[tuple[float, ...], tuple[float, ...] | None]:
    """(sigma0 in Pa, or empty; sigma0 / sigma_Y fractions, or None): exactly one of the two is given."""
    if ("sigma0" in raw) == ("sigma0_fraction" in raw):
        raise InputError("study.sigma0", raw.get("sigma0", raw.get("sigma0_fraction")),
                         "give either sigma0 (Pa) or sigma0_fraction (of each replica's sigma_Y), not both or neither")
    if "sigma0" in raw:
        return _sigma0(raw), None
    fr = raw["sigma0_fraction"]
    if not isinstance(fr, list) or not fr:
        raise InputError("study.sigma0_fraction", fr, "must be a non-empty list of sigma0 / sigma_Y in (0, 1)")
    fracs = tuple(require_positive(f"study.sigma0_fraction[{i}]", v) for i, v in enumerate(fr))
    if len(set(fracs)) != len(fracs) or max(fracs) >= 1:
        raise InputError("study.sigma0_fraction", fr, "must hold distinct values in (0, 1): below each packing's threshold")
    return (), fracs


def build_spec(raw: Mapping[str, Any] | None, sc: scene_mod.Scene) -> StudySpec:
    """Validate a raw ``[study]`` table against its scene.

    Parameters
    ----------
    raw : mapping or None
        The table as parsed from TOML (None: the scene has none).
    sc : Scene
        Supplies the defaults (``protocol.t_w``, ``protocol.modulation_time``)
        and the sampling interval the points must resolve.

    Raises
    ------
    InputError
        Naming the field, the value and what is allowed.
    """
    if raw is None:
        raise InputError("study", None, "the scene has no [study] table (sigma0 = [...], points = [[delta, freq], ...])")
    if not isinstance(raw, Mapping):
        raise InputError("study", raw, "must be a table")
    for k in raw:
        if k not in STUDY_KEYS:
            raise InputError(f"study.{k}", raw[k], f"unknown field of [study]; known: {', '.join(STUDY_KEYS)}")
    sigma0, fractions = _levels(raw)
    opts = verdict_options(raw)
    points = _points(raw)
    t_w = require_positive("study.t_w", raw.get("t_w", sc.protocol.t_w), allow_zero=True)
    tm = require_positive("study.modulation_time", raw.get("modulation_time", sc.protocol.modulation_time))
    rr = require_positive("study.threshold_ramp_rate", raw.get("threshold_ramp_rate", 1000.0))
    if fractions is not None and "threshold_sigma_max" not in raw:
        raise InputError("study.threshold_sigma_max", None, "is required with sigma0_fraction (the ramp's ceiling, "
                                                            "Pa, above every replica's sigma_Y)")
    smax = require_positive("study.threshold_sigma_max", raw.get("threshold_sigma_max", 10.0 * max(sigma0 or (1.0,))))
    strain = require_positive("study.threshold_strain", raw.get("threshold_strain", 0.01))
    skip = require_positive("study.fit_skip", raw.get("fit_skip", 0.25 * t_w), allow_zero=True)
    nseg = opts["segment_periods"]
    # the shortest first segment: the fastest point's, when segments are in periods
    first = nseg / max(f for _, f in points) if nseg else tm
    seg_name = "segment_periods / (highest frequency)" if nseg else "modulation_time"
    if skip >= t_w + 0.5 * first:
        raise InputError("study.fit_skip", skip, f"must be shorter than t_w + {seg_name} / 2 = {t_w + 0.5 * first:g} s "
                                                 "(the fit needs the modulated part of the records)")
    _check_points(sc, sigma0, points, tm, opts["delta_fraction"], nseg)
    start = nseg if nseg else min(tm * f for _, f in points)
    if opts["max_periods"] and opts["max_periods"] < start:
        how = "segment_periods" if nseg else "modulation_time x frequency"
        raise InputError("study.max_periods", opts["max_periods"], f"is below the periods every run starts with "
                                                                   f"({how} >= {start:g}); "
                                                                   f"0 switches lengthening off")
    if sigma0 and smax <= max(sigma0):
        raise InputError("study.threshold_sigma_max", smax, f"must exceed the largest sigma0 = {max(sigma0):g} Pa")
    for key in ("rest_window", "probe_rest_window"):
        if 0 < (opts[key] or 0.0) < 4 * sc.sampling.interval:
            raise InputError(f"study.{key}", opts[key], f"must hold at least 4 samples "
                                                        f"(>= {4 * sc.sampling.interval:g} s)")
    opts["fit_samples"] = require_int("study.fit_samples", raw.get("fit_samples", 0), lo=0)
    if 0 < opts["fit_samples"] < 16:
        raise InputError("study.fit_samples", opts["fit_samples"], "must be 0 (every sample) or >= 16")
    opts["fit_evaluations"] = require_int("study.fit_evaluations", raw.get("fit_evaluations", 400), lo=10)
    opts["fit_target"] = raw.get("fit_target", SAMPLES)
    if opts["fit_target"] not in FIT_TARGETS:
        raise InputError("study.fit_target", opts["fit_target"], f"one of {', '.join(map(repr, FIT_TARGETS))}")
    ev_thr = raw.get("events_threshold", HOLD)
    if ev_thr != HOLD:
        if isinstance(ev_thr, str):
            raise InputError("study.events_threshold", ev_thr, f"{HOLD!r} (the hold's tail) or a threshold in d^2")
        ev_thr = require_positive("study.events_threshold", ev_thr)
    ev_lag = require_int("study.events_lag", raw.get("events_lag", 2), lo=1)
    opts["events_tail"] = require_positive("study.events_tail", raw.get("events_tail", 1e-3))
    if opts["events_tail"] >= 1.0:
        raise InputError("study.events_tail", opts["events_tail"], "a share strictly between 0 and 1")
    return StudySpec(sigma0, points, t_w, tm, rr, smax, strain, skip, ev_thr, ev_lag, sigma0_fraction=fractions, **opts)


def load_study(name_or_path: str | os.PathLike,
               overrides: Mapping[str, Any] | None = None) -> tuple[scene_mod.Scene, StudySpec]:
    """Load a scene with its ``[study]`` table.

    Parameters
    ----------
    name_or_path : str or path
        A bundled scene name (``demo``, ``tiny``, ...) or a TOML file.
    overrides : mapping, optional
        ``section.field`` keys as :func:`vane_dem.scene.load_scene` takes them,
        and ``study.<field>`` keys for the study table.

    Returns
    -------
    (Scene, StudySpec)
    """
    raw, src = scene_mod.read_raw(name_or_path, overrides)
    study_raw = raw.pop("study", None)
    sc = scene_mod.build_scene(raw, name=src.name, origin=src.origin, source=src.text)
    return sc, build_spec(study_raw, sc)
