"""One run's rearrangement events (D2min) in a replica's summary: threshold, analysis, fluidity, their correlation."""

from __future__ import annotations

from typing import Literal

from .leaves import Count, Fraction, Num, ResultNode


class EventThreshold(ResultNode):
    """The D2min event threshold of a run and where it came from (:mod:`vane_dem.study.per_replica.events`).

    ``threshold`` in d^2 (D2min over the squared mean grain diameter).
    ``basis`` ``"fixed"``: the study's ``events_threshold``, and nothing
    else.  ``basis`` ``"hold"``: what the unmodulated hold at the same sigma0
    (``reference``, the run's name) exceeds in a share ``p`` of its
    grain-windows that start at or after ``t_from`` (s)
    (:func:`vane_dem.measure.rearrangements.reference_threshold`), with
    ``set_by`` ``"quantile"`` (the tail's own quantile) or ``"floor"`` (the
    dump's rounding floor was higher), ``n`` the D2min values pooled from
    ``n_windows`` windows, ``below_floor`` the share of them at or below the
    floor, ``median`` and ``floor_d2`` in d^2, ``threshold_m2`` in m^2.
    """

    basis: Literal["hold", "fixed"]
    threshold: Num
    reference: str | None = None
    set_by: Literal["quantile", "floor"] | None = None
    p: Fraction = None
    n: Count | None = None
    below_floor: Fraction = None
    median: Num = None
    threshold_m2: Num = None
    floor_d2: Num = None
    t_from: Num = None
    n_windows: Count | None = None


class EventShell(ResultNode):
    """The cylindrical shell r_in < r < r_out, z_lo < z < z_hi whose grains are counted (m), about the axis at (x, y), m."""

    r_in: float
    r_out: float
    z_lo: float
    z_hi: float
    axis: tuple[float, float]


class EventAnalysis(ResultNode):
    """The settings and time-averaged rate of one run's D2min analysis (:meth:`vane_dem.measure.rearrangements.Rearrangements.summary`).

    ``diameter_m`` (mean grain diameter) and ``cutoff_m`` (neighbour cutoff)
    in m; ``threshold_d2`` the event threshold in d^2, ``threshold_m2`` the
    same in m^2; ``per_neighbour`` whether D2min is per neighbour; windows of
    ``lag_frames`` dump frames, ``window_s`` (s) long; ``shell_volume_m3``
    (m^3); ``n_windows`` windows with a rate, ``events_total`` events over
    them and ``mean_rate_per_m3_s`` their mean rate, 1/(m^3 s) (null
    without windows).
    """

    diameter_m: Num
    cutoff_m: Num
    threshold_d2: Num
    threshold_m2: Num
    per_neighbour: bool
    lag_frames: Count
    window_s: Num
    shell: EventShell
    shell_volume_m3: Num
    n_windows: Count
    events_total: Num
    mean_rate_per_m3_s: Num


class RunFluidity(ResultNode):
    """The fitted fluidity model integrated under the run's stress: f (1/s) at ``times`` (s), from ``f0`` (1/s).

    ``blowup_time`` (s): where f diverged, null where it did not.
    """

    times: list[Num]
    f: list[Num]
    f0: Num
    blowup_time: Num


class RateFluidityCorrelation(ResultNode):
    """How well the fitted fluidity follows the event rate, f = k rate (:class:`vane_dem.measure.fluidity_correlation.FluidityCorrelation`).

    ``pearson_r`` and its two-sided ``p_value`` (assuming independent
    samples; null for a constant rate or fluidity); ``k``, ``k_stderr``
    (AR(1) residuals) and ``k_stderr_iid`` in m^3; ``residual_autocorrelation``
    the residuals' lag-1 autocorrelation; ``n`` samples used,
    ``n_effective`` the independent samples they are worth.
    """

    pearson_r: Num
    p_value: Num
    k: Num
    k_stderr: Num
    k_stderr_iid: Num
    residual_autocorrelation: Num
    n: Count
    n_effective: Num


class RearrangementRun(ResultNode):
    """One run's rearrangement events (D2min): the analysis, the rate (1/(m^3 s)), the fluidity beside it.

    ``sigma0`` and ``delta`` in Pa, ``freq`` in Hz; ``times`` (s) and
    ``rate`` per window as ``units`` says.  A failed run has ``reason`` and
    no analysis; ``threshold`` is absent from summaries of vane_dem before
    it was written, null where no threshold was found.
    """

    name: str
    role: str
    sigma0: Num
    delta: Num
    freq: Num
    dump: str | None
    units: dict[str, str]
    status: str
    threshold: EventThreshold | None = None
    reason: str | None = None
    analysis: EventAnalysis | None = None
    times: list[Num] | None = None
    rate: list[Num] | None = None
    fluidity: RunFluidity | None = None
    correlation: RateFluidityCorrelation | None = None
    correlation_reason: str | None = None
    maps_figure: str | None = None
