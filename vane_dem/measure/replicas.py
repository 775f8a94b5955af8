"""Statistics over independent packings: run states, replica-level intervals, paired exponents, the verdict.

A packing is one sample.  The numbers a study quotes are therefore built in
two steps: each run gives its own estimate (a drift with its within-run
interval, a state), and the intervals users read come from the scatter
*between* replicas (bootstrap over replicas, binomial intervals for
fractions).  Exponents come from paired, within-replica comparisons, so the
packing's own strength cancels.  Pure functions of numbers, SI units.

Which interval for which statistic, at the few replicas a DEM study affords:

* the **median** gets the distribution-free order-statistic interval (the
  binomial law of how many replicas fall below the true median): its
  coverage is exact whatever the drift's distribution, which is far from
  normal (a few replicas can drift ten times more than the rest);
* **means** (of exponents, of logarithms: the geometric mean) get Student's t
  interval over replicas.  A percentile bootstrap over replicas was the
  first choice, but at 3 to 10 replicas it under-covers badly (measured: a
  nominal 95 % interval of the mean of 6 replicas covered about 85 %),
  because resampling a handful of values cannot show the scatter it has not
  seen; ``tests/test_replicas.py`` checks the coverage of what is used.

With fewer than three replicas no interval is claimed: the answer is then
``unresolved``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from scipy import stats

LEVEL = 0.95
MIN_REPLICAS = 3  # fewer give no honest interval from their scatter

#: run states (decided by :func:`vane_dem.study.judging.judge.run_state`)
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


def _finite(values: Iterable[float]) -> np.ndarray:
    return np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)


def _t_interval(x: np.ndarray, level: float) -> tuple[float, float, float]:
    m = float(np.mean(x))
    half = float(stats.t.ppf(0.5 + level / 2, df=len(x) - 1) * np.std(x, ddof=1) / math.sqrt(len(x)))
    return m, m - half, m + half


def replica_median(values: Iterable[float], *, level: float = LEVEL) -> Interval:
    """Median over replicas with its distribution-free order-statistic interval (NaN below three replicas).

    The interval is [x_(k), x_(n+1-k)] with the largest k whose binomial
    coverage reaches ``level``; below six replicas even [min, max] covers
    less than 95 %, and the interval's :attr:`Interval.level` then says the
    coverage it has (e.g. 0.75 for three replicas).
    """
    x = np.sort(_finite(values))
    n = len(x)
    if n == 0:
        return _nan(0, "no replicas")
    med = float(np.median(x))
    if n < MIN_REPLICAS:
        return Interval(med, math.nan, math.nan, level, n, f"median of {n} replicas: too few for an interval")
    k, cover = 1, 1.0 - 2.0 * stats.binom.cdf(0, n, 0.5)
    while k + 1 <= n // 2 and 1.0 - 2.0 * stats.binom.cdf(k, n, 0.5) >= level:
        k += 1
        cover = 1.0 - 2.0 * stats.binom.cdf(k - 1, n, 0.5)
    return Interval(med, float(x[k - 1]), float(x[n - k]), min(level, cover), n,
                    f"median; order-statistic interval (ranks {k} and {n + 1 - k} of {n} replicas)")


def geometric_mean(values: Iterable[float], *, level: float = LEVEL) -> Interval:
    """Geometric mean of positive values over replicas, Student's t interval of their logarithms (NaN below three)."""
    x = _finite(values)
    if len(x) == 0:
        return _nan(0, "geometric mean of no values")
    if np.any(x <= 0):
        return _nan(len(x), "geometric mean needs positive values")
    lx = np.log(x)
    gm = float(np.exp(lx.mean()))
    if len(x) < MIN_REPLICAS:
        return Interval(gm, math.nan, math.nan, level, len(x), f"geometric mean of {len(x)} replicas: too few")
    _, lo, hi = _t_interval(lx, level)
    return Interval(gm, math.exp(lo), math.exp(hi), level, len(x), "geometric mean; t interval of the logs over replicas")


