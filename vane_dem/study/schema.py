"""The study's result tree: one set of frozen, typed classes that ``summary.json`` serialises.

Every ``summary.json`` the code writes -- the study's own at the top of its
folder (:class:`StudySummary`, ``kind = "study"``) and each replica's in
``replicas/rNN/`` (:class:`ReplicaSummary`, ``kind = "replica"``) -- is one of
these trees, validated when it is built and written by
:meth:`ResultNode.as_json`; :func:`read_study` validates a file back into
the same classes, and :func:`json_schema` is their JSON Schema (shipped as
``summary.schema.json`` beside this module).  There is no second, mirrored
reader.

Conventions, the same in every node:

* SI units, named next to the numbers (``units`` fields);
* JSON never holds NaN: an undetermined number is ``null``, and where the
  study knows why, a ``reason`` (or ``<key>_reason``) sits next to it;
* a key that a writer leaves out is absent from the file, not ``null``
  (the field is unset, and :meth:`ResultNode.as_json` keeps it out), so an
  optional key's presence means what it meant in layout 1.x.

Why pydantic: it builds, validates, serialises and describes (JSON Schema)
one dataclass-like tree, so the writer, the reader and the published schema
cannot drift apart; hand-written ``to_dict``/``from_dict`` pairs did.

Layouts: ``vane_dem_study_summary`` 2.0 for both kinds.  Files of layout 1.x
(1.0 for a replica or a one-packing study, 1.1-1.3 for a study over
replicas) hold a subset of these keys and read into the same classes; their
kind is told by the key ``replica_list``.
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import (AfterValidator, BaseModel, ConfigDict, Discriminator, Field, PrivateAttr, Tag, TypeAdapter,
                      ValidationError, model_validator)

from ..errors import InputError, NewerLayoutError

LAYOUT = "vane_dem_study_summary"
#: the layout version every summary.json written now carries
LAYOUT_VERSION = "2.0"
#: the major versions :func:`read_study` reads (2 now, 1 for the kept studies of earlier versions)
READABLE_MAJORS = ("1", "2")
#: the largest summary.json :func:`read_study` reads, bytes (the letter's is ~0.3 MB)
MAX_SUMMARY_BYTES = 64 * 1024 * 1024
#: the deepest nesting of JSON containers :func:`read_study` reads (a summary nests ~8 deep)
MAX_SUMMARY_DEPTH = 64


def _ordered(pair: tuple) -> tuple:
    lo, hi = pair
    if lo is not None and hi is not None and lo > hi:
        raise ValueError(f"an interval's ends are reversed ({lo} > {hi})")
    return pair


Num = float | None
#: an interval (lo, hi), either end null where undetermined, never reversed
Pair = Annotated[tuple[Num, Num], AfterValidator(_ordered)]
#: a fraction (a confidence level, a share of replicas), in [0, 1]
Fraction = Annotated[float, Field(ge=0, le=1)] | None
#: a stress, a modulus or a frequency: > 0 where known
Positive = Annotated[float, Field(gt=0)] | None
#: a count of replicas, runs or points
Count = Annotated[int, Field(ge=0)]
#: a layout version, ``<major>.<minor>``
Version = Annotated[str, Field(pattern=r"^[0-9]+\.[0-9]+$")]
#: what a claim of the letter came to (:mod:`vane_dem.measure.replicas`)
ClaimStatus = Literal["agrees", "disagrees", "unresolved"]
#: a run's state against its hold (:data:`vane_dem.measure.replicas.STATES`)
RunStateName = Literal["arrested", "drifting", "flowing", "undecided"]


class ResultNode(BaseModel):
    """A node of the result tree: frozen, no key outside its fields."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    def as_json(self) -> dict[str, Any]:
        """The node as JSON data (what summary.json holds): unset keys left out, tuples as lists."""
        return self.model_dump(mode="json", exclude_unset=True)


# --------------------------------------------------------------------------
# shared leaves


