"""When something acts during a driven run: triggers of one kind, each asked with the sample just taken.

A trigger is a pure function of a :class:`Tick` (the sample's index, the
run's planned length, the sample's time and the time of the sample before
it), in the manner of HOOMD-blue's triggers.  Every "when" of a run is one:
when an observer acts (:attr:`vane_dem.dem.observers.Observer.trigger`),
when the record is flushed, when a checkpoint is written, and when a stop
rule is asked (:attr:`vane_dem.dem.observers.StopRule.trigger`: the strain
stop, a study's decided rule, a hold's rest rule).  Two kinds cover them:

* :class:`Periodic` counts samples (every N-th; the checkpoints, the
  record's flushes, the strain stop at every sample);
* :class:`Grid` counts simulated time (the first sample at or after each
  point of a grid in s: a study's checks every few modulation periods or
  every quarter of a rest window).

A trigger keeps no state, so a resumed run fires exactly where an
uninterrupted one does: its first tick's ``before`` is the checkpoint's time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: slack on a grid point, s: a sample this close before it counts as at it (sample and grid times are sums of floats)
_EARLY_S = 1e-12
#: slack on a grid index, in spacings: a time within this of a grid point counts as on it
_ON_GRID = 1e-9


@dataclass(frozen=True)
class Tick:
    """The sample a trigger is asked about.

    Attributes
    ----------
    done : int
        Samples in the record with this one (1-based index).
    total : int
        Samples the run is planned to.
    time : float
        This sample's simulated time, s.
    before : float
        The previous sample's time, s: the run's start (0, or the
        checkpoint's time at a resume) for the first sample it takes.
    """

    done: int
    total: int
    time: float
    before: float


class Trigger:
    """Base of the triggers: whether to act at a :class:`Tick`."""

    def __call__(self, tick: Tick) -> bool:
        raise NotImplementedError


@dataclass(frozen=True)
class Periodic(Trigger):
    """Fires after every ``period``-th sample, counted from t = 0 (``period`` 0: never).

    ``last=False`` keeps it from firing after the run's last sample;
    ``end=True`` makes it fire there whatever the period; ``also`` > 0
    makes it fire after that sample too (before the last).
    """

    period: int = 1
    last: bool = True
    end: bool = False
    also: int = 0

    def __call__(self, tick: Tick) -> bool:
        done, total = tick.done, tick.total
        if done == total:
            return self.end or (self.last and self.period > 0 and done % self.period == 0)
        return (self.period > 0 and done % self.period == 0) or (self.also > 0 and done == self.also)


@dataclass(frozen=True)
class Grid(Trigger):
    """Fires at the first sample at or after ``start`` (s), then at the first at or after each ``spacing`` (s) beyond.

    A sample that jumps over several grid points fires once.
    """

    start: float
    spacing: float

    def __post_init__(self):
        if not (math.isfinite(self.start) and math.isfinite(self.spacing) and self.spacing > 0):
            raise ValueError(f"Grid(start={self.start!r}, spacing={self.spacing!r}): a finite start and a "
                             "positive, finite spacing (s) are needed")

    def index(self, t: float) -> int:
        """Grid points passed by time ``t`` (s): 0 before ``start``, 1 at it, 2 one spacing on, ..."""
        if t < self.start - _EARLY_S:
            return 0
        return 1 + math.floor((t - self.start) / self.spacing + _ON_GRID)

    def __call__(self, tick: Tick) -> bool:
        return self.index(tick.time) > self.index(tick.before)
