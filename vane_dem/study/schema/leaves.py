"""The result tree's vocabulary: its base node, constrained number types and the leaves every summary shares."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field

LAYOUT = "vane_dem_study_summary"
#: the layout version every summary.json written now carries
LAYOUT_VERSION = "2.1"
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


class StudyTable(ResultNode):
    """The ``[study]`` table as run (:meth:`vane_dem.study.specify.spec.StudySpec.as_dict`; validated there, typed here).

    Every field is optional: a summary written before a field existed has no
    key for it (what it means then is the field's default in
    :class:`~vane_dem.study.specify.spec.StudySpec`).  Stresses in Pa, times in s,
    frequencies in Hz; ``points`` are ``[delta, frequency]`` pairs (delta
    a fraction of sigma0 where ``delta_fraction``).
    """

    sigma0: list[float] = []
    points: list[tuple[float, float]] = []
    t_w: Num = None
    modulation_time: Num = None
    threshold_ramp_rate: Num = None
    threshold_sigma_max: Num = None
    threshold_strain: Num = None
    fit_skip: Num = None
    events_threshold: float | str | None = None
    events_lag: Count | None = None
    replicas: Count | None = None
    sigma0_fraction: list[float] | None = None
    delta_fraction: bool | None = None
    target_ci: Num = None
    run_target_ci: Num = None
    exponent_tolerance: Num = None
    ratio_tolerance: Num = None
    max_periods: Num = None
    fit_samples: Count | None = None
    fit_evaluations: Count | None = None
    fit_target: str | None = None
    events_tail: Num = None
    sigma_D_probes: Count | None = None
    sigma_D_bracket: tuple[float, float] | None = None
    sigma_D_flow_strain: Num = None
    segment_periods: Num = None
    decide_every: Count | None = None
    rest_strain: Num = None
    rest_window: Num = None
    probe_rest_strain: Num = None
    probe_rest_window: Num = None
    fork: bool | None = None
    arrest_probes: Count | None = None
    arrest_flow_load: Num = None
    arrest_flow_times: list[float] | None = None
    arrest_bracket: Num = None
    arrest_hold: Num = None
    arrest_flow_strain: Num = None
    arrest_rest_strain: Num = None
    sigma0_reference: Literal["sigma_Y", "sigma_D"] | None = None
    full_length_point: tuple[float, float] | None = None
    full_length_replicas: Count | None = None
    full_length_tobs: Num = None