class Quantity(ResultNode):
    """A number of one packing with its standard error and units, or why it is undetermined.

    ``value`` and ``stderr`` are in ``units`` (SI; ``"1"`` dimensionless).
    """

    value: Num
    stderr: Num = None
    units: str = ""
    reason: str | None = None
    method: str | None = None

    @property
    def known(self) -> bool:
        """True when the value was determined."""
        return self.value is not None

    def __str__(self) -> str:
        if self.value is None:
            return f"undetermined ({self.reason})" if self.reason else "undetermined"
        err = "" if self.stderr is None else f" +- {self.stderr:.3g}"
        units = "" if self.units in ("", "1") else f" {self.units}"
        return f"{self.value:.6g}{err}{units}"


class Interval(ResultNode):
    """A value over independent packings: the estimate and its ``level`` interval from their scatter.

    ``value`` and ``ci`` in ``units``; ``reason`` where it is undetermined.
    """

    value: Num
    ci: Pair
    level: Fraction
    n_replicas: Count
    units: str
    method: str | None = None
    reason: str | None = None

    def __str__(self) -> str:
        if self.value is None:
            return f"undetermined ({self.reason})" if self.reason else "undetermined"
        lo, hi = ("-" if x is None else f"{x:.3g}" for x in self.ci)
        units = "" if self.units in ("", "1") else f" {self.units}"
        return f"{self.value:.4g} [{lo}, {hi}]{units}"


class RunsInterval(ResultNode):
    """A value of one packing over its runs (the in-phase and lock-in moduli, Pa): estimate and interval."""

    value: Num
    ci: Pair
    level: Fraction
    n_runs: Count
    units: str
    method: str | None = None


class RunOutcome(ResultNode):
    """What happened to one run: reused from an earlier invocation, ok, its wall time (s), its error."""

    reused: bool
    ok: bool
    wall_s: Num
    error: str | None


class Timing(ResultNode):
    """Wall times of the study's invocation (s) and, at the top of a study, what its records cost (core-s).

    ``runs_wall_s``: wall time until the analysis started; at the top also
    ``wall_s`` (the invocation until its top-level products),
    ``analysis_wall_s`` (the replicas' analyses and products),
    ``runs_core_s`` (every record's own wall time x its cores, reused records
    included; null when a record has none), ``packings_core_s`` (the
    replicas' packings' preparation) and ``workers`` (local worker
    processes; null on a Dask cluster).
    """

    runs_wall_s: Num
    wall_s: Num = None
    analysis_wall_s: Num = None
    runs_core_s: Num = None
    packings_core_s: Num = None
    workers: int | None = None


class VerdictClaim(ResultNode):
    """One claim of the letter tested over replicas: estimate, interval, what the letter expects, the status.

    ``status`` is ``agrees``, ``disagrees`` or ``unresolved``; ``why`` says how
    it was decided.
    """

    estimate: Num
    ci: Pair
    expected: Num
    status: ClaimStatus
    n_runs: Count
    why: str


# --------------------------------------------------------------------------
# one packing (a replica)


class CreepRate(ResultNode):
    """The unmodulated hold's own strain rate at a point's time (1/s) and its interval.

    ``held_to`` (s): where the hold ended at rest before the run's window
    did, the time its record ends (its strain carried on beyond, the
    interval widened to the rest criterion's resolution); null where the
    hold covered the window.
    """

    gamma_dot: Num
    ci: list[Num]
    held_to: Num = None


