"""The study's typed results: one frozen dataclass per stage, and :class:`StudyResults` holding them all.

Each stage of :mod:`vane_dem.study.per_replica.analyse` returns one of these; the
products (``summary.json``, ``study.h5``, ``report.md``, figures) are each
built from one :class:`StudyResults`.  Live objects the figures need (the
fit, its records, the rearrangement results) are typed fields here, never
entries of the JSON tree.  Units are SI and given per field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ...measure.drift_course import Avalanches, DriftWindow
from ... import scene as scene_mod
from ... import storage
from ...status import Outcome
from ...measure import creep, fit
from ...fluidity import riccati, theory
from ..specify.plan import RunSpec
from ..specify.spec import StudySpec

#: why there are no fitted parameters when the fit did not fail but had nothing to fit
NO_FIT_RECORDS = "no complete creep or modulated record to fit"


@dataclass(frozen=True)
class Value:
    """A measured number with its standard error and units; None, with the reason, when not determined.

    Use :meth:`of`: a non-finite value becomes None (the reason says why),
    a non-finite standard error becomes None.
    """

    value: float | None
    stderr: float | None
    units: str
    reason: str | None = None
    method: str | None = None

    @classmethod
    def of(cls, value: float | None, stderr: float | None, units: str, reason: str | None = None,
           method: str | None = None) -> "Value":
        ok = value is not None and math.isfinite(value)
        se = float(stderr) if ok and stderr is not None and math.isfinite(stderr) else None
        return cls(float(value) if ok else None, se, units, None if ok else (reason or "not determined"), method)


@dataclass(frozen=True)
class RunInfo:
    """How one run went.

    Attributes
    ----------
    reused : bool
        A complete record of the same scene was already there.
    ok : bool
        The record is complete.
    wall_s : float
        Wall time of the run, s (0 when reused).
    error : str or None
        ``"<ExceptionType>: <message>"`` of a failed run.
    outcome : Outcome or None
        How a failed run ended, typed (:mod:`vane_dem.status`: a
        runaway vane, a lost worker, ...); None for a run that did not fail.
    """

    reused: bool
    ok: bool
    wall_s: float
    error: str | None
    outcome: Outcome | None = None


@dataclass(frozen=True)
class Threshold:
    """The static threshold from the stress ramp.

    Attributes
    ----------
    sigma_Y : Value
        sigma when gamma first exceeds ``threshold_strain``, Pa; its standard
        error is the sampling resolution's alone, ``resolution / sqrt(12)``.
    resolution : float
        Stress step between two samples of the ramp, Pa.
    """

    sigma_Y: Value
    resolution: float


@dataclass(frozen=True)
class CreepHoldFit:
    """One hold without modulation.

    Attributes
    ----------
    name : str
    sigma0 : float
        Held stress, Pa.
    log_creep : LogCreep
        ``gamma = c0 + c1 ln(t - t_load)`` fitted from the load on.
    gamma_end, gamma_at_modulation_start : float
        Strain at the end of the record and where the modulated runs start modulating.
    """

    name: str
    sigma0: float
    log_creep: creep.LogCreep
    gamma_end: float
    gamma_at_modulation_start: float


@dataclass(frozen=True)
class ModulatedPoint:
    """One modulated run: its secular drift and the viscosity it implies.

    Attributes
    ----------
    name : str
    sigma0, delta : float
        Mean stress and modulation amplitude asked for, Pa.
    freq : float
        Modulation frequency, Hz.
    waveform : str
        ``triangle``, ``sine`` or ``narrowband``.
    R_sigma : float
        The letter's stress rate 2 omega delta / pi, Pa/s.
    drift : DriftEstimate or None
        gamma_dot_inf (1/s) with its interval; None when the run left no
        complete record (:attr:`reason` says why).
    reason : str or None
        Why there is no drift.
    outcome : Outcome or None
        How a run without a complete record ended (:attr:`Outcome.flowed`:
        the packing yielded); None where the record is complete.
    sigma_dot_rms : float or None
        RMS rate of the recorded stress over whole periods, Pa/s (NaN with
        under three samples).
    delta_recorded : float or None
        Half the peak-to-peak recorded stress during the modulation, Pa.
    creep_baseline : DriftEstimate or None
        Drift of the creep hold at the same sigma0 over the same window
        (what logarithmic creep alone gives); None without that hold.
    eta_dem, eta_dem_stderr : float or None
        sigma0 / gamma_dot_inf and its standard error, Pa s, where the drift is resolved.
    eta_dem_ci : (float, float) or None
        Its interval from the drift's, Pa s.
    eta_dem_lower_bound : float or None
        An unresolved drift's viscosity bound sigma0 / (upper end of its interval), Pa s.
    eta_dem_reason : str or None
        Why there is no eta_dem (the drift's verdict).
    stopped_periods : float or None
        The whole periods a run ended once decided ran (``decide_every``);
        None for a run that ran its planned length.
    windows : tuple of DriftWindow
        The drift's time course: strain per period over windows of periods
        (:func:`vane_dem.measure.drift_course.drift_windows`).
    avalanches : Avalanches or None
        The periods that slipped (:func:`vane_dem.measure.drift_course.avalanches`).
    baseline_held_to : float or None
        Where the hold ended at rest before the run's window did: the time
        its record ends, s (its strain carried on beyond, the floor's
        interval widened: :func:`vane_dem.study.per_replica.analyse.baseline`); None
        where the hold covered the window.
    """

    name: str
    sigma0: float
    delta: float
    freq: float
    waveform: str
    R_sigma: float
    drift: creep.DriftEstimate | None = None
    reason: str | None = None
    outcome: Outcome | None = None
    sigma_dot_rms: float | None = None
    delta_recorded: float | None = None
    creep_baseline: creep.DriftEstimate | None = None
    eta_dem: float | None = None
    eta_dem_stderr: float | None = None
    eta_dem_ci: tuple[float, float] | None = None
    eta_dem_lower_bound: float | None = None
    eta_dem_reason: str | None = None
    stopped_periods: float | None = None
    baseline_held_to: float | None = None
    windows: tuple[DriftWindow, ...] = ()
    avalanches: Avalanches | None = None

    @property
    def complete(self) -> bool:
        """The run has a complete record and a measured drift."""
        return self.drift is not None

    @property
    def status(self) -> str:
        return "complete" if self.complete else "failed"


@dataclass(frozen=True)
class PointPrediction:
    """The fitted model's secular-drift prediction for one modulated point, and the comparison.

    Attributes
    ----------
    name : str
    prediction : Prediction or None
        :func:`vane_dem.fluidity.theory.predict` with the fitted G, sigma_D and
        the recorded RMS stress rate; None when not predicted (no fit, no
        drift or no recorded modulation; :attr:`eta_pred_reason` says which).
    eta_pred, eta_pred_stderr : float or None
        Predicted viscosity G / f* and its standard error (fit covariance), Pa s.
    eta_pred_reason : str or None
    ratio, ratio_stderr : float or None
        eta_dem / eta_pred and its standard error.
    ratio_reason : str or None
    eta_star : float or None
        eta_dem / sqrt(1 - sigma0^2 / sigma_D^2), Pa s (predicted points only).
    """

    name: str
    prediction: theory.Prediction | None
    eta_pred: float | None
    eta_pred_stderr: float | None
    eta_pred_reason: str | None
    ratio: float | None
    ratio_stderr: float | None
    ratio_reason: str | None
    eta_star: float | None = None


@dataclass(frozen=True)
class FitFreePoint:
    """The secular-drift prediction for one modulated run without a fit, and the drift in the letter's units.

    From the packing's own lock-in modulus G (Pa), its measured flow
    threshold sigma_D (Pa, :mod:`vane_dem.measure.flow_threshold`) and the
    run's recorded RMS stress rate (Pa/s).

    Attributes
    ----------
    name : str
    eta_pred : float or None
        G / f*, Pa s (None where sigma0 >= sigma_D or an input is missing:
        ``reason``).
    ratio : float or None
        eta_dem / eta_pred (a drifting run's only).
    elastic_drift : float or None
        The run's strain per cycle over its elastic strain amplitude delta / G.
    elastic_drift_letter : float or None
        The letter's value of it, (sigma_dot_rms / (f delta)) s / sqrt(1 - s^2).
    s_factor : float or None
        s / sqrt(1 - s^2), s = sigma0 / sigma_D: the letter's stress dependence.
    reason : str or None
    windows : tuple of (int, int, float)
        The elastic drift over each window of periods ``[start, end)`` of
        the run's time course (strain per period over delta / G).
    t_obs : float or None
        The theory's settling time T_obs = sigma_D / delta, periods.
    model_windows : tuple of (int, int, float)
        A full-length run's: the same windows of the simple model's drift
        from the hold's state (:mod:`vane_dem.study.per_replica.settling`).
    """

    name: str
    eta_pred: float | None
    ratio: float | None
    elastic_drift: float | None
    elastic_drift_letter: float | None
    s_factor: float | None
    reason: str | None = None
    windows: tuple[tuple[int, int, float], ...] = ()
    t_obs: float | None = None
    model_windows: tuple[tuple[int, int, float], ...] = ()


@dataclass(frozen=True)
class FitStartInfo:
    """Where the fluidity fit started and why there.

    Attributes
    ----------
    G0, sigma_D0 : float
        Starting modulus and threshold, Pa.
    a0 : float or None
        Starting ageing coefficient of the kept optimum (None without a fit).
    G0_from, sigma_D0_from, a0_from : str
        How each was chosen.
    fit_skip_s : float
        Time after the load left out of the fit, s.
    """

    G0: float
    sigma_D0: float
    a0: float | None
    G0_from: str
    sigma_D0_from: str
    a0_from: str
    fit_skip_s: float


@dataclass(frozen=True)
class FitSummary:
    """The fluidity fit over the creep and modulated records.

    Attributes
    ----------
    result : FitResult or None
        None when nothing could be fitted (:attr:`error`, or no record).
    records : tuple of FitRecord
        The fitted windows.
    curves : mapping
        ``{record name: (t (s), gamma of the fitted model)}`` over each window.
    start : FitStartInfo
    error : str or None
        The fit's failure, if it failed.
    wall_s : float
        Wall time of the fit, s.
    G, a, r, sigma_D : Value
        The parameters (Pa, 1, 1, Pa), null with the reason without a fit.
    target : str
        What was fitted (``study.fit_target``: ``"samples"`` or ``"period_mean"``).
    tol : float
        The convergence criterion (scipy's ftol = xtol = gtol).
    """

    result: fit.FitResult | None
    records: tuple[fit.FitRecord, ...]
    curves: Mapping[str, tuple[np.ndarray, np.ndarray]]
    start: FitStartInfo
    error: str | None
    wall_s: float
    G: Value
    a: Value
    r: Value
    sigma_D: Value
    target: str = "samples"
    tol: float = 1e-10

    @property
    def criterion(self) -> str:
        """The convergence criterion in words."""
        return (f"scipy least_squares ftol = xtol = gtol = {self.tol:g}: a step lowers the cost by less than "
                f"{self.tol:g} of it, or moves the log-parameters by less than {self.tol:g} relative, or the "
                f"scaled gradient is below {self.tol:g}; otherwise the budget ran out (not converged)")

    @property
    def reason(self) -> str:
        """Why there are no fitted parameters (meaningful when :attr:`result` is None)."""
        return self.error or NO_FIT_RECORDS


def ratio_or_none(a: float | None, b: float | None) -> float | None:
    """a / b, or None where either is missing or b is 0."""
    return a / b if a is not None and b else None


@dataclass(frozen=True)
class SigmaDProfileScan:
    """The cost of the fit with G fixed, minimised over a and the initial fluidities, against sigma_D.

    Attributes
    ----------
    G : float
        The fixed modulus, Pa.
    sigma_D : tuple of float
        The grid, Pa (the optimum among it).
    cost : tuple of float
        scipy's cost (half the sum of squared scaled residuals) at each; NaN where no optimum was found.
    delta_cost : float
        The rise above the minimum that bounds the interval: 1.92 x chi^2_red x the correlation inflation^2
        (a 95 % profile-likelihood interval for one parameter).
    ci : (float or None, float or None)
        Where the profile crosses minimum + delta_cost, Pa; None where it stays below within the grid
        (the records do not bound sigma_D on that side).
    """

    G: float
    sigma_D: tuple[float, ...]
    cost: tuple[float, ...]
    delta_cost: float
    ci: tuple[float | None, float | None]


@dataclass(frozen=True)
class Fig3LineFit:
    """Weighted straight line gamma_dot_inf = slope R_sigma + intercept at one sigma0 (the letter's Fig. 3).

    Attributes
    ----------
    sigma0 : float
        Pa.
    slope, slope_stderr : float
        1/Pa.
    intercept, intercept_stderr : float
        1/s.
    """

    sigma0: float
    slope: float
    slope_stderr: float
    intercept: float
    intercept_stderr: float


@dataclass(frozen=True)
class Rearrangement:
    """D2min rearrangements of one run that dumped its grains, against its fitted fluidity.

    Attributes
    ----------
    name, role : str
    sigma0, delta : float
        Pa.
    freq : float
        Hz.
    dump : str
        The dump file, relative to the study folder.
    status : str
        ``complete`` or ``failed``.
    reason : str or None
        Why the analysis failed.
    results : Results or None
        :attr:`vane_dem.measure.rearrangements.Rearrangements.results` (times
        in s, rate in 1/(m^3 s), maps) for the figures.
    analysis : dict or None
        :meth:`~vane_dem.measure.rearrangements.Rearrangements.summary`.
    fluidity : Trajectory or None
        The fitted model integrated under the run's stress (f in 1/s).
    f0 : float or None
        Its initial fluidity, 1/s.
    correlation : FluidityCorrelation or None
        Of the rate with f(t) (k in m^3).
    correlation_reason : str or None
        Why there is no correlation, or no Pearson r.
    threshold : dict or None
        The event threshold and where it came from: ``basis`` (``"hold"``
        or ``"fixed"``), ``threshold`` in d^2, and with ``"hold"`` the
        reference run and :func:`~vane_dem.measure.rearrangements.reference_threshold`'s entries.
    """

    name: str
    role: str
    sigma0: float
    delta: float
    freq: float
    dump: str
    status: str
    reason: str | None = None
    results: Any = None
    analysis: dict | None = None
    fluidity: riccati.Trajectory | None = None
    f0: float | None = None
    correlation: Any = None
    correlation_reason: str | None = None
    threshold: dict | None = None

    @property
    def maps_figure(self) -> str:
        """File name of this run's space-time maps."""
        return f"fig_events_{self.name}.png"


@dataclass(frozen=True)
class StudyResults:
    """Everything a study measured, once: what the products are built from.

    Attributes
    ----------
    scene : Scene
        The study's scene.
    spec : StudySpec
    runs : tuple of RunSpec
        Every planned run.
    records : mapping
        ``{name: Record}`` of the complete records read back.
    run_info : mapping
        ``{name: RunInfo}``, in plan order.
    threshold : Threshold
    creep : tuple of CreepHoldFit
    points : tuple of ModulatedPoint
    predictions : tuple of PointPrediction
        One per point, same order.
    fit : FitSummary
    fig3_lines : tuple of Fig3LineFit
    rearrangements : tuple of Rearrangement
    runs_wall_s : float
        Wall time of preparing and running, s.
    inphase : Interval or None
        The in-phase modulus G' (Pa): lock-in at the modulation frequency,
        median over the modulated runs with its order-statistic interval
        (:class:`vane_dem.measure.replicas.Interval`).
    lockin_modulus : Interval or None
        |G*|^2 / G' from the same lock-in (Pa): the modulus of the fluidity
        model's Maxwell element, which G' underestimates by (f / omega)^2.
    fit_fixed : FitSummary or None
        The fit with G fixed to :attr:`lockin_modulus` (a, sigma_D and the
        initial fluidities fitted); None without a lock-in.
    profile : SigmaDProfileScan or None
        That fit's cost profile in sigma_D.
    predictions_free : tuple of PointPrediction
        The predictions of the free fit, for comparison (:attr:`predictions`
        come from :attr:`predicting_fit`).
    flow_threshold : FlowThreshold or None
        The packing's measured sigma_D (Pa; :mod:`vane_dem.measure.flow_threshold`),
        None when the study measures none.
    arrest_threshold : ArrestThreshold or None
        The packing's sigma_D_arrest, from flow (Pa; :mod:`vane_dem.measure.arrest`),
        None when the study measures none.
    fit_free : tuple of FitFreePoint
        Per modulated point, the prediction from :attr:`lockin_modulus` and
        the letter's threshold (:func:`vane_dem.study.per_replica.analyse.letter_threshold`:
        :attr:`arrest_threshold` where measured, else :attr:`flow_threshold`;
        empty without either).
    """

    scene: scene_mod.Scene
    spec: StudySpec
    runs: tuple[RunSpec, ...]
    records: Mapping[str, storage.Record]
    run_info: Mapping[str, RunInfo]
    threshold: Threshold
    creep: tuple[CreepHoldFit, ...]
    points: tuple[ModulatedPoint, ...]
    predictions: tuple[PointPrediction, ...]
    fit: FitSummary
    fig3_lines: tuple[Fig3LineFit, ...]
    rearrangements: tuple[Rearrangement, ...]
    runs_wall_s: float
    inphase: Any = None
    lockin_modulus: Any = None
    fit_fixed: FitSummary | None = None
    profile: SigmaDProfileScan | None = None
    predictions_free: tuple[PointPrediction, ...] = ()
    flow_threshold: Any = None
    arrest_threshold: Any = None
    fit_free: tuple[FitFreePoint, ...] = ()

    def free_over_fixed(self, name: str) -> float | None:
        """Parameter ``name`` (``G``, ``a``, ``sigma_D``) of the free fit over the fixed-G fit's; None without both."""
        ff = self.fit_fixed
        if ff is None or ff.result is None:
            return None
        return ratio_or_none(getattr(self.fit, name).value, getattr(ff, name).value)

    @property
    def predicting_fit(self) -> FitSummary:
        """The fit the predictions come from: G fixed to G' where that fit exists, else the free one."""
        return self.fit_fixed if self.fit_fixed is not None and self.fit_fixed.result is not None else self.fit

    def compared(self) -> list[tuple[ModulatedPoint, PointPrediction]]:
        """Each modulated point with its prediction."""
        return list(zip(self.points, self.predictions))
