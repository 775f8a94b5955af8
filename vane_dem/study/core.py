"""The study: sigma_Y, creep holds, modulated runs, the fluidity fit and the secular-drift comparison.

A study is a scene with a ``[study]`` table::

    [study]
    sigma0 = [4.0, 7.0]                  # Pa, mean stresses
    points = [[0.5, 100.0], [1.0, 100.0]]  # (delta Pa, frequency Hz) modulation points
    t_w = 0.05                           # s, hold before the modulation (default protocol.t_w)
    modulation_time = 0.25               # s (default protocol.modulation_time)
    threshold_ramp_rate = 1000.0         # Pa/s, the threshold ramp
    threshold_sigma_max = 40.0           # Pa, ceiling of that ramp
    threshold_strain = 0.01              # yield criterion on gamma
    fit_skip = 0.01                      # s after the load left out of the fluidity fit (default t_w / 4)
    events_threshold = 0.05              # D2min event threshold, d^2 (only with sampling.dump_interval > 0)
    events_lag = 2                       # D2min window, dump frames

Runs (each its own process, all from the one prepared packing):

* ``ramp``: a stress ramp up to ``threshold_sigma_max`` stopped at
  ``threshold_strain`` -> sigma_Y (:func:`vane_dem.analysis.threshold.threshold_stress`);
* ``creep_s<sigma0>``: load as the scene's protocol says, then hold for
  ``t_w + modulation_time`` (the same length as the modulated runs);
* ``mod_s<sigma0>_d<delta>_f<freq>``: load, hold ``t_w``, modulate.  The
  tank amplitude is derived from delta: ``z_amp = delta / (r_p rho_w g A
  stress_per_torque)``.

Outputs in DIR: ``runs/<name>.h5`` (the raw records; a record whose status is
``complete`` and whose scene is the one asked for is reused on a rerun, so an
interrupted study resumes), ``csv/<name>.csv``, ``study.h5``,
``summary.json``, ``report.md`` and ``fig_*.png`` (see :mod:`vane_dem.study.report`).
With ``sampling.dump_interval > 0`` every run also writes ``runs/<name>.dump``
(grains only, :func:`vane_dem.analysis.trajectory.dump_command`), and the study adds
the D2min rearrangement rate of each creep / modulated run, its space-time
maps (``fig_events_<name>.png``, ``fig_events_rate.png``) and its correlation
with the fitted fluidity f(t) (``summary.json`` ``rearrangements``).

Parallelism: runs go to a :class:`concurrent.futures.ProcessPoolExecutor`
(spawned processes, one per run: LAMMPS and MPI are initialised per
process) or, with ``scheduler``, to a Dask cluster through
``dask.distributed.Client(address)``; the workers must see the same
filesystem (output folder and packing cache ``$VANE_DEM_CACHE``).
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
import tomllib
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .. import scene as scene_mod
from .. import storage
from ..analysis import creep, fit
from ..analysis import threshold as dem_analysis
from ..dem import drive
from ..errors import InputError, RunError, require_positive
from ..fluidity import theory


# --------------------------------------------------------------------------
# the study specification


@dataclass(frozen=True)
class StudySpec:
    """A validated ``[study]`` table (SI units)."""

    sigma0: tuple[float, ...]
    points: tuple[tuple[float, float], ...]
    t_w: float
    modulation_time: float
    threshold_ramp_rate: float
    threshold_sigma_max: float
    threshold_strain: float
    fit_skip: float = 0.0
    events_threshold: float = 0.05
    events_lag: int = 2

    def as_dict(self) -> dict:
        d = asdict(self)
        d["sigma0"] = list(self.sigma0)
        d["points"] = [list(p) for p in self.points]
        return d


_STUDY_KEYS = ("sigma0", "points", "t_w", "modulation_time", "threshold_ramp_rate", "threshold_sigma_max",
               "threshold_strain", "fit_skip", "events_threshold", "events_lag")


def build_spec(raw: Mapping[str, Any] | None, sc: scene_mod.Scene) -> StudySpec:
    """Validate a raw ``[study]`` table against its scene."""
    if raw is None:
        raise InputError("study", None, "the scene has no [study] table (sigma0 = [...], points = [[delta, freq], ...])")
    if not isinstance(raw, Mapping):
        raise InputError("study", raw, "must be a table")
    for k in raw:
        if k not in _STUDY_KEYS:
            raise InputError(f"study.{k}", raw[k], f"unknown field of [study]; known: {', '.join(_STUDY_KEYS)}")
    s0 = raw.get("sigma0")
    if not isinstance(s0, list) or not s0:
        raise InputError("study.sigma0", s0, "must be a non-empty list of mean stresses in Pa")
    sigma0 = tuple(require_positive(f"study.sigma0[{i}]", v) for i, v in enumerate(s0))
    if len(set(sigma0)) != len(sigma0):
        raise InputError("study.sigma0", s0, "must not repeat a value")
    pts = raw.get("points")
    if not isinstance(pts, list) or not pts or not all(isinstance(p, list) and len(p) == 2 for p in pts):
        raise InputError("study.points", pts, "must be a non-empty list of [delta (Pa), frequency (Hz)] pairs")
    points = tuple((require_positive(f"study.points[{i}][0]", p[0]), require_positive(f"study.points[{i}][1]", p[1])) for i, p in enumerate(pts))
    if len(set(points)) != len(points):
        raise InputError("study.points", pts, "must not repeat a point")
    t_w = require_positive("study.t_w", raw.get("t_w", sc.protocol.t_w), allow_zero=True)
    tm = require_positive("study.modulation_time", raw.get("modulation_time", sc.protocol.modulation_time))
    rr = require_positive("study.threshold_ramp_rate", raw.get("threshold_ramp_rate", 1000.0))
    smax = require_positive("study.threshold_sigma_max", raw.get("threshold_sigma_max", 10.0 * max(sigma0)))
    strain = require_positive("study.threshold_strain", raw.get("threshold_strain", 0.01))
    skip = require_positive("study.fit_skip", raw.get("fit_skip", 0.25 * t_w), allow_zero=True)
    if skip >= t_w + 0.5 * tm:
        raise InputError("study.fit_skip", skip, f"must be shorter than t_w + modulation_time / 2 = {t_w + 0.5 * tm:g} s "
                                                 "(the fit needs the modulated part of the records)")
    for d, f in points:
        if tm * f < 8:
            raise InputError("study.modulation_time", tm, f"holds {tm * f:.3g} periods at {f:g} Hz; the drift estimate "
                                                          f"needs >= 8 whole periods (lengthen it or raise the frequency)")
        if 1.0 / f < 4 * sc.sampling.interval:
            raise InputError("study.points", [d, f], f"period {1 / f:.3g} s is under 4 samples of sampling.interval = "
                                                     f"{sc.sampling.interval:g} s; shorten the interval")
        if d >= min(sigma0):
            raise InputError("study.points", [d, f], f"delta must stay below every sigma0 (min {min(sigma0):g} Pa)")
    if smax <= max(sigma0):
        raise InputError("study.threshold_sigma_max", smax, f"must exceed the largest sigma0 = {max(sigma0):g} Pa")
    ev_thr = require_positive("study.events_threshold", raw.get("events_threshold", 0.05))
    ev_lag = raw.get("events_lag", 2)
    if isinstance(ev_lag, bool) or not isinstance(ev_lag, int) or ev_lag < 1:
        raise InputError("study.events_lag", ev_lag, "must be a whole number of dump frames >= 1")
    return StudySpec(sigma0, points, t_w, tm, rr, smax, strain, skip, ev_thr, ev_lag)


def load_study(name_or_path: str | os.PathLike, overrides: Mapping[str, Any] | None = None):
    """Load a scene with its ``[study]`` table: returns ``(Scene, StudySpec)``.

    ``overrides`` take ``section.field`` keys as :func:`vane_dem.scene.load_scene`
    and ``study.<field>`` keys for the study table.
    """
    path = scene_mod.scene_path(name_or_path)
    try:
        raw = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise InputError("SCENE", str(path), f"not valid TOML ({exc})") from None
    for key, value in (overrides or {}).items():
        scene_mod.apply_override(raw, key, value)
    study_raw = raw.pop("study", None)
    sc = scene_mod.build_scene(raw, name=Path(path).stem)
    return sc, build_spec(study_raw, sc)


# --------------------------------------------------------------------------
# the runs


@dataclass(frozen=True)
class RunSpec:
    """One run of the study: its name, role and scene."""

    name: str
    role: str  # "ramp", "creep", "modulated"
    sigma0: float
    delta: float
    freq: float
    scene: scene_mod.Scene


def _tag(x: float) -> str:
    return f"{x:g}".replace("+", "")


def plan(sc: scene_mod.Scene, spec: StudySpec) -> list[RunSpec]:
    """Every run of the study, validated (an impossible point is refused before anything runs)."""
    runs = [RunSpec("ramp", "ramp", spec.threshold_sigma_max, 0.0, 0.0, scene_mod.with_overrides(sc, {
        "protocol.sigma0": spec.threshold_sigma_max, "protocol.ramp_rate": spec.threshold_ramp_rate,
        "protocol.t_w": 0.0, "protocol.modulation_time": 0.0, "protocol.stop_strain": spec.threshold_strain,
        "atwood.amplitude": 0.0}))]
    for s0 in spec.sigma0:
        runs.append(RunSpec(f"creep_s{_tag(s0)}", "creep", s0, 0.0, 0.0, scene_mod.with_overrides(sc, {
            "protocol.sigma0": s0, "protocol.t_w": spec.t_w + spec.modulation_time, "protocol.modulation_time": 0.0,
            "protocol.stop_strain": 0.0, "atwood.amplitude": 0.0})))
        for d, f in spec.points:
            amp = drive.tank_amplitude(sc, d)
            if amp >= sc.atwood.immersion:
                raise InputError("study.points", [d, f], f"delta = {d:g} Pa needs atwood.amplitude = {amp:.3g} m, beyond "
                                                         f"atwood.immersion = {sc.atwood.immersion:g} m; raise atwood.area "
                                                         f"or atwood.immersion")
            runs.append(RunSpec(f"mod_s{_tag(s0)}_d{_tag(d)}_f{_tag(f)}", "modulated", s0, d, f, scene_mod.with_overrides(sc, {
                "protocol.sigma0": s0, "protocol.t_w": spec.t_w, "protocol.modulation_time": spec.modulation_time,
                "protocol.stop_strain": 0.0, "atwood.amplitude": amp, "atwood.frequency": f})))
    return runs


def _same_scene(rec: storage.Record, sc: scene_mod.Scene) -> bool:
    want = json.loads(storage.to_json(sc.to_dict()))
    return json.dumps(rec.meta.get("scene"), sort_keys=True) == json.dumps(want, sort_keys=True)


def reusable(path: Path, sc: scene_mod.Scene) -> bool:
    """True if ``path`` holds a complete record of exactly this scene."""
    if not path.is_file():
        return False
    try:
        rec = storage.read_record(path)
    except (OSError, ValueError, KeyError):
        return False
    return rec.status.startswith("complete") and _same_scene(rec, sc)


def _run_one(sc: scene_mod.Scene, out: str, packing) -> dict:
    """Worker body: one LAMMPS run in this process. Returns a small status dict (never raises)."""
    from ..dem import engine

    t0 = time.perf_counter()
    try:
        engine.run(sc, out, overwrite=True, packing=packing)
        return {"ok": True, "wall_s": time.perf_counter() - t0, "error": None}
    except Exception as exc:  # the record says "failed: ..." and the study goes on
        return {"ok": False, "wall_s": time.perf_counter() - t0, "error": f"{type(exc).__name__}: {exc}"}


def execute(runs: list[RunSpec], run_dir: Path, packing, *, workers: int | None = None, scheduler: str | None = None,
            progress: bool = True) -> dict[str, dict]:
    """Run what is not already complete; return ``{name: {status, reused, wall_s, error}}``."""
    run_dir.mkdir(parents=True, exist_ok=True)
    info: dict[str, dict] = {}
    todo = []
    for r in runs:
        p = run_dir / f"{r.name}.h5"
        if reusable(p, r.scene):
            info[r.name] = {"reused": True, "ok": True, "wall_s": 0.0, "error": None}
        else:
            todo.append(r)
    if progress:
        sys.stderr.write(f"vane-dem study: {len(runs)} runs, {len(runs) - len(todo)} reused, {len(todo)} to run\n")
    if not todo:
        return info
    from tqdm import tqdm

    bar = tqdm(total=len(todo), desc="runs", file=sys.stderr, disable=not progress, leave=True)

    def done(name, res):
        info[name] = {"reused": False, **res}
        bar.update(1)
        bar.set_postfix_str(f"{name} {'ok' if res['ok'] else 'FAILED'} ({res['wall_s']:.0f} s)")

    try:
        if scheduler:
            from dask.distributed import Client, as_completed as dask_completed

            with Client(scheduler) as client:
                futs = {client.submit(_run_one, r.scene, str(run_dir / f"{r.name}.h5"), packing, pure=False,
                                      key=f"vane-dem-{r.name}-{os.getpid()}-{time.time_ns()}"): r.name for r in todo}
                for fut in dask_completed(futs):
                    done(futs[fut], fut.result())
        else:
            n = max(1, min(workers or os.cpu_count() or 1, len(todo)))
            # spawn: a forked child would inherit the parent's initialised MPI/LAMMPS state
            with ProcessPoolExecutor(max_workers=n, mp_context=get_context("spawn"), max_tasks_per_child=1) as ex:
                futs = {ex.submit(_run_one, r.scene, str(run_dir / f"{r.name}.h5"), packing): r.name for r in todo}
                for fut in as_completed(futs):
                    done(futs[fut], fut.result())
    finally:
        bar.close()
    return info


# --------------------------------------------------------------------------
# analysis


def _val(value, stderr, units, reason=None, **extra) -> dict:
    """A number with its uncertainty; null (with the reason) when not finite."""
    ok = value is not None and math.isfinite(value)
    out = {"value": float(value) if ok else None,
           "stderr": float(stderr) if ok and stderr is not None and math.isfinite(stderr) else None,
           "units": units}
    if not ok:
        out["reason"] = reason or "not determined"
    out.update(extra)
    return out


def _rms_rate(t: np.ndarray, s: np.ndarray, t0: float, t1: float) -> float:
    """RMS of the stress rate between t0 and t1 (Pa/s), from the samples as linearly interpolated."""
    sel = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
    tt, ss = t[sel], s[sel]
    if len(tt) < 3:
        return float("nan")
    rate = np.diff(ss) / np.diff(tt)
    w = np.diff(tt)
    return float(np.sqrt(np.sum(w * rate**2) / np.sum(w)))


def _fine_stress(sc: scene_mod.Scene, t: np.ndarray, sigma: np.ndarray, per_sample: int = 2):
    """The applied stress on a grid finer than the record (the drive law), checked against the record.

    The recorded samples miss the corners of a triangle; LAMMPS applies the
    law at every step, so the law on a fine grid is the stress the grains
    actually felt.  Falls back to the samples if the two disagree.
    """
    tf = np.linspace(t[0], t[-1], (len(t) - 1) * per_sample + 1)
    sf = drive.applied_torque(sc, tf) * sc.stress_per_torque
    check = drive.applied_torque(sc, t) * sc.stress_per_torque
    if np.allclose(check, sigma, rtol=1e-7, atol=1e-9 * max(1.0, float(np.max(np.abs(sigma))))):
        return tf, sf
    return t, sigma


def analyse(sc: scene_mod.Scene, spec: StudySpec, runs: list[RunSpec], run_dir: Path, info: dict) -> dict:
    """Read every complete record, measure drifts, fit the model, predict: the study's results (plain data)."""
    recs: dict[str, storage.Record] = {}
    for r in runs:
        p = run_dir / f"{r.name}.h5"
        if p.is_file():
            try:
                rec = storage.read_record(p)
            except (OSError, ValueError, KeyError):
                continue
            if rec.status.startswith("complete"):
                recs[r.name] = rec
    by_name = {r.name: r for r in runs}
    out: dict[str, Any] = {"records": recs, "runs": runs}

    # (1) the static threshold
    ramp = recs.get("ramp")
    sy = dem_analysis.threshold_stress(ramp, spec.threshold_strain) if ramp is not None else float("nan")
    sy_res = spec.threshold_ramp_rate * sc.sampling.interval
    out["sigma_Y"] = _val(sy, sy_res / math.sqrt(12.0), "Pa",
                          "the threshold ramp failed" if ramp is None else
                          f"gamma never exceeded {spec.threshold_strain} below {spec.threshold_sigma_max} Pa",
                          method=f"stress ramp at {spec.threshold_ramp_rate:g} Pa/s, sigma when gamma > "
                                 f"{spec.threshold_strain:g}; stderr = sampling resolution only")

    # (2) creep holds
    creeps = []
    for r in runs:
        if r.role != "creep" or r.name not in recs:
            continue
        rec = recs[r.name]
        t, g = rec["time"], rec["gamma"]
        t_load = r.scene.ramp_time
        lc = creep.log_creep(t, g, t_load)
        t_m = t_load + spec.t_w
        entry = {"name": r.name, "sigma0": r.sigma0, "log_creep": lc.as_dict(),
                 "gamma_end": float(g[-1]), "gamma_at_modulation_start": float(np.interp(t_m, t, g))}
        creeps.append(entry)
    out["creep"] = creeps

    # (3)-(4) modulated points: the drift and its interval
    points = []
    for r in runs:
        if r.role != "modulated":
            continue
        pt: dict[str, Any] = {"name": r.name, "sigma0": r.sigma0, "delta": r.delta, "freq": r.freq,
                              "R_sigma": theory.r_sigma(r.delta, r.freq), "waveform": sc.atwood.waveform}
        rec = recs.get(r.name)
        if rec is None:
            err = info.get(r.name, {}).get("error") or "no complete record"
            pt.update(status="failed", reason=f"run failed: {err}", gamma_dot_inf=None, gamma_dot_inf_ci=None,
                      eta_dem=None, eta_pred=None, ratio=None)
            points.append(pt)
            continue
        t, g, s = rec["time"], rec["gamma"], rec["sigma"]
        t_m = drive.modulation_start(r.scene)
        t_end = t_m + spec.modulation_time
        de = creep.drift_rate(t, g, t_m, 1.0 / r.freq, t_end=t_end, seed=r.scene.seed)
        n_per = int(math.floor((min(t_end, t[-1]) - t_m) * r.freq + 1e-9))
        sdot = _rms_rate(t, s, t_m, t_m + n_per / r.freq)
        # the same window of the hold without modulation: what logarithmic creep alone gives
        base = None
        cname = f"creep_s{_tag(r.sigma0)}"
        if cname in recs:
            cr = recs[cname]
            try:
                bd = creep.drift_rate(cr["time"], cr["gamma"], de.t_start, 1.0 / r.freq, t_end=de.t_end, detect=False,
                                      seed=r.scene.seed)
                base = {"gamma_dot": bd.gamma_dot_inf, "ci": list(bd.ci)}
            except InputError:
                base = None
        sel = (t >= t_m) & (t <= t_end)
        pt.update(status="complete", drift=de.as_dict(), gamma_dot_inf=de.gamma_dot_inf,
                  gamma_dot_inf_stderr=de.stderr, gamma_dot_inf_ci=list(de.ci), resolved=de.resolved,
                  linear=de.linear, resolution=de.resolution, note=de.note, sigma_dot_rms=sdot,
                  delta_recorded=float(0.5 * np.ptp(s[sel])) if sel.any() else None,
                  creep_baseline=base)
        if de.resolved:
            pt["eta_dem"] = r.sigma0 / de.gamma_dot_inf
            pt["eta_dem_ci"] = [r.sigma0 / de.ci[1], r.sigma0 / de.ci[0]]
            pt["eta_dem_stderr"] = pt["eta_dem"] * de.stderr / de.gamma_dot_inf
        else:
            pt["eta_dem"] = None
            pt["eta_dem_reason"] = de.note
            pt["eta_dem_lower_bound"] = r.sigma0 / de.ci[1] if de.ci[1] > 0 else None
        points.append(pt)

    # (5) the fluidity fit over creep and modulated records together.  The first ``fit_skip`` after the load is
    # left out: a step load rings the vane and the packing (inertia, elastic waves), which the fluidity model --
    # first order in time, no inertia -- cannot follow; fitted through, that transient dominates the residuals
    # and leaves G and a degenerate along G a ~ const.  The fluidity at the window's start is fitted instead,
    # one per sigma0: runs loaded alike from the same packing have the same record until the modulation starts.
    frecs, roles = [], {}
    Gs = []
    for r in runs:
        if r.role == "ramp" or r.name not in recs:
            continue
        rec = recs[r.name]
        t, s, g = rec["time"], rec["sigma"], rec["gamma"]
        t_fit = r.scene.ramp_time + max(spec.fit_skip, sc.sampling.interval * 0.5)
        sel = t >= t_fit
        if sel.sum() < 8:
            continue
        ts, ss = _fine_stress(r.scene, t[sel], s[sel])
        frecs.append(fit.FitRecord(r.name, t[sel], s[sel], g[sel], 0.0, r.role, ts, ss, f0_group=f"s{_tag(r.sigma0)}"))
        roles[r.name] = r.role
        if r.role == "modulated":
            Gs.append(fit.elastic_modulus_guess(t, s, g, drive.modulation_start(r.scene), 1.0 / r.freq))
    Gs = [x for x in Gs if math.isfinite(x) and x > 0]
    G0 = float(np.median(Gs)) if Gs else float(max(spec.sigma0) / max(1e-6, max(abs(c["gamma_end"]) for c in creeps) if creeps else 1e-3))
    sD0 = max(sy if math.isfinite(sy) else 0.0, 1.5 * max(spec.sigma0))
    slopes = {c["sigma0"]: c["log_creep"].get("c1") for c in creeps
              if c["log_creep"].get("c1") is not None and math.isfinite(c["log_creep"]["c1"])}
    fres = None
    t_fit0 = time.perf_counter()
    if frecs:
        try:
            # starting thresholds: just above the largest held stress, sigma_Y, and well above it
            starts = sorted({1.15 * max(spec.sigma0), sD0, 3.0 * sD0})
            fres = fit.fit_multistart(frecs, G0=G0, sigma_D0s=starts, a0s=(None, 3.0), max_nfev=400, creep_slopes=slopes)
        except (InputError, RunError, np.linalg.LinAlgError, ValueError) as exc:
            out["fit_error"] = str(exc)
    out["fit_wall_s"] = time.perf_counter() - t_fit0
    out["fit"] = fres
    out["fit_records"] = frecs
    out["fit_start"] = {"G0": G0, "sigma_D0": sD0, "a0": fres.start.a if fres else None,
                        "G0_from": "in-phase elastic response to the modulation (median over runs)" if Gs else
                                   "sigma0 / creep strain", "sigma_D0_from": "multistart: 1.15 max sigma0, max(sigma_Y, 1.5 max sigma0) and 3x that, each with a0 = auto and 3",
                        "a0_from": "lowest start cost of a grid and of the creep log-slopes "
                                   "(gamma ~ s gamma_c / (a (1 - s^2)) ln t)", "fit_skip_s": spec.fit_skip}
    reason = out.get("fit_error", "no complete creep or modulated record to fit")
    if fres is not None:
        out["G"] = _val(fres.G, fres.stderr["G"], "Pa")
        out["a"] = _val(fres.a, fres.stderr["a"], "1")
        out["r"] = _val(fres.r, fres.stderr["r"], "1")
        out["sigma_D"] = _val(fres.sigma_D, fres.stderr["sigma_D"], "Pa", method="G sqrt(a/r) of the fit")
    else:
        for k, u in (("G", "Pa"), ("a", "1"), ("r", "1"), ("sigma_D", "Pa")):
            out[k] = _val(None, None, u, reason)

    # (6) predictions and ratios
    for pt in points:
        if fres is None or pt.get("status") != "complete" or not (pt.get("sigma_dot_rms") or 0) > 0:
            pt["eta_pred"] = None
            pt["eta_pred_reason"] = reason if fres is None else "no recorded modulation"
            pt["ratio"] = None
            pt["ratio_reason"] = pt["eta_pred_reason"]
            continue
        pred = theory.predict(fres.G, fres.sigma_D, pt["sigma0"], pt["sigma_dot_rms"])
        pt["regime_pred"] = pred.regime
        pt["gamma_dot_inf_pred"] = pred.gamma_dot_inf
        if pred.eta is None:
            pt["eta_pred"] = None
            pt["eta_pred_reason"] = f"sigma0 >= fitted sigma_D = {fres.sigma_D:.4g} Pa: the model predicts flow"
        else:
            pt["eta_pred"] = pred.eta
            pt["eta_pred_stderr"] = pred.eta * _dln_eta_pred(fres, pt["sigma0"], pt["sigma_dot_rms"])
        if pt["eta_pred"] is not None and pt.get("eta_dem") is not None:
            pt["ratio"] = pt["eta_dem"] / pt["eta_pred"]
            rel = math.hypot(pt["eta_dem_stderr"] / pt["eta_dem"], pt["eta_pred_stderr"] / pt["eta_pred"])
            pt["ratio_stderr"] = pt["ratio"] * rel
        else:
            pt["ratio"] = None
            pt["ratio_reason"] = pt.get("eta_dem_reason") or pt.get("eta_pred_reason")
        if pt.get("eta_dem") is not None and fres.sigma_D > pt["sigma0"]:
            pt["eta_star"] = pt["eta_dem"] / math.sqrt(1 - (pt["sigma0"] / fres.sigma_D) ** 2)
        else:
            pt["eta_star"] = None
    out["points"] = points

    # (7) Fig. 3 lines: gamma_dot_inf = slope R_sigma + intercept per sigma0 (weighted)
    lines = {}
    for s0 in spec.sigma0:
        ps = [p for p in points if p["sigma0"] == s0 and p.get("status") == "complete"]
        if len(ps) < 2:
            continue
        x = np.array([p["R_sigma"] for p in ps])
        y = np.array([p["gamma_dot_inf"] for p in ps])
        w = 1.0 / np.maximum(np.array([p["gamma_dot_inf_stderr"] for p in ps]), 1e-300) ** 2
        if len(set(x.tolist())) < 2:
            continue
        A = np.column_stack([x, np.ones_like(x)])
        cov = np.linalg.pinv(A.T @ (A * w[:, None]))
        coef = cov @ (A.T @ (w * y))
        lines[_tag(s0)] = {"sigma0": s0, "slope": float(coef[0]), "slope_stderr": float(math.sqrt(max(cov[0, 0], 0))),
                           "intercept": float(coef[1]), "intercept_stderr": float(math.sqrt(max(cov[1, 1], 0))),
                           "units": {"slope": "1/Pa", "intercept": "1/s"}}
    out["fig3_lines"] = lines

    # (8) rearrangements, where the runs dumped their grains (sampling.dump_interval > 0)
    out["rearrangements"] = analyse_rearrangements(spec, runs, run_dir, recs, fres, frecs)
    return out