class ReplicaPoint(ResultNode):
    """One modulated run of one packing: what the DEM measured and what the fitted model predicts.

    Stresses in Pa, frequencies in Hz, rates in 1/s, viscosities in Pa s (as
    ``units`` says).  Keys that a run's state does not give are absent:
    ``eta_dem_stderr``/``eta_dem_ci`` for a resolved drift,
    ``eta_dem_lower_bound``/``eta_dem_reason`` otherwise, ``reason`` for an
    incomplete run.
    """

    name: str
    sigma0: Num
    delta: Num
    freq: Num
    waveform: str
    R_sigma: Num
    status: str
    sigma_dot_rms: Num = None
    delta_recorded: Num = None
    gamma_dot_inf: Num = None
    gamma_dot_inf_stderr: Num = None
    gamma_dot_inf_ci: list[Num] | None = None
    resolved: bool | None = None
    linear: bool | None = None
    resolution: Num = None
    eta_dem: Num = None
    eta_dem_stderr: Num = None
    eta_dem_ci: list[Num] | None = None
    eta_dem_lower_bound: Num = None
    eta_dem_reason: str | None = None
    eta_pred: Num = None
    eta_pred_stderr: Num = None
    eta_pred_reason: str | None = None
    gamma_dot_inf_pred: Num = None
    regime_pred: str | None = None
    ratio: Num = None
    ratio_stderr: Num = None
    ratio_reason: str | None = None
    eta_star: Num = None
    eta_pred_free: Num = None
    ratio_free: Num = None
    #: without a fit: G / f* from the packing's lock-in modulus and measured sigma_D, Pa s
    eta_pred_measured: Num = None
    ratio_measured: Num = None
    #: the strain per cycle over delta / G, and the letter's value of it
    elastic_drift: Num = None
    elastic_drift_letter: Num = None
    #: s / sqrt(1 - s^2), s = sigma0 / sigma_D measured
    s_factor: Num = None
    fit_free_reason: str | None = None
    creep_baseline: CreepRate | None = None
    note: str | None = None
    reason: str | None = None
    #: the drift estimate's own record (:meth:`vane_dem.measure.creep.DriftEstimate.as_dict`)
    drift: dict[str, Any] | None = None
    units: dict[str, str] = {}

    @property
    def complete(self) -> bool:
        """True when the run's record was complete and its drift measured."""
        return self.status == "complete"


class ThresholdProbe(ResultNode):
    """One constant load (Pa) held to measure the flow threshold, and whether it ``flows`` or ``arrests``."""

    sigma: Annotated[float, Field(gt=0)]
    state: Literal["flows", "arrests", "undecided"]


class MeasuredThreshold(ResultNode):
    """A packing's flow threshold (the model's sigma_D) measured by bisection on holds, no fit (Pa).

    ``value`` is the midpoint of ``ci``, the highest load that arrested and
    the lowest that flowed; ``reason`` where either was never reached.
    """

    value: Num
    ci: Pair
    units: str
    method: str
    probes: list[ThresholdProbe]
    reason: str | None


class CreepHold(ResultNode):
    """One unmodulated hold: its logarithmic creep (``log_creep``) and strains at its end and at modulation start."""

    name: str
    sigma0: Num
    #: :meth:`vane_dem.measure.creep.LogCreep.as_dict`
    log_creep: dict[str, Any]
    gamma_end: Num
    gamma_at_modulation_start: Num


class Fig3Line(ResultNode):
    """gamma_dot_inf against R_sigma at one sigma0 (Pa): slope (1/Pa), intercept (1/s), their errors."""

    sigma0: Num
    slope: Num
    slope_stderr: Num
    intercept: Num
    intercept_stderr: Num
    units: dict[str, str]


class FreeFit(ResultNode):
    """The free fit of the fluidity model to the packing's records: how it ended and its diagnostics."""

    method: str | None = None
    success: bool | None = None
    converged: bool | None = None
    message: str | None = None
    nfev: int | None = None
    njev: int | None = None
    wall_s: Num = None
    n_starts: int | None = None
    nfev_all_starts: int | None = None
    wall_s_all_starts: Num = None
    analysis_fit_wall_s: Num = None
    n_samples: int | None = None
    dof: int | None = None
    chi2_red: Num = None
    stderr_inflation: Num = None
    residual_lag1_correlation: Num = None
    f0: dict[str, Any] | None = None
    f0_groups: dict[str, Any] | None = None
    rms_residual: dict[str, Any] | None = None
    noise_scale: dict[str, Any] | None = None
    start: dict[str, Any] | None = None
    cov_log: list[list[Num]] | None = None
    corr_ln_G_a_r: list[list[Num]] | None = None
    corr_ln_G_a_sigmaD: list[list[Num]] | None = None
    cond_corr: dict[str, Any] | None = None
    local_minima: list[dict[str, Any]] | None = None
    uncertainty: Any = None
    target: str | None = None
    criterion: str | None = None
    at_bound: list[str] | None = None


