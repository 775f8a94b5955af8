"""The summary.json at the top of a study: per-point statistics over replicas and the verdict."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from ...errors import InputError
from .leaves import (Count, Fraction, Interval, Num, Pair, Positive, ResultNode, RunOutcome,
                     RunStateName, StudyTable, Timing, VerdictClaim, Version)
from .provenance import Provenance
from .rearrangements import RearrangementRun
from .replica import CreepHold, Fig3Line, ReplicaSummary, _Summary

# --------------------------------------------------------------------------
# over replicas (the study)


class ReplicaEntry(ResultNode):
    """One replica of a study: its index, seed, folder, sigma_Y and G' (Pa), or why it has no results."""

    index: Count
    seed: int
    folder: str
    sigma_Y: Positive
    sigma_D_measured: Positive = None
    #: the dynamical threshold from flow, its bracket, and whether the study's top level sits below that bracket
    sigma_D_arrest: Positive = None
    sigma_D_arrest_ci: Pair | None = None
    top_level_below_bracket: bool | None = None
    G_inphase: Num
    reason: str | None


class PointStates(ResultNode):
    """How many replicas' runs at a point are in each state."""

    arrested: Count
    drifting: Count
    flowing: Count
    undecided: Count


class PointRun(ResultNode):
    """One replica's run at a point: its state, why, its drift rate and excess over the hold (1/s), what it gives.

    The run's own numbers (absent in summaries written before they were
    kept): its stresses (Pa), R_sigma (Pa/s), the predictions eta_pred of
    the fit and eta_pred_measured without one (Pa s), its elastic drift
    (strain per cycle over delta / G), the letter's value of it, and
    s / sqrt(1 - s^2) with s = sigma0 / sigma_D measured.  The figures over
    replicas are drawn from these.
    """

    replica: Count
    state: RunStateName
    why: str
    gamma_dot_inf: Num
    #: (estimate, lo, hi) of the drift beyond the hold's, 1/s
    excess: list[Num]
    sigma0: Num = None
    delta: Num = None
    R_sigma: Num = None
    eta_pred: Num = None
    eta_pred_measured: Num = None
    elastic_drift: Num = None
    elastic_drift_letter: Num = None
    s_factor: Num = None


class WindowOverReplicas(ResultNode):
    """The elastic drift over periods ``[start, end)``: the median over ``n_replicas`` drifting replicas and its CI."""

    start: Count
    end: Count
    n_replicas: Count
    elastic_drift: Num
    ci: Pair | None


class AvalanchesOverRuns(ResultNode):
    """Period increments over 10 median increments (slips), over every run of a point, and per 100 periods."""

    count: Count
    periods: Count
    per_100: Num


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
    #: the drift's time course over the drifting replicas, window by window (median, order-statistic CI)
    drift_windows: list[WindowOverReplicas] = []
    #: the periods that slipped, over every run of the point
    avalanches: AvalanchesOverRuns | None = None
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
    #: every replica decided and the drift's geometric mean within +-target_ci (:func:`vane_dem.study.judging.judge.point_decided`)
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
    sigma_D_arrest: Interval | None = None
    threshold_hysteresis: Interval | None = None
    arrest_history_ratio: Interval | None = None
    #: the simple model's own drift_settled from each full-length run's hold state (absent without those runs)
    drift_settled_model: Interval | None = None
    G_inphase: Interval
    fit_fixed_G: FixedFitOverReplicas
    fit_comparison: FitComparisonOverReplicas
    verdict: dict[str, VerdictClaim]
    points: list[StudyPoint]
    replicas_for_target: ReplicasForTarget | None = None
    #: empty at the top: each replica has its own holds and fig3 lines (their summaries)
    creep: list[CreepHold] = []
    fig3_lines: dict[str, Fig3Line] = {}
    fit: None = None
    fit_error: str | None = None
    #: the study's ``[study]`` table as run (:meth:`vane_dem.study.specify.spec.StudySpec.as_dict`, validated there)
    study: StudyTable
    runs: dict[str, RunOutcome]
    timing: Timing
    rearrangements: list[RearrangementRun] = []
    unresolved_points: Count
    #: where the result comes from (:func:`vane_dem.provenance.collect`)
    provenance: Provenance | None = None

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
        from .reading import read_study  # reading knows both kinds of summary, this one among them

        summary = read_study(self.path / entries[k].folder)
        if not isinstance(summary, ReplicaSummary):
            raise InputError("DIR", str(self.path / entries[k].folder), "holds a study's summary, not a replica's")
        return summary