def analyse_rearrangements(spec: StudySpec, runs: list[RunSpec], run_dir: Path, recs: dict, fres, frecs) -> list[dict]:
    """D2min rearrangement rate of every creep / modulated run that has a dump, against its fitted fluidity.

    For each run with ``runs/<name>.dump`` (written by the engine when
    ``sampling.dump_interval > 0``): :class:`vane_dem.analysis.rearrangements.Rearrangements`
    over the sheared annulus R0 < r < R, 0 < z < fill height (threshold
    ``events_threshold`` d^2, window ``events_lag`` frames), and
    :func:`vane_dem.analysis.rearrangements.correlate_with_fluidity` of its rate with
    f(t) of the fitted model integrated under that run's stress from the fit
    window's start with the run's fitted initial fluidity.  Returns plain
    entries (the analysis ``results`` object under ``"_results"`` for the
    figures); an empty list when no run dumped.
    """
    out: list[dict] = []
    by_rec = {fr.name: fr for fr in (frecs or [])}
    for r in runs:
        dump = run_dir / f"{r.name}.dump"
        if r.role == "ramp" or r.name not in recs or not dump.is_file() or dump.stat().st_size == 0:
            continue
        from ..analysis import rearrangements as rea
        from ..fluidity import riccati

        entry: dict[str, Any] = {"name": r.name, "role": r.role, "sigma0": r.sigma0, "delta": r.delta,
                                 "freq": r.freq, "dump": f"runs/{dump.name}",
                                 "units": {"times": "s", "rate": "1/(m^3 s)", "f": "1/s", "k": "m^3"}}
        rec = recs[r.name]
        sc = r.scene
        try:
            dt = float(rec.meta["run"]["dt"])
            shell = rea.Shell(r_in=sc.vane.R0, r_out=sc.cell.R, z_lo=0.0, z_hi=sc.fill_height)
            ana = rea.Rearrangements.from_dump(dump, timestep=dt, selection="type 1", diameter=sc.grains.diameter,
                                               shell=shell, lag=spec.events_lag, threshold=spec.events_threshold)
            ana.run()
        except (InputError, ValueError, OSError, KeyError, IndexError) as exc:
            entry.update(status="failed", reason=f"rearrangement analysis failed: {type(exc).__name__}: {exc}")
            out.append(entry)
            continue
        res = ana.results
        entry.update(status="complete", analysis=ana.summary(), times=np.asarray(res.times).tolist(),
                     rate=np.asarray(res.rate).tolist(), _results=res)
        fr = by_rec.get(r.name)
        if fres is None or fr is None:
            entry["correlation"] = None
            entry["correlation_reason"] = "no fitted fluidity for this run"
            out.append(entry)
            continue
        t, _, _ = fr.window()
        tr = riccati.integrate_simple(fres.model, fr.history(), t, fres.f0[r.name])
        f_t, f_v = np.asarray(tr.t), np.asarray(tr.f)
        entry["fluidity"] = {"times": f_t.tolist(), "f": f_v.tolist(), "f0": fres.f0[r.name],
                             "blowup_time": tr.blowup_time}
        try:
            c = rea.correlate_with_fluidity(res.times, res.rate, f_t, f_v, window=res.window)
            entry["correlation"] = c.as_dict()
            if not math.isfinite(c.pearson_r):
                entry["correlation_reason"] = "constant rate or fluidity over the common times: no Pearson r"
        except InputError as exc:
            entry["correlation"] = None
            entry["correlation_reason"] = f"{exc}"
        out.append(entry)
    return out