class SigmaDProfile(ResultNode):
    """The fit's cost against sigma_D (Pa) with G fixed, and the interval it gives."""

    G: Num
    sigma_D: list[Num]
    cost: list[Num]
    delta_cost: Num
    ci: list[Num]
    level: Num
    units: dict[str, str]
    method: str


class FixedFit(ResultNode):
    """The fit with G held at the lock-in modulus (eta_pred comes from it)."""

    G: Quantity
    a: Quantity
    r: Quantity
    sigma_D: Quantity
    fixed: list[str]
    chi2_red: Num
    cost: Num
    dof: int | None
    success: bool
    n_starts: int | None
    uncertainty: Any = None
    start: dict[str, Any] | None = None
    local_minima: list[dict[str, Any]] | None = None
    analysis_fit_wall_s: Num = None
    note: str | None = None
    sigma_D_profile: SigmaDProfile | None = None
    target: str | None = None
    criterion: str | None = None
    message: str | None = None
    nfev: int | None = None
    nfev_all_starts: int | None = None
    at_bound: list[str] | None = None


class FitComparison(ResultNode):
    """How the free fit differs from the fit with G fixed (ratios, dimensionless)."""

    G_free_over_G_lockin: Num
    sigma_D_free_over_fixed: Num
    a_free_over_fixed: Num
    chi2_red_free: Num
    chi2_red_fixed: Num
    eta_pred_free_over_fixed_median: Num
    eta_pred_from: str


class RearrangementRun(ResultNode):
    """One run's rearrangement events (D2min): the analysis, the rate (1/(m^3 s)), the fluidity beside it."""

    name: str
    role: str
    sigma0: Num
    delta: Num
    freq: Num
    dump: str | None
    units: dict[str, str]
    status: str
    threshold: Any = None
    reason: str | None = None
    analysis: dict[str, Any] | None = None
    times: list[Num] | None = None
    rate: list[Num] | None = None
    fluidity: dict[str, Any] | None = None
    correlation: dict[str, Any] | None = None
    correlation_reason: str | None = None
    maps_figure: str | None = None


class PackingId(ResultNode):
    """The grains a replica's records ran on: the packing cache's key (its recipe) and its data file's SHA-256.

    ``sha256`` is null for records of vane_dem < 0.2, whose packings carry no checksum.
    """

    key: str
    sha256: Annotated[str, Field(pattern=r"^[0-9a-f]{64}$")] | None = None


#: the constants that are positive wherever they are known (stresses and moduli in Pa, a and r)
_POSITIVE = ("sigma_Y", "sigma_D", "sigma_D_measured", "G", "a", "r", "G_inphase")


class _Summary(ResultNode):
    """What both kinds of summary.json share, and the reading helpers."""

    _folder: Path | None = PrivateAttr(default=None)

    @model_validator(mode="after")
    def _constants_positive(self):
        for key in _POSITIVE:
            value = getattr(getattr(self, key, None), "value", None)
            if value is not None and not value > 0:
                raise ValueError(f"{key} is {value}: a threshold, modulus or model constant is > 0")
        return self

    @property
    def path(self) -> Path | None:
        """The study folder this summary was read from (None for one built in memory)."""
        return self._folder

    @property
    def failed_runs(self) -> list[str]:
        """Names of the runs that did not finish."""
        return [k for k, v in self.runs.items() if not v.ok]

    def point(self, name: str):
        """The point called ``name``."""
        for p in self.points:
            if p.name == name:
                return p
        raise KeyError(f"no point {name!r}; the points are {', '.join(p.name for p in self.points)}")


