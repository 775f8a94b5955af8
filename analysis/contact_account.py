"""What carries the drift: the contact account of the strain per period, with the controls that could refute it.

On the `threshold` study's packings (its first ``--replicas``), at s = sigma0 / sigma_D_arrest of each
replica's own measured threshold (``--levels``, read from the kept threshold summary), every modulated run
is observed (``sampling.contacts_from/to``: positions every sample, the contacts' elastic forces once a
period, from a copy of each checkpoint's state; the run is its unobserved twin bit for bit).  Per run:

* ``x_contact``: the torque-carrying share of the annulus's contact stress that the tangential law's
  rescaling removes per period, times the vane's stress, over delta
  (:mod:`vane_dem.measure.contact_account`): the elastic drift the rule alone forces;
* ``x_measured``: the run's strain per period over the same window (period means, a straight line) less
  its hold's over the same window (the excess the modulation makes), times the run's own lock-in
  modulus G' there over delta;
* the run's state against its hold, as a study judges it (:func:`vane_dem.study.judging.judge.run_state`).

Controls, on the same packings at the same absolute sigma0 and delta (their own ramp and hold):
``mindlin_force`` (``run_contact.tangential = mindlin/force``: no rescaling, predicted loss 0 by
construction), ``no_sliding`` (``run_contact.friction = 1000``: the rescaled law, no contact can slide)
and the fourth cell ``mindlin_force_no_sliding`` (neither).
Each as a paired ratio of its strain per period to the default law's, with its interval over replicas.
One run (replica 0, the top level, 0.12) is observed again at 4x finer sampling: the sampled loss against
the number of phases per period.

Usage (records under ``--work``, products under ``--out``; rerun to resume)::

    VANE_DEM_CACHE=<cache> python analysis/contact_account.py --work contact_work --out analysis/contact_account

Every DEM number: ``grains.tangential = mindlin_rescale/force`` unless the variant says otherwise.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

import outputs
from vane_dem import dem, storage
from vane_dem import scene as scene_mod
from vane_dem.measure import contact_account as ca
from vane_dem.measure.creep import period_means
from vane_dem.measure.replicas import geometric_mean, judge, lock_in, replica_mean, replica_median
from vane_dem.study.judging import judge as study_judge
from vane_dem.study.per_replica.analyse import carried_on, measure_point
from vane_dem.study.running.execute import Job, Start, execute_jobs, record_path
from vane_dem.study.specify.plan import CREEP, MODULATED, RunSpec, creep_name, fork_sample, plan_runs
from vane_dem.study.running.lengths import adopt_lengths
from vane_dem.study.running.rest import RestRule
from vane_dem.study.products.summary import finite_or_none
from vane_dem.study.replicated import replica_seed
from vane_dem.study.running.runner import LammpsRunner
from vane_dem.study.specify.spec import StudySpec, load_study, resolve
from vane_dem.dem.fork import Fork

#: the law under test and the two controls: run_contact overrides
VARIANTS = {"rescale": {}, "mindlin_force": {"run_contact.tangential": "mindlin/force"},
            "no_sliding": {"run_contact.friction": 1000.0},
            # the fourth cell: neither carrier; what drifts here is neither the rule nor sliding
            "mindlin_force_no_sliding": {"run_contact.tangential": "mindlin/force", "run_contact.friction": 1000.0}}
#: variants without the rescaling rule: their predicted loss is 0 by construction
UNRESCALED = ("mindlin_force", "mindlin_force_no_sliding")
#: variants whose runs are observed: those with the rule (the others' predicted loss is 0 by construction)
OBSERVED = tuple(v for v in VARIANTS if v not in UNRESCALED)
#: the claim's band: measured over predicted within a factor 2
FACTOR = 2.0


@dataclass(frozen=True)
class Planned:
    variant: str
    replica: int
    run: RunSpec
    job: Job
    spec: StudySpec


def _observed(run: RunSpec, periods: int, skip: int, finer: int = 1) -> RunSpec:
    """The modulated run, ``periods`` long without early stop, observed from period ``skip`` to its end."""
    sc = run.scene
    t_m = dem.drive.modulation_start(sc)
    over = {"protocol.modulation_time": periods / run.freq, "numerics.checkpoint_interval": 1.0 / run.freq,
            "sampling.contacts_from": t_m + skip / run.freq, "sampling.contacts_to": t_m + periods / run.freq}
    name = run.name
    if finer > 1:
        over["sampling.interval"] = sc.sampling.interval / finer
        name = f"{run.name}_fine{finer}"
    return replace(run, name=name, scene=scene_mod.with_overrides(sc, over), full_length=True)


def plan(args, thr: dict) -> list[Planned]:
    """Every run: per variant and replica, the holds at the levels and the observed modulated runs."""
    sc0, spec = load_study("threshold")
    reps = {r["index"]: r for r in thr["replica_list"]}
    runner = LammpsRunner()
    out: list[Planned] = []
    for k in range(args.replicas):
        ref = reps[k].get("sigma_D_arrest")
        if ref is None:
            print(f"replica {k}: no sigma_D_arrest in the threshold summary: left out")
            continue
        sck = scene_mod.with_overrides(sc0, {"seed": replica_seed(sc0.seed, k)})
        packing = runner.prepare(sck)
        mine = resolve(spec, float(ref))
        runs = plan_runs(sck, mine)
        levels = {lv: lv * float(ref) for lv in args.levels}
        for variant, over in VARIANTS.items():
            run_dir = Path(args.work) / variant / f"r{k:02d}" / "runs"
            for lv, s0 in levels.items():
                hold = next(r for r in runs if r.role == CREEP and math.isclose(r.sigma0, s0, rel_tol=1e-12))
                # as long as its observed runs (a study lengthens a hold so), or the longer record already there
                t_w = max(hold.scene.protocol.t_w, mine.t_w + args.periods / args.freq)
                hold = replace(hold, scene=scene_mod.with_overrides(hold.scene, {**over, "protocol.t_w": t_w}))
                hold = adopt_lengths([hold], mine, run_dir)[0]
                n = fork_sample(hold, mine)
                stop = RestRule.of(hold, mine) if mine.rests else None
                out.append(Planned(variant, k, hold, Job(f"{variant}/r{k:02d}/{hold.name}", hold,
                                                         record_path(run_dir, hold), packing, stop,
                                                         Start(branch_at=n)), mine))
                for r in runs:
                    if r.role != MODULATED or not math.isclose(r.sigma0, s0, rel_tol=1e-12):
                        continue
                    wanted = (r.delta_key == args.delta) or (lv == args.extra_level and r.delta_key == args.extra_delta
                                                             and variant == "rescale")
                    if not wanted or r.freq != args.freq:
                        continue
                    base = replace(r, scene=scene_mod.with_overrides(r.scene, over))
                    obs = _observed(base, args.periods, args.skip) if variant in OBSERVED else replace(
                        base, scene=scene_mod.with_overrides(base.scene, {
                            "protocol.modulation_time": args.periods / r.freq}), full_length=True)
                    fork = Start(fork=Fork(str(record_path(run_dir, hold)), n))
                    out.append(Planned(variant, k, obs, Job(f"{variant}/r{k:02d}/{obs.name}", obs,
                                                            record_path(run_dir, obs), packing, None, fork), mine))
                    if variant == "rescale" and k == 0 and lv == max(args.levels) and r.delta_key == args.delta:
                        fine = _observed(base, args.periods, args.skip, finer=args.finer)
                        out.append(Planned(variant, k, fine, Job(f"{variant}/r{k:02d}/{fine.name}", fine,
                                                                 record_path(run_dir, fine), packing, None, None),
                                           mine))
    return out


def _window(run: RunSpec, skip: int, periods: int) -> tuple[float, float]:
    """The observation window of a modulated run, periods [skip, periods) of its modulation, s."""
    t_m = dem.drive.modulation_start(run.scene)
    return t_m + skip / run.freq, t_m + periods / run.freq


def _slope_per_period(t: np.ndarray, gamma: np.ndarray, t0: float, t1: float, freq: float) -> float:
    """Strain per period over [t0, t1]: a straight line through the period means (NaN under 3 periods)."""
    _, m = period_means(t, gamma, t0, 1.0 / freq, t1)
    return float(np.polyfit(np.arange(len(m), dtype=float), m, 1)[0]) if len(m) >= 3 else math.nan


def _hold_per_period(hold: storage.Record | None, t0: float, t1: float, freq: float, dt: float) -> float:
    """The hold's own creep over the window, strain per period, its strain carried on where it came to rest
    before the window's end (as the study judges it, :func:`vane_dem.study.per_replica.analyse.carried_on`); NaN without a
    hold or with one that ended early otherwise."""
    if hold is None:
        return math.nan
    t, g, _ = carried_on(hold, t1, dt)
    return _slope_per_period(t, g, t0, t1, freq) if t[-1] >= t1 - 0.5 * dt else math.nan


def _annulus(sc: scene_mod.Scene, rec: storage.Record) -> ca.Annulus:
    zc = float(rec.meta["packing"]["vane_center_z"])
    return ca.Annulus(sc.vane.R0, sc.cell.R, zc - sc.vane.H0 / 2, zc + sc.vane.H0 / 2)


def measure(p: Planned, rec: storage.Record, args, holds: dict) -> dict:
    """One modulated run's numbers (SI): its drift, its state, and where observed, the contact account."""
    sc = p.run.scene
    t0, t1 = _window(p.run, args.skip, args.periods)
    hold = holds.get((p.variant, p.replica, creep_name(p.run.sigma0)))
    spp = _slope_per_period(rec["time"], rec["gamma"], t0, t1, p.run.freq)
    base = _hold_per_period(hold, t0, t1, p.run.freq, sc.sampling.interval)
    excess = spp - base if math.isfinite(base) else math.nan
    G = float(lock_in(rec["time"], rec["sigma"], rec["gamma"], p.run.freq, t0, t1).G_storage)
    row = {"variant": p.variant, "replica": p.replica, "name": p.run.name, "sigma0": p.run.sigma0,
           "delta": p.run.delta, "delta_fraction": p.run.delta_key, "freq": p.run.freq,
           "level": p.run.level, "status": rec.status, "window_s": [t0, t1], "strain_per_period_run": spp,
           "strain_per_period_hold": base, "strain_per_period": excess, "G_lockin": G,
           "x_measured": excess * G / p.run.delta if math.isfinite(excess) else None}
    point = measure_point(p.run, rec, hold, p.spec, sc.atwood.waveform)
    state = study_judge.run_state(p.spec, point)
    row.update(state=state.state, state_why=state.why,
               gamma_dot_inf=point.drift.gamma_dot_inf if point.drift is not None else None)
    log_path = storage.contact_log_path(p.job.path)
    if p.variant in UNRESCALED:
        row.update(x_contact=0.0, x_contact_why="mindlin/force does not rescale: its loss is 0 by construction")
    elif log_path.is_file():
        log = storage.read_contact_log(log_path)
        ann = _annulus(sc, rec)

        def sigma(t):
            return float(np.interp(t, rec["time"], rec["sigma"]))

        per_period = round(1.0 / (p.run.freq * sc.sampling.interval))
        strides = sorted({1, *(s for s in (4, 5, 16, 20) if per_period % s == 0 and per_period // s >= 4)})
        losses = ca.account(log, ann, sigma, p.run.freq)  # every sample: the account's own estimate
        by = {per_period: ca.contact_drift(losses, p.run.delta)}
        for s in strides[1:]:  # coarser: how far the estimate is from converged in phases per period
            by[per_period // s] = ca.contact_drift(ca.account(log, ann, sigma, p.run.freq, stride=s), p.run.delta)
        row.update(_checks(log, rec, sc))
        row.update(x_contact=by[per_period], x_contact_by_phases={str(k): v for k, v in sorted(by.items())},
                   loss_per_period=float(np.mean([q.loss for q in losses])) if losses else None,
                   annulus_carries=float(np.mean([q.carried for q in losses])) if losses else None,
                   annulus_contacts=int(np.mean([q.contacts for q in losses])) if losses else None,
                   readings=len(log.forces), intervals=len(losses))
    return row


def _checks(log, rec: storage.Record, sc: scene_mod.Scene) -> dict:
    """At each force reading: the contacts' torque on the vane against the record's, and sigma_r_theta(r).

    The record's ``torque_contact`` is a mean over the sample's interval, so
    under modulation the two differ by what the vane's acceleration takes
    (the hold's check, within 1 %, is ``tests/test_contact_observer.py``).
    The profile is over the vane's height, in shells of half a grain
    diameter, beside T / (2 pi r^2 H0) of the vane's stress at the reading.
    """
    where = {int(s): k for k, s in enumerate(log.sample)}
    dev, prof, shells = [], [], []
    ann = _annulus(sc, rec)
    d = sc.grains.diameter
    radii = np.arange(sc.vane.R0 - d, sc.cell.R - 0.49 * d, d / 4)
    edges = np.arange(sc.vane.R0, sc.cell.R + 1e-12, d)
    band = ann.z_hi - ann.z_lo
    for s, t, f in log.forces:
        x = log.positions[where[s]]
        force = f.tangential + f.normal
        torque = ca.vane_torque(x, log.radius, log.types, f.pairs, force)
        recorded = float(rec["torque_contact"][s - 1])
        dev.append(abs(torque - recorded) / abs(recorded))
        prof.append(ca.transmitted_torque(x, log.radius, f.pairs, force, radii, ann.z_lo, ann.z_hi)
                    / (2 * math.pi * radii**2 * band))
        c = ca.contact_points(x, log.radius, f.pairs)
        shells.append(ca.shear_profile(c, ca.shear_moments(c, f.branch, force), edges, ann.z_lo, ann.z_hi))
    T = float(np.mean(rec["torque_applied"][[s - 1 for s, _, _ in log.forces]]))
    return {"torque_check_max_rel": float(max(dev)) if dev else None,
            "torque_check_median_rel": float(np.median(dev)) if dev else None,
            "shear_profile": {"r": radii.tolist(), "sigma_r_theta": np.mean(prof, axis=0).tolist() if prof else None,
                              "vane_stress_at_r": (T / (2 * math.pi * radii**2 * sc.vane.H0)).tolist(),
                              "shell_r": (0.5 * (edges[1:] + edges[:-1])).tolist(),
                              "shell_sigma_r_theta": np.mean(shells, axis=0).tolist() if shells else None,
                              "method": "sigma_r_theta: the torque the contacts carry across the cylinder of "
                                        "radius r over the vane's height, over 2 pi r^2 H0 (mean over the run's "
                                        "force readings); shell_*: Love-Weber volume averages in shells of one "
                                        "grain diameter",
                              "units": {"r": "m", "sigma_r_theta": "Pa", "vane_stress_at_r": "Pa", "shell_r": "m",
                                        "shell_sigma_r_theta": "Pa"}}}


def _claim_rows(rows: list[dict]) -> list[dict]:
    """The default law's observed runs at the main amplitude, one per (replica, level), with both x."""
    return [r for r in rows if r["variant"] == "rescale" and "_fine" not in r["name"] and r.get("x_contact")]


def over_replicas(rows: list[dict], args) -> dict:
    """contact_drift per point, the claim contact_account, the controls' paired ratios (intervals over replicas)."""
    points = {}
    main = _claim_rows(rows)
    for key in sorted({(r["level"], r["delta_fraction"]) for r in main}):
        sel = [r for r in main if (r["level"], r["delta_fraction"]) == key]
        xc = [r["x_contact"] for r in sel]
        xm = [r["x_measured"] for r in sel if r["x_measured"] is not None]
        ratio = [r["x_measured"] / r["x_contact"] for r in sel if r["x_measured"] and r["x_measured"] > 0
                 and r["x_contact"] > 0]
        points[f"s{key[0]:g}_d{key[1]:g}"] = {
            "s": key[0], "delta_fraction": key[1], "replicas": len(sel),
            "states": {st: sum(r["state"] == st for r in sel) for st in ("drifting", "arrested", "undecided",
                                                                        "flowing")},
            "contact_drift": (geometric_mean(xc) if all(x > 0 for x in xc) else replica_median(xc)).as_dict(),
            "x_measured": geometric_mean(xm).as_dict() if xm and all(x > 0 for x in xm) else replica_mean(xm).as_dict(),
            "runs_without_excess": sum(1 for r in sel if not (r["x_measured"] and r["x_measured"] > 0)),
            "runs_with_nonpositive_prediction": sum(1 for r in sel if r["x_contact"] <= 0),
            "measured_over_predicted": geometric_mean(ratio).as_dict()}
    # the drift's statistics over the runs that drift beyond their hold (an arrested run has no drift to account
    # for): a run whose excess over its hold is not positive is counted, not averaged
    per_rep, left_out = {}, []
    for r in main:
        if r["delta_fraction"] != args.delta:
            continue
        if r["x_measured"] is not None and r["x_measured"] > 0 and r["x_contact"] > 0:
            per_rep.setdefault(r["replica"], []).append(r["x_measured"] / r["x_contact"])
        else:  # no excess over the hold, or a rescaling that on balance removed stress against the torque
            left_out.append(f"r{r['replica']:02d} s{r['level']:g}")
    iv = geometric_mean([float(np.exp(np.mean(np.log(v)))) for v in per_rep.values()])
    claim = judge("contact_account", iv, 1.0, tolerance=math.log(FACTOR), log=True, n_runs=sum(map(len, per_rep.values())),
                  what="measured over predicted elastic drift (geometric mean over each replica's levels)")
    claim = {**claim.as_dict(), "runs_left_out": left_out,
             "left_out_why": "no excess over the hold, or a non-positive predicted loss (no ratio of the two)"}
    # the same over the runs the study's judge calls drifting (the others are undecided within 10 periods)
    drifting = {}
    for r in main:
        if r["delta_fraction"] == args.delta and r["state"] == "drifting" and r["x_contact"] > 0 \
                and r["x_measured"] and r["x_measured"] > 0:
            drifting.setdefault(r["replica"], []).append(r["x_measured"] / r["x_contact"])
    only = geometric_mean([float(np.exp(np.mean(np.log(v)))) for v in drifting.values()])
    claim["drifting_only"] = {**only.as_dict(), "runs": sum(map(len, drifting.values()))}
    controls = {}
    base = {(r["replica"], r["level"]): r for r in rows if r["variant"] == "rescale" and r["delta_fraction"] == args.delta
            and "_fine" not in r["name"]}
    for variant in ("mindlin_force", "no_sliding", "mindlin_force_no_sliding"):
        by_level = {}
        for lv in args.levels:
            ratios = [r["strain_per_period"] / base[(r["replica"], lv)]["strain_per_period"] for r in rows
                      if r["variant"] == variant and r["level"] == lv and (r["replica"], lv) in base
                      and base[(r["replica"], lv)]["strain_per_period"] > 0]
            mean = (geometric_mean(ratios) if ratios and all(x > 0 for x in ratios)
                    else replica_mean(ratios, what="paired ratio"))
            by_level[f"s{lv:g}"] = {"ratios": ratios, "mean": mean.as_dict(),
                                    "states": {st: sum(r["state"] == st for r in rows if r["variant"] == variant
                                                       and r["level"] == lv) for st in ("drifting", "arrested",
                                                                                       "undecided", "flowing")}}
            if variant == "no_sliding":  # the account's own paired ratio: a prediction of the measured one
                by = {(r["replica"], r["level"]): r for r in main if r["delta_fraction"] == args.delta}
                pr = [r["x_contact"] / by[(r["replica"], lv)]["x_contact"] for r in rows
                      if r["variant"] == variant and r["level"] == lv and (r["replica"], lv) in by
                      and r.get("x_contact") and r["x_contact"] > 0 and by[(r["replica"], lv)]["x_contact"] > 0]
                by_level[f"s{lv:g}"]["predicted_ratio"] = (geometric_mean(pr) if pr else replica_mean(pr)).as_dict()
                pred = [r["x_measured"] / r["x_contact"] for r in rows if r["variant"] == variant and r["level"] == lv
                        and r.get("x_contact") and r["x_contact"] > 0 and r["x_measured"]]
                by_level[f"s{lv:g}"]["measured_over_predicted"] = (geometric_mean(pred).as_dict()
                                                                   if pred and all(x > 0 for x in pred) else
                                                                   replica_mean(pred).as_dict())
        controls[variant] = by_level
    fine = [r for r in rows if "_fine" in r["name"]]
    return {"contact_account": claim, "contact_drift": points, "controls": controls,
            "phases_convergence": fine[0].get("x_contact_by_phases") if fine else None}


def run(args) -> list[Planned]:
    thr = json.loads(Path(args.threshold).read_text())
    planned = plan(args, thr)
    holds = [p.job for p in planned if p.run.role == CREEP]
    mods = [p.job for p in planned if p.run.role != CREEP]
    t0 = time.perf_counter()
    info = execute_jobs(holds, LammpsRunner(), workers=args.workers)
    info.update(execute_jobs(mods, LammpsRunner(), workers=args.workers))
    failed = {k: v.error for k, v in info.items() if not v.ok}
    print(f"runs: {len(info)} ({len(failed)} failed) in {time.perf_counter() - t0:.0f} s")
    for k, why in failed.items():
        print(f"  {k}: {why}")
    return planned


def analyse(args, planned: list[Planned]) -> dict:
    recs = {id(p): storage.read_record(p.job.path) for p in planned if p.job.path.is_file()}
    holds = {(p.variant, p.replica, p.run.name): recs[id(p)] for p in planned
             if p.run.role == CREEP and id(p) in recs and recs[id(p)].outcome.complete}
    rows = [measure(p, recs[id(p)], args, holds) for p in planned
            if p.run.role != CREEP and id(p) in recs and recs[id(p)].outcome.complete]
    cost = sum(float(r["wall_time"][-1]) for r in recs.values())
    summary = {"grains.tangential": "mindlin_rescale/force (the controls: their run_contact)", "units_system": "SI",
               "scene": "threshold", "replicas": sorted({r["replica"] for r in rows}), "levels": list(args.levels),
               "window_periods": [args.skip, args.periods], "runs": rows, **over_replicas(rows, args),
               "records_wall_s": cost}
    return summary


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--threshold", default=str(Path(__file__).parent / "threshold" / "summary.json"),
                    help="the kept threshold study's summary.json (each replica's sigma_D_arrest)")
    ap.add_argument("--work", required=True, help="folder of the records (resumed when run again)")
    ap.add_argument("--out", required=True, help="folder of the products")
    ap.add_argument("--replicas", type=int, default=4)
    ap.add_argument("--levels", type=float, nargs="+", default=[0.3, 0.8], help="s = sigma0 / sigma_D_arrest")
    ap.add_argument("--delta", type=float, default=0.12, help="delta / sigma0 of every level")
    ap.add_argument("--freq", type=float, default=40.0, help="Hz")
    ap.add_argument("--extra-level", type=float, default=0.8, help="the level with one more amplitude")
    ap.add_argument("--extra-delta", type=float, default=0.06, help="that amplitude, delta / sigma0")
    ap.add_argument("--periods", type=int, default=10, help="modulation periods of each observed run")
    ap.add_argument("--skip", type=int, default=2, help="periods before the observation window")
    ap.add_argument("--finer", type=int, default=4, help="the convergence run's sampling, x finer")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    for name in ("replicas", "periods", "finer", "workers"):
        if getattr(args, name) < 1:
            ap.error(f"--{name} must be >= 1, got {getattr(args, name)}")
    if not 0 <= args.skip < args.periods - 2:
        ap.error(f"--skip must be >= 0 and < --periods - 2 = {args.periods - 2}, got {args.skip}")
    planned = run(args)
    summary = analyse(args, planned)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    # results.json, as the other analysis folders name theirs: summary.json is a study's, of the schema
    storage.write_json(out / "results.json", finite_or_none(summary))
    outputs.write_statepoint(out, vars(args), "threshold")
    c = summary["contact_account"]
    print(f"contact_account: {c['estimate']} {c['ci']} {c['status']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
