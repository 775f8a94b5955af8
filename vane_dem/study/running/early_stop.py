"""Ending a modulated run once its state is decided (``[study] decide_every`` > 0).

A study judges each modulated run against its replica's hold at the same
sigma0 over the run's own window (:func:`vane_dem.study.judging.judge.run_state`:
arrested, drifting with its excess drift known to ``run_target_ci``, flowing, or
undecided).  :class:`DecidedRule` is that same judgement, asked while the run
runs: every ``decide_every`` whole periods of its modulation, on the record
so far, so that a run stops at the first check at which it is decided rather
than at the end of its segment.  Because the rule is the study's own,
applied to exactly the samples the record keeps, the study's judgement of
the stopped record afterwards is the one that stopped it, and a rerun
reuses the record as it is.

Fairness to the hold: the rule reads the hold's *complete* record (the study
runs the holds a wave before the modulated runs they judge) and never judges
a run past the hold's last sample; such a run goes on to its segment's end
and is judged after the wave, against the hold lengthened with it, as
without early stopping.  A hold that ended at rest
(:mod:`vane_dem.study.running.rest`) is the exception: it is not lengthened, and a
run past its end is judged against its strain carried on, the floor's
interval widened (:func:`vane_dem.study.per_replica.analyse.baseline`).

A rule is picklable (it travels with the run to a spawned or Dask worker)
and pure: the run's observer (:class:`vane_dem.dem.observers.StopWhen`) or
a runner calls it.  SI units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Mapping

import numpy as np

from ... import dem, storage
from ...dem.observers import StopWhen
from ...dem.triggers import Grid, Tick
from ...errors import InputError
from ...measure.flow_threshold import at_rest
from ..judging import judge
from ..per_replica.analyse import measure_point
from ..specify.plan import RunSpec
from ..specify.spec import StudySpec


@dataclass(frozen=True)
class DecidedRule:
    """Whether a modulated run is decided, asked every ``spec.decide_every`` whole periods.

    Parameters
    ----------
    run : RunSpec
        The modulated run, at the length it is planned to (its segment's end).
    spec : StudySpec
        Its replica's resolved spec (``run_target``, ``decide_every``).
    hold : str
        Path of the replica's hold record at the run's sigma0.
    waveform : str
        The scene's ``atwood.waveform``.
    """

    run: RunSpec
    spec: StudySpec
    hold: str
    waveform: str

    #: the record's columns the rule reads
    columns = ("time", "sigma", "gamma")

    @property
    def t_start(self) -> float:
        """Start of the run's modulation, s."""
        return dem.drive.modulation_start(self.run.scene)

    def periods(self, t: float) -> int:
        """Whole periods of modulation by time ``t`` (s); negative before the modulation starts."""
        return math.floor((t - self.t_start) * self.run.freq + 1e-9)

    @cached_property
    def trigger(self) -> Grid:
        """Asked at the first sample after every ``decide_every`` whole periods of modulation."""
        every = max(self.spec.decide_every, 1) / self.run.freq
        return Grid(self.t_start + every, every)

    @cached_property
    def hold_record(self) -> storage.Record | None:
        """The hold's record, read once; None unless it is complete (the run is then never stopped)."""
        try:
            rec = storage.read_record(Path(self.hold))
        except (OSError, ValueError, KeyError, InputError):
            return None
        return rec if rec.outcome.complete else None

    def __call__(self, cols: Mapping[str, np.ndarray]) -> str | None:
        """Why the run, recorded so far as ``cols`` (``time`` s, ``sigma`` Pa, ``gamma``), is decided; None if not."""
        hold = self.hold_record
        t = np.asarray(cols["time"], dtype=float)
        if hold is None or not len(t) or (t[-1] > float(hold["time"][-1]) + 1e-12 and not at_rest(hold.status)):
            return None  # no hold over this window: judged after the segment, against the hold lengthened with it
        try:
            point = measure_point(self.run, cols, hold, self.spec, self.waveform)
        except InputError:  # too few whole periods yet for a drift
            return None
        state = judge.run_state(self.spec, point)
        if not judge.decided(state):
            return None
        return f"decided {state.state} after {self.periods(t[-1])} periods"


def first_stop(rule: DecidedRule, cols: Mapping[str, np.ndarray]) -> tuple[int, str] | None:
    """Where a run with the whole record ``cols`` would have stopped under ``rule``: (samples kept, why), or None.

    The run's own observer (:class:`vane_dem.dem.observers.StopWhen`) fed the
    record sample by sample, for a runner that computes a record at once (and
    for tests).
    """
    observer = StopWhen(rule)
    t = np.asarray(cols["time"], dtype=float)
    for i in range(len(t)):
        tick = Tick(done=i + 1, total=len(t), time=float(t[i]), before=float(t[i - 1]) if i else 0.0)
        why = observer.offer(tick, {name: cols[name][i] for name in rule.columns})
        if why:
            return i + 1, why
    return None