class ReplicaSummary(_Summary):
    """summary.json of one packing (``replicas/rNN/``; in layout 1.0 also a one-packing study's own).

    The fitted and measured constants (Pa for stresses and moduli; a, r
    dimensionless), one :class:`ReplicaPoint` per modulated run, the holds,
    the fits, every run's outcome.  ``replicas``, ``verdict`` and
    ``provenance`` are only in layout-1.0 one-packing studies.
    """

    layout: Literal["vane_dem_study_summary"]
    layout_version: Version
    kind: Literal["replica"] = "replica"
    vane_dem: str
    scene: str
    units_system: Literal["SI"] = "SI"
    sigma_Y: Quantity
    sigma_D: Quantity
    G: Quantity
    a: Quantity
    r: Quantity
    sigma_D_measured: MeasuredThreshold | None = None
    #: the grains every record of this replica ran on (none for a summary of vane_dem < 0.3)
    packing: PackingId | None = None
    points: list[ReplicaPoint]
    creep: list[CreepHold] = []
    fig3_lines: dict[str, Fig3Line] = {}
    fit: FreeFit | None = None
    fit_error: str | None = None
    G_inphase: RunsInterval | None = None
    G_lockin: RunsInterval | None = None
    fit_fixed_G: FixedFit | None = None
    fit_fixed_G_reason: str | None = None
    fit_comparison: FitComparison | None = None
    #: the study's ``[study]`` table as run (:meth:`vane_dem.study.spec.StudySpec.as_dict`, validated there)
    study: dict[str, Any] = {}
    runs: dict[str, RunOutcome] = {}
    timing: Timing | None = None
    rearrangements: list[RearrangementRun] = []
    unresolved_points: Count | None = None
    replicas: Annotated[int, Field(ge=1)] | None = None
    verdict: dict[str, VerdictClaim] | None = None
    #: where the result comes from (:func:`vane_dem.provenance.collect`)
    provenance: dict[str, Any] | None = None

    @property
    def fit_converged(self) -> bool | None:
        """Whether the free fit converged (None without a fit)."""
        return None if self.fit is None else self.fit.converged

    def record_path(self, name: str) -> Path:
        """Where run ``name``'s record is (``runs/<name>.h5`` of this packing's folder)."""
        if self.path is None:
            raise ValueError("a summary built in memory has no folder")
        return self.path / "runs" / f"{name}.h5"


# --------------------------------------------------------------------------
# over replicas (the study)


class ReplicaEntry(ResultNode):
    """One replica of a study: its index, seed, folder, sigma_Y and G' (Pa), or why it has no results."""

    index: Count
    seed: int
    folder: str
    sigma_Y: Positive
    sigma_D_measured: Positive = None
    G_inphase: Num
    reason: str | None


class PointStates(ResultNode):
    """How many replicas' runs at a point are in each state."""

    arrested: Count
    drifting: Count
    flowing: Count
    undecided: Count


class PointRun(ResultNode):
    """One replica's run at a point: its state, why, its drift rate and excess over the hold (1/s)."""

    replica: Count
    state: RunStateName
    why: str
    gamma_dot_inf: Num
    #: (estimate, lo, hi) of the drift beyond the hold's, 1/s
    excess: list[Num]


