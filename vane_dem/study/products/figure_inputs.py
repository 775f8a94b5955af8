"""What the figures over replicas draw, read from the study's typed summary alone.

The figures of :mod:`.replica_figures` draw every classified run (its
replica, point, state and numbers) and every point's fraction drifting.
:func:`figure_inputs` reads them from a :class:`~vane_dem.study.schema.StudySummary`
(``points[*]`` and their ``runs``), so the figures a study writes and the
ones redrawn later from its summary.json are drawn from the same numbers
(``vane_dem.read_study(DIR)`` then :func:`figure_inputs`).  A summary written
before the runs kept their own numbers (vane_dem < 0.3) gives runs without
them: the strain and rate panels draw, the ratio panel says it has no
prediction per run, and the elastic-drift figure is not drawn.
"""

from __future__ import annotations

from dataclasses import dataclass

from ...measure import replicas as rp
from ..judging.verdict import ReplicaRun
from ..schema import StudySummary
# the tree holds an undetermined number as null; the runs hold it as NaN
from .cells import as_float as _nan


@dataclass(frozen=True)
class FigureSpec:
    """How the study names its stresses: sigma0 relative to a threshold (which), delta a fraction of sigma0."""

    relative: bool
    by_sigma_D: bool
    delta_fraction: bool


@dataclass(frozen=True)
class FigurePoint:
    """A point over replicas as the figures name it, and its fraction drifting (Wilson interval)."""

    level: float
    delta_key: float
    freq: float
    fraction_drifting: rp.Interval


@dataclass(frozen=True)
class FigureInputs:
    """The figures' inputs over replicas: the study's naming, every classified run, every point."""

    spec: FigureSpec
    runs: tuple[ReplicaRun, ...]
    points: tuple[FigurePoint, ...]


def figure_inputs(summary: StudySummary) -> FigureInputs:
    """The runs and points over replicas of ``summary``, as the figures of :mod:`.replica_figures` draw them."""
    t = summary.study
    relative = t.sigma0_fraction is not None
    spec = FigureSpec(relative=relative, by_sigma_D=relative and t.sigma0_reference == "sigma_D",
                      delta_fraction=bool(t.delta_fraction))
    runs, points = [], []
    for p in summary.points:
        fd, (lo, hi) = p.fraction_drifting, p.fraction_drifting_ci
        points.append(FigurePoint(p.sigma0_level, p.delta_level, p.freq,
                                  rp.Interval(_nan(fd), _nan(lo), _nan(hi), n=p.states.drifting + p.states.arrested)))
        for r in p.runs:
            excess = rp.Interval(*(_nan(x) for x in r.excess))
            runs.append(ReplicaRun(r.replica, p.sigma0_level, _nan(r.sigma0), p.delta_level, _nan(r.delta), p.freq,
                                   rp.RunState(r.state, excess, r.why), _nan(r.gamma_dot_inf), _nan(r.R_sigma),
                                   r.eta_pred, eta_pred_measured=r.eta_pred_measured, elastic_drift=r.elastic_drift,
                                   elastic_drift_letter=r.elastic_drift_letter, s_factor=r.s_factor))
    # replica by replica, as the study classified them (overlapping markers blend in drawing order)
    runs.sort(key=lambda r: r.replica)
    return FigureInputs(spec, tuple(runs), tuple(points))
