"""The summary.json of one packing (a replica): its points, holds, fits and thresholds."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, PrivateAttr, model_validator

from .leaves import (Count, Num, Pair, Positive, Quantity, ResultNode, RunOutcome, RunsInterval, StudyTable, Timing,
                     VerdictClaim, Version)
from .provenance import Provenance
from .rearrangements import RearrangementRun

# --------------------------------------------------------------------------
# one packing (a replica)


class DriftRecord(ResultNode):
    """A modulated run's linear-creep drift as measured (:class:`vane_dem.measure.creep.DriftEstimate`).

    ``gamma_dot_inf``, ``stderr``, ``ci`` and ``resolution`` in 1/s; ``t_start``
    and ``t_end`` the window, s; ``n_periods`` whole periods in it, ``block``
    the bootstrap's block length in periods.
    """

    gamma_dot_inf: Num
    stderr: Num
    ci: Pair
    resolution: Num
    resolved: bool
    linear: bool
    t_start: Num
    t_end: Num
    n_periods: Count
    block: Count
    note: str


class LogCreepFit(ResultNode):
    """gamma = c0 + c1 ln(t - t_load) fitted to a hold (:class:`vane_dem.measure.creep.LogCreep`); R^2 of log and line."""

    c1: Num
    c1_stderr: Num
    c0: Num
    r2_log: Num
    r2_lin: Num


class FitStart(ResultNode):
    """Where the fluidity fit started and why there (:class:`vane_dem.study.per_replica.results.FitStartInfo`): Pa, s."""

    G0: Num
    sigma_D0: Num
    a0: Num
    G0_from: str
    sigma_D0_from: str
    a0_from: str
    fit_skip_s: Num


class ParameterErrors(ResultNode):
    """Standard errors of the fluidity parameters: G and sigma_D in Pa, a and r dimensionless."""

    G: Num
    a: Num
    r: Num
    sigma_D: Num


class LocalMinimum(ResultNode):
    """One distinct optimum of a multistart fit (:class:`vane_dem.measure.fit_result.LocalMinimum`).

    G, sigma_D in Pa; a, r dimensionless; ``f0`` the initial fluidity per group, 1/s.
    """

    G: Num
    a: Num
    r: Num
    sigma_D: Num
    stderr: ParameterErrors
    cost: Num
    chi2_red: Num
    converged: bool
    nfev: Count
    start_sigma_D: Num
    start_a: Num
    f0: dict[str, Num]


class ConditionNumbers(ResultNode):
    """Condition numbers of the parameters' correlation matrices, for (ln G, ln a, ln r) and (ln G, ln a, ln sigma_D)."""

    G_a_r: Num
    G_a_sigmaD: Num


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


class DriftWindowNode(ResultNode):
    """The elastic drift (strain per period over delta / G) over periods ``[start, end)`` of a run."""

    start: Count
    end: Count
    elastic_drift: Num


class AvalancheCount(ResultNode):
    """How many of a run's period increments slipped (over 10 median increments), out of ``periods``."""

    count: Count
    periods: Count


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
    #: the drift's time course: the elastic drift over windows of periods (:mod:`vane_dem.measure.drift_course`)
    drift_windows: list[DriftWindowNode] = []
    #: the theory's settling time sigma_D / delta, periods
    T_obs_periods: Num = None
    #: a full-length run's: the simple model's drift over the same windows, from the hold's state
    model_windows: list[DriftWindowNode] = []
    #: the periods that slipped (strain increment > 10 median increments) and the increments counted
    avalanches: AvalancheCount | None = None
    creep_baseline: CreepRate | None = None
    note: str | None = None
    reason: str | None = None
    #: the drift estimate's own record (:meth:`vane_dem.measure.creep.DriftEstimate.as_dict`)
    drift: DriftRecord | None = None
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


class FlowHistoryUnits(ResultNode):
    """The units of a :class:`FlowHistory`'s numbers."""

    load: Literal["Pa"] = "Pa"
    time: Literal["s"] = "s"
    strain: Literal["1"] = "1"
    rate: Literal["1/s"] = "1/s"


class ArrestHistory(ResultNode):
    """One flow history and the drops from it (:mod:`vane_dem.measure.arrest`).

    The packing flowed at ``load`` (Pa) for ``time`` (s) and reached
    ``strain`` at ``rate`` (1/s) by the drop; ``sigma_D_arrest`` (Pa) is the
    midpoint of ``ci``, the highest drop that came to rest and the lowest
    that kept flowing.
    """

    load: Positive
    time: Positive
    strain: Num
    rate: Num
    flowed: bool
    units: FlowHistoryUnits
    sigma_D_arrest: Num
    ci: Pair
    probes: list[ThresholdProbe]
    reason: str | None


class ArrestThresholdNode(ResultNode):
    """A packing's dynamical threshold, measured from flow, no fit (Pa): the first history's bisection.

    ``history_ratio``: the last flow history's threshold over the first's
    (1 where the threshold does not hang on the history; null with one).
    """

    value: Num
    ci: Pair | None
    units: Literal["Pa"] = "Pa"
    method: str
    reason: str | None
    histories: list[ArrestHistory] = []
    history_ratio: Num = None


class CreepHold(ResultNode):
    """One unmodulated hold: its logarithmic creep (``log_creep``) and strains at its end and at modulation start."""

    name: str
    sigma0: Num
    log_creep: LogCreepFit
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
    #: the fitted initial fluidity per record and per group of records loaded alike, 1/s
    f0: dict[str, Num] | None = None
    f0_groups: dict[str, Num] | None = None
    #: RMS strain residual and the sample noise per record (dimensionless strain)
    rms_residual: dict[str, Num] | None = None
    noise_scale: dict[str, Num] | None = None
    start: FitStart | None = None
    cov_log: list[list[Num]] | None = None
    corr_ln_G_a_r: list[list[Num]] | None = None
    corr_ln_G_a_sigmaD: list[list[Num]] | None = None
    cond_corr: ConditionNumbers | None = None
    local_minima: list[LocalMinimum] | None = None
    uncertainty: str | None = None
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
    uncertainty: str | None = None
    start: FitStart | None = None
    local_minima: list[LocalMinimum] | None = None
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
    #: the dynamical threshold, from flow (absent for a study that measured none)
    sigma_D_arrest: ArrestThresholdNode | None = None
    #: sigma_D_arrest / sigma_D_measured: the threshold's hysteresis (null without both)
    threshold_hysteresis: Num = None
    #: the sigma_D the letter's formula took here (Pa): sigma_D_arrest where measured, else sigma_D_measured
    sigma_D_letter: Num = None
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
    #: the study's ``[study]`` table as run (:meth:`vane_dem.study.specify.spec.StudySpec.as_dict`, validated there)
    study: StudyTable = StudyTable()
    runs: dict[str, RunOutcome] = {}
    timing: Timing | None = None
    rearrangements: list[RearrangementRun] = []
    unresolved_points: Count | None = None
    replicas: Annotated[int, Field(ge=1)] | None = None
    verdict: dict[str, VerdictClaim] | None = None
    #: where the result comes from (:func:`vane_dem.provenance.collect`)
    provenance: Provenance | None = None

    @property
    def fit_converged(self) -> bool | None:
        """Whether the free fit converged (None without a fit)."""
        return None if self.fit is None else self.fit.converged

    def record_path(self, name: str) -> Path:
        """Where run ``name``'s record is (``runs/<name>.h5`` of this packing's folder)."""
        if self.path is None:
            raise ValueError("a summary built in memory has no folder")
        return self.path / "runs" / f"{name}.h5"