class StudyPoint(ResultNode):
    """One point of a study over replicas: the per-replica state counts and the drift's statistics.

    Drift statistics are over the drifting replicas only; ``fraction_drifting``
    over the decided ones (Wilson interval).  Units as ``units`` says.
    """

    name: str
    sigma0_level: Num
    sigma0: Positive
    delta_level: Num
    delta: Positive
    freq: Positive
    R_sigma: Num
    status: Literal["complete", "no drift"]
    n_replicas: Count
    states: PointStates
    fraction_drifting: Fraction
    fraction_drifting_ci: Pair
    gamma_dot_inf: Num
    strain_per_cycle: Num
    strain_per_cycle_ci: Pair
    strain_per_cycle_gmean: Num = None
    strain_per_cycle_gmean_ci: Pair | None = None
    drifting_replicas_needed: int | None = None
    eta_dem: Num
    eta_dem_ci: Pair
    eta_dem_gmean: Num = None
    eta_pred: Num
    ratio: Num
    periods: Num = None
    periods_range: Pair | None = None
    T_obs_periods: Num = None
    #: medians over the drifting replicas: strain per cycle over delta / G, the letter's value of it (with
    #: order-statistic intervals), eta_pred without a fit (Pa s), eta_DEM over it
    elastic_drift: Num = None
    elastic_drift_ci: Pair | None = None
    elastic_drift_letter: Num = None
    elastic_drift_letter_ci: Pair | None = None
    eta_pred_measured: Num = None
    eta_pred_measured_ci: Pair | None = None
    ratio_measured: Num = None
    #: replicas whose run here is decided (drifting, arrested or flowing)
    decided_replicas: Count | None = None
    #: every replica decided and the drift's geometric mean within +-target_ci (:func:`vane_dem.study.cost.point_decided`)
    decided: bool | None = None
    #: what the point cost over its replicas (core-s, from the records' wall times), its parts, or why unknown
    core_seconds: Num = None
    core_seconds_parts: dict[str, Num] | None = None
    core_seconds_reason: str | None = None
    runs: list[PointRun] = []
    units: dict[str, str]
    reason: str | None = None

    @property
    def complete(self) -> bool:
        """True when at least one replica drifts here."""
        return self.status == "complete"


class ReplicasForTarget(ResultNode):
    """How many replicas every drifting point's +-``target`` strain per cycle would take (a plan, not a measurement)."""

    target: float
    replicas: int | None
    point: str | None
    per_point: dict[str, int]
    method: str


class FixedFitOverReplicas(ResultNode):
    """The fits with G fixed, over replicas: a and sigma_D (Pa)."""

    a: Interval
    sigma_D: Interval
    method: str


class FitComparisonOverReplicas(ResultNode):
    """The free fit against the fixed-G fit, over replicas (ratios)."""

    G_free_over_G_lockin: Interval
    sigma_D_free_over_fixed: Interval
    eta_pred_from: str


class StudySummary(_Summary):
    """summary.json at the top of a study folder: the replica-level results and the verdict.

    ``sigma_Y``, ``sigma_D``, ``G``, ``a``, ``r`` and ``G_inphase`` are medians
    over replicas with intervals from their scatter (Pa, except a and r);
    ``verdict`` has one :class:`VerdictClaim` per claim of the letter; each
    replica's own summary is :meth:`replica`.  ``creep``, ``fig3_lines``,
    ``fit`` and ``rearrangements`` stay empty here (each replica has its own).
    """

    layout: Literal["vane_dem_study_summary"]
    layout_version: Version
    kind: Literal["study"] = "study"
    vane_dem: str
    scene: str
    units_system: Literal["SI"] = "SI"
    replicas: Annotated[int, Field(ge=1)]
    replica_list: list[ReplicaEntry]
    sigma_Y: Interval
    sigma_D: Interval
    G: Interval
    a: Interval
    r: Interval
    sigma_D_measured: Interval | None = None
    G_inphase: Interval
    fit_fixed_G: FixedFitOverReplicas
    fit_comparison: FitComparisonOverReplicas
    verdict: dict[str, VerdictClaim]
    points: list[StudyPoint]
    replicas_for_target: ReplicasForTarget | None = None
    creep: list[Any] = []
    fig3_lines: dict[str, Any] = {}
    fit: None = None
    fit_error: str | None = None
    #: the study's ``[study]`` table as run (:meth:`vane_dem.study.spec.StudySpec.as_dict`, validated there)
    study: dict[str, Any]
    runs: dict[str, RunOutcome]
    timing: Timing
    rearrangements: list[Any] = []
    unresolved_points: Count
    #: where the result comes from (:func:`vane_dem.provenance.collect`)
    provenance: dict[str, Any] | None = None

    @model_validator(mode="after")
    def _points_where_replicas_have_results(self):
        # a study has no points only where no replica had a plan (each then says why)
        with_results = [e.index for e in self.replica_list if e.reason is None]
        if not self.points and with_results:
            raise ValueError(f"no points, yet replicas {with_results} have results")
        if len(self.replica_list) != self.replicas:
            raise ValueError(f"replicas is {self.replicas} but replica_list has {len(self.replica_list)} entries")
        return self

    def replica(self, k: int) -> ReplicaSummary:
        """Replica ``k``'s own summary, read from its folder."""
        entries = {e.index: e for e in self.replica_list}
        if k not in entries:
            raise KeyError(f"no replica {k}; the replicas are {sorted(entries)}")
        if entries[k].reason is not None:
            raise KeyError(f"replica {k} has no results: {entries[k].reason}")
        if self.path is None:
            raise ValueError("a summary built in memory has no folder")
        summary = read_study(self.path / entries[k].folder)
        if not isinstance(summary, ReplicaSummary):
            raise InputError("DIR", str(self.path / entries[k].folder), "holds a study's summary, not a replica's")
        return summary