def replicas_for_width(values: Iterable[float], target: float, *, level: float = LEVEL,
                       most: int = 100_000) -> int | None:
    """Replicas the geometric mean's interval needs to reach a relative half-width, at the scatter seen so far.

    The interval of :func:`geometric_mean` is ``gm * exp(+-h)`` with
    ``h = t(n-1) s / sqrt(n)`` (``s``: the standard deviation of the logs);
    its relative half-width ``(hi - lo) / (2 gm)`` is ``sinh(h)``.  Returns
    the smallest ``n >= 3`` with ``sinh(h) <= target`` when ``s`` is taken
    as the present sample's (a plug-in estimate: with few replicas ``s``
    itself is uncertain by tens of per cent, and ``n`` by twice that).

    Parameters
    ----------
    values : iterable of float
        One positive value per replica (e.g. strain per cycle, dimensionless).
    target : float
        Relative half-width wanted (0.3: +-30 %), > 0.
    most : int
        Search limit; above it None.

    Returns
    -------
    int or None
        None with fewer than :data:`MIN_REPLICAS` positive values (no scatter
        to plan from) or when even ``most`` replicas would not do.
    """
    x = _finite(values)
    if len(x) < MIN_REPLICAS or np.any(x <= 0) or not target > 0:
        return None
    s = float(np.std(np.log(x), ddof=1))
    h = math.asinh(target)
    q = 0.5 + level / 2
    # the normal quantile is below Student's, so z^2 s^2 / h^2 (floored) is never above the answer: step up from it
    n = max(MIN_REPLICAS, int((stats.norm.ppf(q) * s / h) ** 2))
    while stats.t.ppf(q, df=n - 1) * s / math.sqrt(n) > h:
        n += 1
        if n > most:
            return None
    return n


def log_slope(x: Sequence[float], y: Sequence[float]) -> float:
    """Least-squares slope of ln y on ln x over the pairs with x, y > 0 (NaN with fewer than two distinct x)."""
    pairs = [(a, b) for a, b in zip(x, y) if a is not None and b is not None and a > 0 and b > 0
             and math.isfinite(a) and math.isfinite(b)]
    lx = np.log([a for a, _ in pairs])
    if len(pairs) < 2 or np.ptp(lx) == 0:
        return math.nan
    ly = np.log([b for _, b in pairs])
    return float(np.polyfit(lx, ly, 1)[0])


def paired_exponent(by_replica: Mapping[Any, tuple[Sequence[float], Sequence[float]]], *,
                    level: float = LEVEL) -> Interval:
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
        The mean of the per-replica slopes with Student's t interval over
        replicas (NaN below three replicas with a slope).
    """
    slopes = [log_slope(x, y) for x, y in by_replica.values()]
    return replica_mean(slopes, level=level, what="within-replica log-log slope")


def replica_mean(values: Iterable[float], *, level: float = LEVEL, what: str = "value") -> Interval:
    """Mean of one value per replica with Student's t interval over replicas (NaN below three)."""
    x = _finite(values)
    if len(x) == 0:
        return _nan(0, f"no replica with a {what}")
    if len(x) < MIN_REPLICAS:
        return Interval(float(np.mean(x)), math.nan, math.nan, level, len(x),
                        f"mean {what} of {len(x)} replicas: too few for an interval")
    m, lo, hi = _t_interval(x, level)
    return Interval(m, lo, hi, level, len(x), f"mean {what}; t interval over replicas")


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
    """Compare an interval with the letter's value, within a stated tolerance (an equivalence test).

    The letter's claims are leading-order scalings: a drift exponent of 1.02
    measured to +-0.005 does not contradict them, an exponent of 2 does.  So
    the tolerance band ``expected +- tolerance`` (``log``: within a factor
    ``exp(tolerance)``) says what counts as the same: ``agrees`` when the
    whole interval lies inside the band, ``disagrees`` when it lies wholly
    outside it, ``unresolved`` otherwise (it straddles an edge: too wide, or
    no interval).
    """
    label = what or name
    out = dict(name=name, estimate=_num(iv.estimate), ci=(_num(iv.lo), _num(iv.hi)), expected=expected, n_runs=n_runs)
    if not iv.finite:
        return Claim(**out, status="unresolved", why=f"{label}: no interval ({iv.method or 'no data'})")
    lo, hi = ((expected * math.exp(-tolerance), expected * math.exp(tolerance)) if log
              else (expected - tolerance, expected + tolerance))
    txt = f"{label} = {iv.estimate:.3g}, {100 * iv.level:.0f} % CI [{iv.lo:.3g}, {iv.hi:.3g}]"
    if lo <= iv.lo and iv.hi <= hi:
        return Claim(**out, status="agrees", why=f"{txt} lies within [{lo:.3g}, {hi:.3g}] around {expected:g}")
    if iv.hi < lo or iv.lo > hi:
        return Claim(**out, status="disagrees", why=f"{txt} lies beyond [{lo:.3g}, {hi:.3g}] around {expected:g}")
    return Claim(**out, status="unresolved", why=f"{txt} straddles the edge of [{lo:.3g}, {hi:.3g}] around "
                                                 f"{expected:g}: more replicas or periods needed")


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


# --------------------------------------------------------------------------
# a power law across settings, each measured on its own replicas


