"""The drift's time course: strain per period over windows of periods, and the periods that slip (avalanches).

The secular-drift scenario says how the drift sets in: the modulation's
rejuvenation stacks up over a time of order T_obs = sigma_D / delta periods
(the letter's "dynamical stack-up"), so the strain per period grows from
the hold's decaying creep to its steady value.  A drift that is there from
the first periods and stays is another mechanism's signature.  So each run's
drift is measured over windows of periods -- [2, 5), [5, 10), [10, 20),
[20, 40), ... doubling, and the rest of the run as a last window -- as the
least-squares slope of its period-mean strain over the window's periods
(:func:`vane_dem.measure.creep.period_means`): the whole windows inside the
run, and its rest where that holds three periods or more.  Period 0 is the first
period of the modulation; the first two are left out (the load's and the
modulation's own transients).

An *avalanche* is a period whose strain increment is more than
:data:`AVALANCHE_FACTOR` times the run's median absolute increment: a slip,
not the steady drift.  The drift statistics keep them (the drift is the
run's mean strain rate, as the letter measures it); their count per 100
periods says how much of it they carry.

Pure functions; strains dimensionless, times in s, counts in periods.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .creep import period_means

#: window edges in periods since the modulation started; the run's end closes the last window
WINDOW_EDGES = (2, 5, 10, 20, 40, 80, 160, 320, 640, 1280)
#: a window needs this many periods for a slope
MIN_WINDOW = 3
#: a period that strains more than this many median increments is an avalanche
AVALANCHE_FACTOR = 10.0


@dataclass(frozen=True)
class DriftWindow:
    """The drift over periods ``[start, end)`` of a run: strain per period (least squares on period means)."""

    start: int
    end: int
    strain_per_period: float


@dataclass(frozen=True)
class Avalanches:
    """How many of a run's period increments are avalanches (:data:`AVALANCHE_FACTOR`), and out of how many."""

    count: int
    periods: int

    @property
    def per_100(self) -> float:
        return 100.0 * self.count / self.periods if self.periods else math.nan


def window_edges(n: int) -> list[int]:
    """The window edges of a run of ``n`` whole periods: the doubling edges up to ``n``, then ``n``.

    Every whole window of :data:`WINDOW_EDGES` inside the run, so that runs
    of different lengths share them (the statistics over replicas are window
    by window), and the rest of the run as a last window where it holds
    :data:`MIN_WINDOW` periods or more (it is left out otherwise).
    """
    edges = [e for e in WINDOW_EDGES if e <= n]
    if edges and n - edges[-1] >= MIN_WINDOW:
        edges.append(n)
    return edges if len(edges) > 1 else []


def _means(t, gamma, t_start: float, period: float, t_end: float | None) -> np.ndarray:
    return period_means(np.asarray(t, dtype=float), np.asarray(gamma, dtype=float), t_start, period, t_end)[1]


def _windows(m: np.ndarray) -> tuple[DriftWindow, ...]:
    edges = window_edges(len(m))
    out = []
    for a, b in zip(edges, edges[1:]):
        if b - a < MIN_WINDOW:
            continue
        k = np.arange(a, b, dtype=float)
        out.append(DriftWindow(a, b, float(np.polyfit(k, m[a:b], 1)[0])))
    return tuple(out)


def _avalanches(m: np.ndarray) -> Avalanches:
    d = np.diff(m)
    if d.size < 2:
        return Avalanches(0, int(d.size))
    med = float(np.median(np.abs(d)))
    if med <= 0:
        return Avalanches(0, int(d.size))
    return Avalanches(int(np.sum(d > AVALANCHE_FACTOR * med)), int(d.size))


def drift_windows(t, gamma, t_start: float, period: float, t_end: float | None = None) -> tuple[DriftWindow, ...]:
    """The run's strain per period over each window of :func:`window_edges` (empty for a run under 5 periods)."""
    return _windows(_means(t, gamma, t_start, period, t_end))


def avalanches(t, gamma, t_start: float, period: float, t_end: float | None = None) -> Avalanches:
    """The avalanches among a run's period-to-period increments of its period-mean strain."""
    return _avalanches(_means(t, gamma, t_start, period, t_end))


def time_course(t, gamma, t_start: float, period: float,
                t_end: float | None = None) -> tuple[tuple[DriftWindow, ...], Avalanches]:
    """:func:`drift_windows` and :func:`avalanches` of one run, its period means taken once."""
    m = _means(t, gamma, t_start, period, t_end)
    return _windows(m), _avalanches(m)