def _kind(obj: Any) -> str:
    # a 1.x file has no ``kind``: a study over replicas is the one with a replica list
    if isinstance(obj, dict):
        return obj.get("kind") or ("study" if "replica_list" in obj else "replica")
    return getattr(obj, "kind", "replica")


#: either kind of summary.json, told apart by ``kind`` (or, in layout 1.x, by ``replica_list``)
Summary = Annotated[Union[Annotated[StudySummary, Tag("study")], Annotated[ReplicaSummary, Tag("replica")]],
                    Discriminator(_kind)]
_ADAPTER: TypeAdapter = TypeAdapter(Summary)


def build(data: dict[str, Any]) -> StudySummary | ReplicaSummary:
    """A summary tree from the JSON data a writer assembled, validated (a writer's mistake raises here)."""
    return _ADAPTER.validate_python(data)


def json_schema() -> dict[str, Any]:
    """The JSON Schema of summary.json (both kinds), generated from these classes."""
    schema = _ADAPTER.json_schema(mode="validation")
    schema.update({"$schema": "https://json-schema.org/draft/2020-12/schema", "title": f"{LAYOUT} {LAYOUT_VERSION}",
                   "description": "summary.json of a vane_dem study folder (kind 'study') or of one of its "
                                  "replicas (kind 'replica'); SI units, named next to the numbers."})
    return schema


#: where the shipped schema lives (tests check it equals :func:`json_schema`)
SCHEMA_FILE = Path(__file__).with_name("summary.schema.json")


def read_study(study_dir: str | os.PathLike) -> StudySummary | ReplicaSummary:
    """The ``summary.json`` of a study folder (or of one replica's folder), typed.

    Parameters
    ----------
    study_dir : path-like
        A folder written by ``vane-dem study`` (or one of its ``replicas/rNN``).

    Returns
    -------
    StudySummary or ReplicaSummary
        By the file's ``kind``; its :attr:`~_Summary.path` is ``study_dir``.

    Raises
    ------
    InputError
        If the folder has no readable summary.json, or one of another
        layout, version or shape (one line naming the folder and what is wrong).
    """
    folder = Path(study_dir)
    file = folder / "summary.json"
    if not folder.is_dir():
        raise InputError("DIR", str(folder), "is not a study folder (no such directory)")
    text, raw = _strict_json(folder, file)
    if not isinstance(raw, dict) or raw.get("layout") != LAYOUT:
        raise InputError("DIR", str(folder), f"summary.json is not a vane_dem study summary (layout {LAYOUT!r})")
    version = raw.get("layout_version")
    check_version(folder, version)
    try:
        # strict: a number is a JSON number (not true, not "14.0"), a string a string; JSON arrays are tuples
        summary = _ADAPTER.validate_json(text, strict=True)
    except ValidationError as exc:
        first, n = exc.errors()[0], exc.error_count()
        where = ".".join(str(x) for x in first["loc"][1:])  # [0] is the kind, the union's tag
        raise InputError("DIR", str(folder), f"summary.json does not match layout {version} of a {_kind(raw)} "
                                             f"({n} problem{'s' if n > 1 else ''}; first at {where}: "
                                             f"{first['msg']})") from None
    summary._folder = folder
    return summary


