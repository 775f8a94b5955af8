"""The study's rearrangement stage: D2min events of the runs that dumped grains, against the fitted fluidity.

With ``sampling.dump_interval > 0`` every run also writes ``runs/<name>.dump``
(grains only, :func:`vane_dem.analysis.trajectory.dump_command`); each creep
and modulated run with a dump gets its event rate over the sheared annulus
and that rate's correlation with f(t) of the fitted model.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .. import storage
from ..errors import InputError
from ..fluidity import riccati
from .plan import RAMP, RunSpec
from .results import FitSummary, Rearrangement
from .spec import StudySpec


def _correlate(base: dict, res, fs: FitSummary, run: RunSpec) -> Rearrangement:
    """The rate of a finished analysis against the fitted model's f(t) over that run's fit window."""
    from ..analysis import rearrangements as rea

    fr = next((x for x in fs.records if x.name == run.name), None)
    if fs.result is None or fr is None:
        return Rearrangement(**base, correlation_reason="no fitted fluidity for this run")
    t, _, _ = fr.window()
    f0 = fs.result.f0[run.name]
    tr = riccati.integrate_simple(fs.result.model, fr.history(), t, f0)
    f_t, f_v = np.asarray(tr.t), np.asarray(tr.f)
    try:
        c = rea.correlate_with_fluidity(res.times, res.rate, f_t, f_v, window=res.window)
    except InputError as exc:
        return Rearrangement(**base, fluidity=tr, f0=f0, correlation_reason=f"{exc}")
    why = None if math.isfinite(c.pearson_r) else "constant rate or fluidity over the common times: no Pearson r"
    return Rearrangement(**base, fluidity=tr, f0=f0, correlation=c, correlation_reason=why)


def measure_rearrangement(spec: StudySpec, run: RunSpec, dump: Path, rec: storage.Record,
                          fs: FitSummary) -> Rearrangement:
    """D2min rearrangement rate of one run's dump, and its correlation with the fitted fluidity.

    :class:`vane_dem.analysis.rearrangements.Rearrangements` over the sheared
    annulus R0 < r < R, 0 < z < fill height (threshold ``events_threshold``
    d^2, window ``events_lag`` frames), and
    :func:`vane_dem.analysis.rearrangements.correlate_with_fluidity` of its
    rate with f(t) of the fitted model integrated under that run's stress
    from the fit window's start with the run's fitted initial fluidity.
    """
    from ..analysis import rearrangements as rea

    ident = dict(name=run.name, role=run.role, sigma0=run.sigma0, delta=run.delta, freq=run.freq,
                 dump=f"runs/{dump.name}")
    sc = run.scene
    try:
        dt = float(rec.meta["run"]["dt"])
        shell = rea.Shell(r_in=sc.vane.R0, r_out=sc.cell.R, z_lo=0.0, z_hi=sc.fill_height)
        ana = rea.Rearrangements.from_dump(dump, timestep=dt, selection="type 1", diameter=sc.grains.diameter,
                                           shell=shell, lag=spec.events_lag, threshold=spec.events_threshold)
        ana.run()
    except (InputError, ValueError, OSError, KeyError, IndexError) as exc:
        return Rearrangement(**ident, status="failed",
                             reason=f"rearrangement analysis failed: {type(exc).__name__}: {exc}")
    base = dict(ident, status="complete", results=ana.results, analysis=ana.summary())
    return _correlate(base, ana.results, fs, run)


def measure_rearrangements(spec: StudySpec, runs: list[RunSpec], run_dir: Path, recs: dict[str, storage.Record],
                           fs: FitSummary) -> tuple[Rearrangement, ...]:
    """:func:`measure_rearrangement` of every creep / modulated run with a non-empty dump; empty when none dumped."""
    out = []
    for r in runs:
        dump = run_dir / f"{r.name}.dump"
        if r.role == RAMP or r.name not in recs or not dump.is_file() or dump.stat().st_size == 0:
            continue
        out.append(measure_rearrangement(spec, r, dump, recs[r.name], fs))
    return tuple(out)