@dataclass(frozen=True)
class PowerLaw:
    """y = A x^b fitted across settings x, with intervals from each setting's replica scatter.

    Attributes
    ----------
    exponent : Interval
        b.
    at : Interval or None
        A x0^b at the extrapolation point x0 (y's unit), if one was asked.
    x0 : float or None
        That point (x's unit).
    prefactor : float
        A of the fitted line (y's unit at x = 1; NaN without a law).
    means : dict
        Per setting x: the geometric mean of its replicas' y and the number of replicas.
    """

    exponent: Interval
    at: Interval | None
    x0: float | None
    prefactor: float
    means: dict

    def as_dict(self) -> dict[str, Any]:
        return {"exponent": self.exponent.as_dict(), "at": None if self.at is None else self.at.as_dict(),
                "x0": self.x0, "prefactor": self.prefactor, "means": {str(k): v for k, v in self.means.items()}}


def _combination(c: np.ndarray, var: np.ndarray, n: np.ndarray, value: float, level: float, what: str) -> Interval:
    """A linear combination of independent group means, its t interval with Welch-Satterthwaite's degrees of freedom."""
    terms = c**2 * var / n
    se2 = float(terms.sum())
    df = se2**2 / float(np.sum(terms**2 / (n - 1))) if se2 > 0 else math.inf
    half = float(stats.t.ppf(0.5 + level / 2, df)) * math.sqrt(se2) if se2 > 0 else 0.0
    return Interval(value, value - half, value + half, level, int(n.sum()),
                    f"{what}; t interval from the replicas' scatter per setting (Welch-Satterthwaite df {df:.3g})")


def power_law(groups: Mapping[float, Iterable[float]], *, at: float | None = None,
              level: float = LEVEL) -> PowerLaw:
    """A power law across settings (stiffness, size), each setting measured on its own independent replicas.

    Per setting x_i the replicas' ln y give a mean m_i and variance s_i^2
    over n_i replicas; b is the least-squares slope of m_i on ln x_i (each
    setting weighted alike) and ln A x0^b the line's value at ln x0.  Both are
    linear combinations sum c_i m_i of independent means, so their
    variance is sum c_i^2 s_i^2 / n_i, from the scatter *between replicas*
    -- not from the residuals about the line, which with three settings
    have one degree of freedom and would hide the packing scatter -- with
    Student's t at Welch-Satterthwaite's degrees of freedom.  The fit
    assumes the law; with three settings its curvature is not tested.

    Parameters
    ----------
    groups : mapping
        ``{x: replicas' y values}``, x > 0 (e.g. the stiffness number), y > 0
        (non-positive and non-finite values are dropped).
    at : float, optional
        Where to extrapolate (x's unit).
    level : float
        Confidence level.

    Returns
    -------
    PowerLaw
        NaN intervals when fewer than two settings have >= 3 replicas each.
    """
    xs, ms, vs, ns, means = [], [], [], [], {}
    for x, ys in sorted(groups.items()):
        y = _finite(ys)
        y = y[y > 0]
        means[x] = {"geometric_mean": float(np.exp(np.log(y).mean())) if len(y) else math.nan, "n": len(y)}
        if len(y) >= MIN_REPLICAS and x > 0:
            ly = np.log(y)
            xs.append(math.log(x))
            ms.append(float(ly.mean()))
            vs.append(float(np.var(ly, ddof=1)))
            ns.append(len(y))
    if len(xs) < 2:
        return PowerLaw(_nan(sum(ns), f"{len(xs)} setting(s) with >= {MIN_REPLICAS} replicas: no power law"),
                        None if at is None else _nan(sum(ns), "no power law"), at, math.nan, means)
    lx, m, v, n = (np.asarray(a, dtype=float) for a in (xs, ms, vs, ns))
    dx = lx - lx.mean()
    c_slope = dx / float(np.sum(dx**2))
    b = float(c_slope @ m)
    slope = _combination(c_slope, v, n, b, level, "least-squares slope of the replicas' mean ln y on ln x")
    pred = None
    if at is not None:
        c_at = 1.0 / len(lx) + (math.log(at) - lx.mean()) * c_slope
        ln_at = _combination(c_at, v, n, float(c_at @ m), level, f"the line's ln y at x = {at:g}")
        pred = Interval(math.exp(ln_at.estimate), math.exp(ln_at.lo), math.exp(ln_at.hi), level, ln_at.n,
                        ln_at.method.replace("ln y", "y (exp of ln y)"))
    return PowerLaw(slope, pred, at, math.exp(float(m.mean()) - b * float(lx.mean())), means)