def check_version(folder: Path, version: Any) -> None:
    """Refuse a summary.json whose layout version this vane_dem does not read: one line, exit 2.

    Raises
    ------
    NewerLayoutError
        A higher major version than :data:`LAYOUT_VERSION`'s (a newer vane_dem wrote it; a study refuses
        to write over it).
    InputError
        Not ``<major>.<minor>``, or a major number not in :data:`READABLE_MAJORS`.
    """
    reads = " and ".join(m + ".x" for m in READABLE_MAJORS)
    text = version if isinstance(version, str) else ""
    m = re.fullmatch(r"([0-9]+)\.[0-9]+", text)
    if m is not None and int(m.group(1)) > int(LAYOUT_VERSION.split(".")[0]):
        raise NewerLayoutError(folder / "summary.json", text, reads)
    if m is None or m.group(1) not in READABLE_MAJORS:
        raise InputError("DIR", str(folder), f"summary.json has layout version {version!r}; this vane_dem reads {reads}")


def _refuse_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number (JSON has no NaN or Infinity; an undetermined number is null)")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text} is beyond a double's range")
    return value


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > 18:  # beyond a 64-bit integer: no count or seed of a study is
        raise ValueError(f"the integer {text[:24]}... has {len(text)} digits")
    return int(text)


def _too_deep(obj: Any) -> bool:
    """Whether JSON containers nest more than :data:`MAX_SUMMARY_DEPTH` deep in ``obj`` (without recursion)."""
    stack = [(obj, 0)]
    while stack:
        node, d = stack.pop()
        if isinstance(node, (dict, list)):
            if d >= MAX_SUMMARY_DEPTH:  # a container at 0-based depth d nests d + 1 deep
                return True
            stack.extend((v, d + 1) for v in (node.values() if isinstance(node, dict) else node))
    return False


def _strict_json(folder: Path, file: Path) -> tuple[str, Any]:
    """summary.json's text and data, read strictly: bounded size and depth, finite numbers, no NaN or Infinity."""
    try:
        size = file.stat().st_size
    except FileNotFoundError:
        raise InputError("DIR", str(folder), "has no summary.json (not a finished study)") from None
    except OSError as exc:
        raise InputError("DIR", str(folder), f"summary.json cannot be read ({exc})") from None
    if size > MAX_SUMMARY_BYTES:
        raise InputError("DIR", str(folder), f"summary.json has {size} bytes, more than the {MAX_SUMMARY_BYTES} "
                                             f"a study summary can have")
    try:
        text = file.read_text(encoding="utf-8")
        raw = json.loads(text, parse_constant=_refuse_constant, parse_float=_finite_float, parse_int=_bounded_int)
    except RecursionError:
        raise InputError("DIR", str(folder), f"summary.json nests deeper than a study summary can "
                                             f"({MAX_SUMMARY_DEPTH} levels)") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:  # json.JSONDecodeError is a ValueError
        raise InputError("DIR", str(folder), f"summary.json cannot be read ({' '.join(str(exc).split())})") from None
    if _too_deep(raw):
        raise InputError("DIR", str(folder), f"summary.json nests deeper than a study summary can "
                                             f"({MAX_SUMMARY_DEPTH} levels)")
    return text, raw


def write_schema(path: str | os.PathLike = SCHEMA_FILE) -> Path:
    """Write :func:`json_schema` to ``path`` (by default the file shipped in the package, which a test keeps equal)."""
    from .. import storage

    return storage.write_json(path, json_schema())
