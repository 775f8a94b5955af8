"""The study's rearrangement stage: D2min events of the runs that dumped grains, against the fitted fluidity.

With ``sampling.dump_interval > 0`` every run also writes ``runs/<name>.dump``
(grains only, :func:`vane_dem.measure.trajectory.dump_command`); each creep
and modulated run with a dump gets its event rate over the sheared annulus
and that rate's correlation with f(t) of the fitted model.  The event
threshold is, by default, each sigma0 level's own background: the tail of
the D2min of its unmodulated hold (``study.events_threshold = "hold"``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ... import storage
from ...errors import InputError
from ...fluidity import riccati
from ..specify.plan import CREEP, RAMP, RunSpec
from .results import FitSummary, Rearrangement
from ..specify.spec import HOLD, StudySpec


def _correlate(base: dict, res, fs: FitSummary, run: RunSpec) -> Rearrangement:
    """The rate of a finished analysis against the fitted model's f(t) over that run's fit window."""
    from ...measure import rearrangements as rea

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


def _analyse(spec: StudySpec, run: RunSpec, dump: Path, rec: storage.Record, threshold: float,
             keep_values: bool = False):
    """:class:`~vane_dem.measure.rearrangements.Rearrangements` of one run's dump over the sheared annulus, run."""
    from ...measure import rearrangements as rea

    sc = run.scene
    shell = rea.Shell(r_in=sc.vane.R0, r_out=sc.cell.R, z_lo=0.0, z_hi=sc.fill_height)
    ana = rea.Rearrangements.from_dump(dump, timestep=float(rec.meta["run"]["dt"]), selection="type 1",
                                       diameter=sc.grains.diameter, shell=shell, lag=spec.events_lag,
                                       threshold=threshold, keep_values=keep_values)
    return ana.run()


def hold_threshold(spec: StudySpec, hold: RunSpec, dump: Path, rec: storage.Record) -> dict[str, Any]:
    """The event threshold of one sigma0 level: the D2min its hold exceeds in a share ``events_tail`` of its windows.

    The hold is the same packing at the same load, unmodulated: what its
    grains do after the load (from the load's end plus ``t_w``, where the
    modulated runs' modulation starts) is the background of elastic noise,
    rattlers and creep, and an event is a D2min beyond it
    (:func:`vane_dem.measure.rearrangements.reference_threshold`, in d^2).
    """
    from ...measure import rearrangements as rea

    ana = _analyse(spec, hold, dump, rec, threshold=1.0, keep_values=True)
    t_from = hold.scene.ramp_time + spec.t_w
    thr = rea.reference_threshold(ana.results, diameter=hold.scene.grains.diameter, t_from=t_from,
                                  p=spec.events_tail)
    # the tail's own "basis" (quantile or rounding floor) becomes "set_by": "basis" says where the threshold is from
    return {"basis": HOLD, "reference": hold.name, "set_by": thr.pop("basis")} | thr


def measure_rearrangement(spec: StudySpec, run: RunSpec, dump: Path, rec: storage.Record,
                          fs: FitSummary, threshold: dict[str, Any]) -> Rearrangement:
    """D2min rearrangement rate of one run's dump, and its correlation with the fitted fluidity.

    :class:`vane_dem.measure.rearrangements.Rearrangements` over the sheared
    annulus R0 < r < R, 0 < z < fill height, positions in float64 from the
    dump's text (threshold ``threshold["threshold"]`` d^2: :func:`hold_threshold`
    or the fixed ``events_threshold``; window ``events_lag`` frames), and
    :func:`vane_dem.measure.rearrangements.correlate_with_fluidity` of its
    rate with f(t) of the fitted model integrated under that run's stress
    from the fit window's start with the run's fitted initial fluidity.
    """
    ident = dict(name=run.name, role=run.role, sigma0=run.sigma0, delta=run.delta, freq=run.freq,
                 dump=f"runs/{dump.name}", threshold=threshold)
    try:
        ana = _analyse(spec, run, dump, rec, threshold["threshold"])
    except (InputError, ValueError, OSError, KeyError, IndexError) as exc:
        return Rearrangement(**ident, status="failed",
                             reason=f"rearrangement analysis failed: {type(exc).__name__}: {exc}")
    base = dict(ident, status="complete", results=ana.results, analysis=ana.summary())
    return _correlate(base, ana.results, fs, run)


def measure_rearrangements(spec: StudySpec, runs: list[RunSpec], run_dir: Path, recs: dict[str, storage.Record],
                           fs: FitSummary) -> tuple[Rearrangement, ...]:
    """:func:`measure_rearrangement` of every creep / modulated run with a non-empty dump; empty when none dumped.

    With ``events_threshold = "hold"`` each sigma0 level's threshold comes
    from its hold (:func:`hold_threshold`); a level whose hold has no usable
    dump reports each of its runs as failed, with the reason.
    """
    def dump_of(r: RunSpec) -> Path | None:
        d = run_dir / f"{r.name}.dump"
        ok = r.role != RAMP and r.name in recs and d.is_file() and d.stat().st_size > 0
        return d if ok else None

    todo = [(r, d) for r in runs if (d := dump_of(r)) is not None]
    thresholds: dict[float, dict[str, Any] | str] = {}
    if spec.events_threshold == HOLD:
        for r, d in todo:
            if r.role == CREEP:
                try:
                    thresholds[r.sigma0] = hold_threshold(spec, r, d, recs[r.name])
                except (InputError, ValueError, OSError, KeyError, IndexError) as exc:
                    thresholds[r.sigma0] = f"no threshold from the hold {r.name}: {type(exc).__name__}: {exc}"
    out = []
    for r, d in todo:
        thr = ({"basis": "fixed", "threshold": float(spec.events_threshold)} if spec.events_threshold != HOLD
               else thresholds.get(r.sigma0, "no threshold: the hold at this sigma0 has no grain dump"))
        if isinstance(thr, str):
            out.append(Rearrangement(name=r.name, role=r.role, sigma0=r.sigma0, delta=r.delta, freq=r.freq,
                                     dump=f"runs/{d.name}", status="failed", reason=thr))
            continue
        out.append(measure_rearrangement(spec, r, d, recs[r.name], fs, thr))
    return tuple(out)