def _dln_eta_pred(fres: fit.FitResult, sigma0: float, sdot: float) -> float:
    """Standard error of ln eta_pred from the fit covariance (delta method, numerical gradient)."""
    x0 = np.log([fres.G, fres.a, fres.r])

    def ln_eta(x):
        G, a, r = np.exp(x)
        sD = G * math.sqrt(a / r)
        if sigma0 >= sD:
            return float("nan")
        return math.log(G * sD * math.sqrt(1 - (sigma0 / sD) ** 2) / sdot)

    grad = np.zeros(3)
    for i in range(3):
        h = np.zeros(3)
        h[i] = 1e-6
        grad[i] = (ln_eta(x0 + h) - ln_eta(x0 - h)) / 2e-6
    v = float(grad @ fres.cov_log @ grad)
    return math.sqrt(v) if math.isfinite(v) and v >= 0 else float("nan")


# --------------------------------------------------------------------------
# the whole study


def run_study(sc: scene_mod.Scene, spec: StudySpec, out_dir: str | os.PathLike, *, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True) -> dict:
    """Run (or resume) a study and write every product into ``out_dir``.

    Returns
    -------
    dict
        The summary (as written to summary.json).
    """
    from ..dem import engine
    from . import report

    out = Path(out_dir)
    try:
        storage.check_writable(out / "summary.json")
    except OSError as exc:
        raise InputError("--out", str(out), f"cannot write there ({exc})") from None
    runs = plan(sc, spec)
    t0 = time.perf_counter()
    packing = engine.prepare(sc, progress=progress)  # once, in the parent: every run starts from it
    info = execute(runs, out / "runs", packing, workers=workers, scheduler=scheduler, progress=progress)
    t_runs = time.perf_counter() - t0
    res = analyse(sc, spec, runs, out / "runs", info)
    res["info"] = info
    res["timing"] = {"runs_wall_s": t_runs}
    summary = report.write_all(sc, spec, res, out)
    if progress:
        sys.stderr.write(f"vane-dem study: wrote {out / 'report.md'} ({time.perf_counter() - t0:.0f} s)\n")
    return summary
