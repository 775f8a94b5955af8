"""Ending a hold once its packing is at rest (``[study] rest_strain`` > 0), and the floor beyond its end.

A study's holds (the creep hold of each sigma0, and the flow-threshold
probes) are constant loads.  A packing that has come to rest under a
constant load has nothing left to drive it: with no thermal noise in the
DEM it stays where it is, and running the hold on buys nothing but its
cost.  The letter study's holds show it (``analysis/hold_rest/``): after
the load's ringing their strain stays within 1e-7 to 1e-6 for the rest of
holds up to 1.65 s long.

:class:`RestRule` is the stop rule of such a hold (asked by the run's
observer, :class:`vane_dem.dem.observers.StopWhen`, as a modulated run's
:class:`~vane_dem.study.running.early_stop.DecidedRule` is): once the modulation of
the level's runs has started and ``rest_window`` seconds have passed, the
hold ends at the first check at which its strain has stayed within
``rest_strain`` over the last ``rest_window``.  Its status then says so
(:data:`AT_REST`, read back by :func:`at_rest`).

What a hold at rest stands for beyond its end: a modulated run longer
than its hold is compared with the hold's strain carried on, constant,
from the hold's last sample, and the hold's rate there is known only to
the rest criterion's resolution, :attr:`~vane_dem.study.specify.spec.StudySpec.rest_bound` = ``rest_strain /
rest_window`` (1/s): the floor's interval is widened to at least that
(:func:`vane_dem.study.per_replica.analyse.baseline`).  The run's point says that its
floor was carried on (``ModulatedPoint.baseline_held_to``).  The bound was
checked on the letter study's 40 unmodulated records that ran their whole
length without flowing (24 creep holds and 16 probes, up to 1.65 s, run
before this rule existed; ``analysis/hold_rest/``): with ``rest_window`` =
0.2 s and ``rest_strain`` = 2e-7, 32 of them come to rest, and none moved
faster than 2.4e-7 1/s after its rest point over any later stretch of 0.2 s
or more, within the bound of 1e-6 1/s (with a 0.1 s window and 1e-7 the
bound, 1e-6, is exceeded: 1.8e-6).  A probe carries nothing on beyond its
end -- it is asked only whether it flows -- so ``probe_rest_strain`` and
``probe_rest_window`` may give it a shorter window of its own
(:meth:`StudySpec.rest_rule`): the ``letter`` scene's 1e-7 over 0.1 s, after
which no record moved faster than 1.8e-6 1/s, a strain of a few 1e-6 over
the rest of its hold, six orders below a flow.

Pure and picklable (the rule travels with the run to a worker).  SI units.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Mapping

import numpy as np

from ...dem.triggers import Grid
from ...measure.flow_threshold import at_rest
from ...status import AT_REST
from ..specify.plan import ARREST, PROBE, RunSpec
from ..specify.spec import StudySpec

__all__ = ["AT_REST", "RestRule", "at_rest"]


@dataclass(frozen=True)
class RestRule:
    """Whether a hold's packing is at rest, asked every quarter of ``spec.rest_window``.

    Parameters
    ----------
    t_from : float
        The earliest time (s) the hold may end: the level's modulation start
        plus ``rest_window`` (a hold ends only once it has covered a whole
        window of the modulated runs' time).
    window : float
        ``rest_window``, s.
    strain : float
        ``rest_strain``, the largest range of gamma over the window.
    """

    t_from: float
    window: float
    strain: float

    #: the record's columns the rule reads
    columns = ("time", "gamma")

    @classmethod
    def of(cls, run: RunSpec, spec: StudySpec) -> RestRule:
        """The rule of a hold, or of a probe (loaded and held as the holds are, with its own pair where set).

        A drop probe (:mod:`vane_dem.measure.arrest`) has the probes' pair, counted from its drop.
        """
        strain, window = spec.rest_rule(run.role in (PROBE, ARREST))
        # a drop probe holds its own load from the drop on (its scene's t_w), the others from the modulation's start
        held = run.scene.protocol.t_w if run.role == ARREST else spec.t_w
        if run.role == ARREST:  # asked only whether its flow stopped (StudySpec.arrest_rest_strain)
            strain = max(strain, spec.arrest_rest_strain)
        return cls(run.scene.ramp_time + held + window, window, strain)

    @cached_property
    def trigger(self) -> Grid:
        """Asked at the first sample at or after :attr:`t_from`, then every quarter of the window."""
        return Grid(self.t_from, 0.25 * self.window)

    def __call__(self, cols: Mapping[str, np.ndarray]) -> str | None:
        """Why the hold recorded so far as ``cols`` (``time`` s, ``gamma``) may end; None while it moves."""
        t = np.asarray(cols["time"], dtype=float)
        g = np.asarray(cols["gamma"], dtype=float)
        if not len(t) or t[-1] < self.t_from - 1e-12:
            return None
        last = g[t >= t[-1] - self.window - 1e-12]
        moved = float(np.ptp(last))
        if not moved <= self.strain:
            return None
        return f"{AT_REST}: gamma within {moved:.3g} (<= {self.strain:g}) over the last {self.window:g} s"
