"""Statistics over independent packings: run states, replica-level intervals, paired exponents, the verdict.

A packing is one sample.  The numbers a study quotes are therefore built in
two steps: each run gives its own estimate (a drift with its within-run
interval, a state), and the intervals users read come from the scatter
*between* replicas (bootstrap over replicas, binomial intervals for
fractions).  Exponents come from paired, within-replica comparisons, so the
packing's own strength cancels.  Pure functions of numbers, SI units.

Why a bootstrap over replicas rather than a t-interval: the drift of a
granular packing is far from normal (a few replicas can drift ten times more
than the rest), and the median and the geometric mean are what the letter's
log-log plots compare; :func:`scipy.stats.bootstrap` gives their intervals
without a distributional assumption.  With fewer than three replicas no
interval is claimed: the answer is then ``unresolved``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from scipy import stats

LEVEL = 0.95
MIN_REPLICAS = 3  # fewer give no honest interval from their scatter

#: run states (see :func:`classify_run`)
STATES = ("arrested", "drifting", "flowing", "undecided")
#: verdict statuses (see :func:`judge`)
STATUSES = ("agrees", "disagrees", "unresolved")


@dataclass(frozen=True)
class Interval:
    """An estimate with its confidence interval.

    Attributes
    ----------
    estimate, lo, hi : float
        The value and its interval (NaN where none can be given), in the
        quantity's own units.
    level : float
        Confidence level.
    n : int
        Number of independent samples (replicas, runs) behind it.
    method : str
        How the interval was obtained, in words.
    """

    estimate: float
    lo: float
    hi: float
    level: float = LEVEL
    n: int = 0
    method: str = ""

    @property
    def finite(self) -> bool:
        """True when the estimate and both bounds are finite."""
        return all(math.isfinite(v) for v in (self.estimate, self.lo, self.hi))

    def contains(self, x: float) -> bool:
        """True when ``x`` lies in [lo, hi] (False when the interval is not finite)."""
        return self.finite and self.lo <= x <= self.hi

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _nan(n: int, method: str) -> Interval:
    return Interval(math.nan, math.nan, math.nan, LEVEL, n, method)


def fraction_ci(k: int, n: int, level: float = LEVEL) -> Interval:
    """The fraction k/n with its Wilson score interval (good coverage at small n and at 0 or n).

    ``n = 0`` gives NaN throughout.
    """
    if n <= 0:
        return _nan(0, "no runs")
    ci = stats.binomtest(int(k), int(n)).proportion_ci(confidence_level=level, method="wilson")
    return Interval(k / n, float(ci.low), float(ci.high), level, int(n), "Wilson score interval")


def _bootstrap(values: np.ndarray, statistic, level: float, n_boot: int, seed: int) -> tuple[float, float]:
    if np.ptp(values) == 0:  # every replica the same: no scatter to resample
        v = float(statistic(values))
        return v, v
    res = stats.bootstrap((values,), statistic, confidence_level=level, n_resamples=n_boot, method="percentile",
                          random_state=np.random.default_rng(seed), vectorized=False)
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def replica_median(values: Iterable[float], *, level: float = LEVEL, n_boot: int = 4000, seed: int = 0) -> Interval:
    """Median over replicas with a percentile-bootstrap interval over replicas (NaN below three replicas)."""
    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if len(x) == 0:
        return _nan(0, "no replicas")
    med = float(np.median(x))
    if len(x) < MIN_REPLICAS:
        return Interval(med, math.nan, math.nan, level, len(x), f"median of {len(x)} replicas: too few for an interval")
    lo, hi = _bootstrap(x, np.median, level, n_boot, seed)
    return Interval(med, lo, hi, level, len(x), "median; percentile bootstrap over replicas")


def geometric_mean(values: Iterable[float], *, level: float = LEVEL, n_boot: int = 4000, seed: int = 0) -> Interval:
    """Geometric mean of positive values over replicas, bootstrap interval over replicas (NaN below three)."""
    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if len(x) == 0 or np.any(x <= 0):
        return _nan(len(x), "geometric mean needs positive values")
    lx = np.log(x)
    gm = float(np.exp(lx.mean()))
    if len(x) < MIN_REPLICAS:
        return Interval(gm, math.nan, math.nan, level, len(x), f"geometric mean of {len(x)} replicas: too few")
    lo, hi = _bootstrap(lx, np.mean, level, n_boot, seed)
    return Interval(gm, math.exp(lo), math.exp(hi), level, len(x), "geometric mean; percentile bootstrap over replicas")


def log_slope(x: Sequence[float], y: Sequence[float]) -> float:
    """Least-squares slope of ln y on ln x over the pairs with x, y > 0 (NaN with fewer than two distinct x)."""
    pairs = [(a, b) for a, b in zip(x, y) if a is not None and b is not None and a > 0 and b > 0
             and math.isfinite(a) and math.isfinite(b)]
    lx = np.log([a for a, _ in pairs])
    if len(pairs) < 2 or np.ptp(lx) == 0:
        return math.nan
    ly = np.log([b for _, b in pairs])
    return float(np.polyfit(lx, ly, 1)[0])


def paired_exponent(by_replica: Mapping[Any, tuple[Sequence[float], Sequence[float]]], *, level: float = LEVEL,
                    n_boot: int = 4000, seed: int = 0) -> Interval:
    """An exponent d ln y / d ln x measured within each replica, then pooled over replicas.

    Parameters
    ----------
    by_replica : mapping
        ``{replica: (x values, y values)}``: each replica's own modulation
        points (same packing, different modulation), so the packing's
        strength cancels in its slope.

    Returns
    -------
    Interval
        The mean of the per-replica slopes, with a percentile-bootstrap
        interval over replicas (NaN below three replicas with a slope).
    """
    slopes = [s for s in (log_slope(x, y) for x, y in by_replica.values()) if math.isfinite(s)]
    if not slopes:
        return _nan(0, "no replica with two drifting points")
    est = float(np.mean(slopes))
    if len(slopes) < MIN_REPLICAS:
        return Interval(est, math.nan, math.nan, level, len(slopes),
                        f"mean within-replica slope of {len(slopes)} replicas: too few for an interval")
    lo, hi = _bootstrap(np.asarray(slopes), np.mean, level, n_boot, seed)
    return Interval(est, lo, hi, level, len(slopes), "mean within-replica log-log slope; bootstrap over replicas")


# --------------------------------------------------------------------------
# the state of one run


@dataclass(frozen=True)
class RunState:
    """What one modulated run did.

    Attributes
    ----------
    state : str
        ``arrested`` (its drift is consistent with the same replica's
        unmodulated hold, the noise floor), ``drifting`` (a steady linear
        creep beyond that floor, its interval within the target),
        ``flowing`` (the packing yielded) or ``undecided`` (more periods
        needed).
    excess : Interval
        Drift minus the hold's drift over the same window, 1/s.
    why : str
        One sentence.
    """

    state: str
    excess: Interval
    why: str


def classify_run(drift: float, drift_ci: tuple[float, float], floor: float, floor_ci: tuple[float, float], *,
                 linear: bool, flowed: bool, target: float = 0.3) -> RunState:
    """Classify a modulated run against its own replica's unmodulated hold.

    Parameters
    ----------
    drift, drift_ci : float, (float, float)
        gamma_dot_inf of the modulated run and its within-run interval, 1/s.
    floor, floor_ci : float, (float, float)
        The hold's mean strain rate over the same window and its interval, 1/s.
    linear : bool
        A steady linear-creep window was detected.
    flowed : bool
        The run yielded (stopped on strain, or a runaway).
    target : float
        Largest relative half-width of a drifting run's excess drift.
    """
    half = math.hypot(0.5 * (drift_ci[1] - drift_ci[0]), 0.5 * (floor_ci[1] - floor_ci[0]))
    ex = drift - floor
    excess = Interval(ex, ex - half, ex + half, LEVEL, 1, "modulated minus hold drift, within-run intervals combined")
    if flowed:
        return RunState("flowing", excess, "the packing yielded during the modulation")
    if not all(math.isfinite(v) for v in (drift, floor, half)):
        return RunState("undecided", excess, "no finite drift estimate")
    floor_scale = max(abs(floor), 0.5 * (floor_ci[1] - floor_ci[0]))
    if excess.lo > 0:
        if not linear:
            return RunState("undecided", excess, "drift beyond the hold's but no steady linear creep yet")
        if half > target * ex:
            return RunState("undecided", excess, f"drift resolved but its interval is +-{100 * half / ex:.0f} % "
                                                 f"(target {100 * target:.0f} %)")
        return RunState("drifting", excess, "steady linear creep beyond the unmodulated hold's")
    if excess.hi <= floor_scale:
        return RunState("arrested", excess, "drift consistent with the unmodulated hold (its noise floor)")
    return RunState("undecided", excess, "interval too wide to tell a drift from the hold's noise floor")


# --------------------------------------------------------------------------
# the verdict on one claim


@dataclass(frozen=True)
class Claim:
    """One claim of the letter tested on the DEM (the ``verdict`` entries of ``summary.json``)."""

    name: str
    estimate: float | None
    ci: tuple[float | None, float | None]
    expected: float | None
    status: str
    n_runs: int
    why: str

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["ci"] = list(self.ci)
        return d


def _num(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def judge(name: str, iv: Interval, expected: float, *, tolerance: float, n_runs: int, log: bool = False,
          what: str = "") -> Claim:
    """Compare an interval with the letter's value.

    ``disagrees`` when the interval excludes ``expected``; ``agrees`` when it
    contains it and lies within ``expected +- tolerance`` (``log``: within a
    factor ``exp(tolerance)``), so that agreement means the DEM could have
    told otherwise; ``unresolved`` otherwise (too wide, or no interval).
    """
    label = what or name
    out = dict(name=name, estimate=_num(iv.estimate), ci=(_num(iv.lo), _num(iv.hi)), expected=expected, n_runs=n_runs)
    if not iv.finite:
        return Claim(**out, status="unresolved", why=f"{label}: no interval ({iv.method or 'no data'})")
    if not iv.contains(expected):
        return Claim(**out, status="disagrees",
                     why=f"{label} = {iv.estimate:.3g}, {100 * iv.level:.0f} % CI [{iv.lo:.3g}, {iv.hi:.3g}] "
                         f"excludes {expected:g}")
    lo, hi = ((expected * math.exp(-tolerance), expected * math.exp(tolerance)) if log
              else (expected - tolerance, expected + tolerance))
    if lo <= iv.lo and iv.hi <= hi:
        return Claim(**out, status="agrees", why=f"{label} = {iv.estimate:.3g}, CI [{iv.lo:.3g}, {iv.hi:.3g}] "
                                                 f"contains {expected:g} and lies within [{lo:.3g}, {hi:.3g}]")
    return Claim(**out, status="unresolved",
                 why=f"{label}: CI [{iv.lo:.3g}, {iv.hi:.3g}] contains {expected:g} but is wider than "
                     f"[{lo:.3g}, {hi:.3g}]: more replicas or periods needed")


def judge_no_threshold(fraction: Interval, delta: float) -> Claim:
    """The letter's ``no_threshold`` claim: every delta > 0 drifts, read at the smallest amplitude studied.

    ``agrees`` when most replicas drift there (the Wilson interval of the
    fraction drifting lies above 1/2), ``disagrees`` when most are arrested
    (the interval lies below 1/2: a threshold amplitude), ``unresolved``
    otherwise.
    """
    base = dict(name="no_threshold", estimate=_num(fraction.estimate), ci=(_num(fraction.lo), _num(fraction.hi)),
                expected=None, n_runs=fraction.n)
    if not fraction.finite:
        return Claim(**base, status="unresolved", why="no decided run at the smallest amplitude")
    txt = (f"fraction drifting at the smallest delta = {delta:.3g} Pa: {fraction.estimate:.2f} "
           f"(CI [{fraction.lo:.2f}, {fraction.hi:.2f}], {fraction.n} runs)")
    if fraction.lo > 0.5:
        return Claim(**base, status="agrees", why=txt + ": most replicas drift")
    if fraction.hi < 0.5:
        return Claim(**base, status="disagrees", why=txt + ": most replicas are arrested, a threshold amplitude")
    return Claim(**base, status="unresolved", why=txt + ": too few decided runs to tell")


# --------------------------------------------------------------------------
# the in-phase modulus


@dataclass(frozen=True)
class LockIn:
    """The response at the modulation frequency (fundamental, linear trend removed).

    Attributes
    ----------
    G_storage, G_loss : float
        In-phase and out-of-phase moduli G' = Re(S/E), G'' = Im(S/E), Pa,
        with S and E the complex amplitudes of stress and strain.
    sigma_amplitude : float
        Stress amplitude at f, Pa.
    gamma_amplitude : float
        Strain amplitude at f.
    G_storage_periods : tuple of float
        G' of each whole period on its own (its scatter is the within-run error), Pa.
    n_periods : int
    """

    G_storage: float
    G_loss: float
    sigma_amplitude: float
    gamma_amplitude: float
    G_storage_periods: tuple[float, ...]
    n_periods: int


def _amplitude(t: np.ndarray, y: np.ndarray, w: float) -> complex:
    A = np.column_stack([np.ones_like(t), t - t.mean(), np.sin(w * t), np.cos(w * t)])
    c = np.linalg.lstsq(A, y, rcond=None)[0]
    return complex(c[2], c[3])  # A sin(wt + phi) = A cos(phi) sin(wt) + A sin(phi) cos(wt)


def lock_in(t: np.ndarray, sigma: np.ndarray, gamma: np.ndarray, freq: float, t_from: float,
            t_to: float | None = None) -> LockIn:
    """Lock-in of stress and strain at the modulation frequency ``freq`` (Hz) over whole periods from ``t_from`` (s).

    Returns NaN moduli when fewer than one whole period or four samples per
    period are available.
    """
    t, sigma, gamma = (np.asarray(a, dtype=float) for a in (t, sigma, gamma))
    period = 1.0 / freq
    t_end = t[-1] if t_to is None else min(t_to, t[-1])
    n = int(math.floor((t_end - t_from) / period + 1e-9))
    w = 2 * math.pi * freq
    nan = LockIn(math.nan, math.nan, math.nan, math.nan, (), 0)
    if n < 1:
        return nan
    sel = (t >= t_from) & (t <= t_from + n * period)
    if sel.sum() < 4 * n:
        return nan
    S, E = _amplitude(t[sel], sigma[sel], w), _amplitude(t[sel], gamma[sel], w)
    if E == 0:
        return nan
    Gs = S / E
    per = []
    for k in range(n):
        s = (t >= t_from + k * period) & (t <= t_from + (k + 1) * period)
        if s.sum() >= 4:
            e = _amplitude(t[s], gamma[s], w)
            if e != 0:
                per.append(float((_amplitude(t[s], sigma[s], w) / e).real))
    return LockIn(float(Gs.real), float(Gs.imag), abs(S), abs(E), tuple(per), n)
