"""Secular drift or contact ratcheting: the drift of the vane under each contact law, size, stiffness and time step.

Usage::

    python analysis/drift_origin.py [--groups models,size,stiffness,timestep] [--only NAME,...]
                                    [--replicas N] [--workers N | --scheduler ADDRESS]
                                    [--out DIR] [--set KEY=VALUE ...] [--table-only] [--keep DEST]

Every *variant* is one replicated study of the ``letter`` scene (its cell, its
replica seeds, its threshold ramp per replica) at one stress level,
sigma0 = 0.45 sigma_Y, with four amplitudes delta/sigma0 = 0.03-0.24 at 40 Hz
and three frequencies 20-80 Hz at delta/sigma0 = 0.06 (:data:`POINTS`): what the
fraction drifting, the strain per cycle against delta and omega, and the
exponents q and p need, and no more.  The groups, in the order that informs
most per core-hour:

* ``models``: the tangential models ``mindlin`` (the default),
  ``mindlin/force``, ``mindlin_rescale``, ``mindlin_rescale/force``,
  ``linear_history``, and ``no_sliding`` (``run_contact.friction = 1000``).  They
  change ``[run_contact]`` only, so all run on the *same* prepared packings,
  replica by replica (paired): each replica's packing strength cancels;
* ``size``: vane radius R0 = 2, 3 and 4 d, with the cell, blade height, depth
  and fill height scaled alike (460, ~1,550 and ~3,700 grains);
* ``stiffness``: Young's modulus 1e6, 1e7 (the default) and 1e8 Pa (stiffness
  number ~2e3, 1e4, 5e4 at the vane; the time step follows);
* ``timestep``: ``numerics.dt_fraction`` 0.10, 0.15 and 0.25 (the default);
* ``mechanism``: what goes with the drift (``analysis/drift_mechanism.py``
  reads them): ``mindlin_dumps``, the default law's amplitudes at 40 Hz with
  the grains dumped once a period (a dump does not change the run: the same
  records as ``models/mindlin``), ``rescale_dumps``, the same for
  ``mindlin_rescale`` (the law whose drift looks like the letter's), and
  ``hertz_history``, the same with
  ``pair_style gran/hertz/history`` (its own packings) and the share of
  sliding contacts recorded, which this LAMMPS can observe only with that
  pair style (``sampling.sliding``).

Each study goes to ``OUT/<group>/<variant>/`` through
:func:`vane_dem.study.run_study`: locally on ``--workers`` processes or on a Dask
cluster (``--scheduler``), and resumable -- rerunning the script reuses every
finished run and packing, so an interrupted sweep goes on where it stopped.
The fits of the fluidity model, which this comparison does not read, run at a
token budget (``study.fit_evaluations = 20``).  After every study the script
rewrites ``OUT/table.md`` and ``OUT/table.json`` from the summaries written so
far: per variant the verdict's q, p and no_threshold entries, per point the
fraction drifting (Wilson interval) and the strain per cycle over the drifting
replicas (median, interval from their scatter), and the run core-hours; per
replica the local exponent of the drift between neighbouring amplitudes
(:func:`amplitude_steps`); and each model of the ``models`` group paired
against ``mindlin`` run by run on the same packings (:func:`paired`).
``--keep DEST`` copies the table and each variant's summaries and reports
(not its records) into the repository.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vane_dem import storage, study
from vane_dem.analysis import replicas as rp
from vane_dem.scene import parse_override

HERE = Path(__file__).resolve().parent
POINTS = [[0.03, 40.0], [0.06, 40.0], [0.12, 40.0], [0.24, 40.0], [0.06, 20.0], [0.06, 80.0]]
BASE = {"study.sigma0_fraction": [0.45], "study.points": POINTS, "study.delta_fraction": True,
        "study.fit_evaluations": 20, "study.fit_samples": 100}
CLAIMS = ("delta_exponent", "omega_exponent", "no_threshold")


@dataclass(frozen=True)
class Variant:
    """One study of the sweep: its group, name and scene overrides."""

    group: str
    name: str
    overrides: dict[str, Any] = field(default_factory=dict)


def _scaled(s: float) -> dict[str, Any]:
    """The letter cell with the vane radius 2 d x s and everything else scaled alike.

    The tank's area grows as the torque per unit stress, 2 pi R0^2 H0 ~ s^3,
    so that a stress modulation needs the same immersion amplitude.
    """
    return {"cell.R": f"{4.5 * s:g} d", "cell.H": f"{14 * s:g} d", "vane.R0": f"{2 * s:g} d",
            "vane.H0": f"{2 * s:g} d", "vane.depth": f"{3 * s:g} d", "grains.fill_height": f"{7 * s:g} d",
            "atwood.area": 1.0e-7 * s**3}


#: the ``mechanism`` group's additions: the amplitudes at 40 Hz, the grains dumped once a period (stroboscopic D2min)
EVENTS = {"study.points": [p for p in POINTS if p[1] == 40.0], "sampling.dump_interval": 1 / 40.0,
          "study.events_lag": 1}

VARIANTS = (
    [Variant("models", m.replace("/", "_"), {"run_contact.tangential": m})
     for m in ("mindlin", "mindlin/force", "mindlin_rescale", "mindlin_rescale/force", "linear_history")]
    + [Variant("models", "no_sliding", {"run_contact.friction": 1000.0})]
    + [Variant("size", f"R0_{r}d", _scaled(r / 2)) for r in (2, 3, 4)]
    + [Variant("stiffness", f"E_{e:.0e}", {"grains.youngs_modulus": e}) for e in (1e6, 1e7, 1e8)]
    + [Variant("timestep", f"dt_{f:g}", {"numerics.dt_fraction": f}) for f in (0.10, 0.15, 0.25)]
    + [Variant("mechanism", "mindlin_dumps", {**EVENTS}),
       Variant("mechanism", "rescale_dumps", {**EVENTS, "run_contact.tangential": "mindlin_rescale"}),
       Variant("mechanism", "hertz_history", {**EVENTS, "grains.pair_style": "gran/hertz/history",
                                              "sampling.sliding": True})]
)
GROUPS = ("models", "size", "stiffness", "timestep", "mechanism")


def folder(out: Path, v: Variant) -> Path:
    """Where variant ``v``'s study writes."""
    return out / v.group / v.name


def run_variant(v: Variant, out: Path, *, extra: dict[str, Any], runner=None, workers: int | None = None,
                scheduler: str | None = None, progress: bool = True) -> dict:
    """Run (or resume) one variant's study; its summary."""
    sc, spec = study.load_study("letter", {**BASE, **v.overrides, **extra})
    return study.run_study(sc, spec, folder(out, v), runner=runner, workers=workers, scheduler=scheduler,
                           progress=progress, figure_formats=())


def _interval(ci) -> str:
    return "-" if not ci or ci[0] is None or math.isnan(ci[0]) else f"[{ci[0]:.3g}, {ci[1]:.3g}]"


def _ratio(iv) -> str:
    return "-" if not iv else f"{_num(iv['estimate'])} {_interval((iv['lo'], iv['hi']))} (n = {iv['n']})"


def _num(x) -> str:
    return "-" if x is None or math.isnan(x) else f"{x:.3g}"


def row(v: Variant, summary: dict) -> dict:
    """What the table keeps of one variant's summary."""
    points = [{k: p.get(k) for k in ("name", "delta_level", "freq", "n_replicas", "states", "fraction_drifting",
                                     "fraction_drifting_ci", "strain_per_cycle", "strain_per_cycle_ci")}
              for p in summary.get("points", [])]
    verdict = {c: {k: summary.get("verdict", {}).get(c, {}).get(k) for k in ("estimate", "ci", "status", "why")}
               for c in CLAIMS}
    return {"group": v.group, "variant": v.name, "overrides": v.overrides, "replicas": summary.get("replicas"),
            "sigma_Y": summary.get("sigma_Y"), "verdict": verdict, "points": points,
            "timing": summary.get("timing")}


def table(rows: list[dict]) -> str:
    """The Markdown table of every variant done so far."""
    out = ["# Drift origin: the sweep so far", "",
           "Written by `analysis/drift_origin.py` from each variant's `summary.json`; q and p are the",
           "within-replica exponents of the strain per cycle in delta and of gamma_dot_inf in omega (the",
           "letter: 1 and 1); amplitude bracket: [largest delta/sigma0 at 40 Hz where every replica is arrested,",
           "smallest where one creeps beyond its hold] (- : no such amplitude).", "",
           "| group | variant | replicas | run core-h | q | p | no_threshold | amplitude bracket | fraction drifting per point |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        vd = r["verdict"]
        frac = "; ".join(f"{p['delta_level']:g}@{p['freq']:g} Hz: {_num(p['fraction_drifting'])} "
                         f"{_interval(p['fraction_drifting_ci'])}" for p in r["points"])
        core = r.get("core_seconds", {}).get("total")
        br = r.get("amplitude_threshold", {}).get("bracket", [None, None])
        out.append(f"| {r['group']} | {r['variant']} | {r['replicas']} | {_num(core / 3600 if core else None)} | "
                   f"{_num(vd['delta_exponent']['estimate'])} {_interval(vd['delta_exponent']['ci'])} "
                   f"({vd['delta_exponent']['status']}) | "
                   f"{_num(vd['omega_exponent']['estimate'])} {_interval(vd['omega_exponent']['ci'])} "
                   f"({vd['omega_exponent']['status']}) | {vd['no_threshold']['status']} | "
                   f"[{_num(br[0])}, {_num(br[1])}] | {frac} |")
    points = sorted({(p["delta_level"], p["freq"]) for r in rows for p in r["points"]}, key=lambda x: (x[1], x[0]))
    out += ["", "Strain per cycle over the drifting replicas (median and interval), per point:", "",
            "| group | variant | " + " | ".join(f"{d:g} @ {f:g} Hz" for d, f in points) + " |",
            "|---|---|" + "---|" * len(points)]
    for r in rows:
        by = {(p["delta_level"], p["freq"]): p for p in r["points"]}
        cells = [f"{_num(by[(d, f)]['strain_per_cycle'])} {_interval(by[(d, f)]['strain_per_cycle_ci'])}"
                 if (d, f) in by else "-" for d, f in points]
        out.append(f"| {r['group']} | {r['variant']} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def replica_runs(study_dir: Path) -> dict[tuple[int, float, float], dict]:
    """Each modulated run of one variant's study, by (replica, delta/sigma0, f in Hz), from its ``summary.json``.

    Per run: the replica's sigma_Y (Pa), the run's state against its own
    replica's hold (as the study classified it) and its strain per cycle
    (the run's linear-creep rate over f; None without one), whatever the
    state: the paired comparison below subtracts it run by run.
    """
    summary = json.loads((study_dir / "summary.json").read_text())
    sigma_Y = {r["index"]: r["sigma_Y"] for r in summary.get("replica_list", [])}
    out = {}
    for p in summary.get("points", []):
        for r in p.get("runs", []):
            g = r["gamma_dot_inf"]
            out[(r["replica"], p["delta_level"], p["freq"])] = {
                "sigma_Y": sigma_Y.get(r["replica"]), "state": r["state"],
                "strain_per_cycle": None if g is None else g / p["freq"], "excess": r.get("excess")}
    return out


def amplitude_steps(study_dir: Path, freq: float = 40.0) -> list[dict]:
    """Within each replica, how fast the drift grows from one amplitude to the next (at ``freq``).

    Between amplitudes d1 < d2 the local exponent is log(g2 / g1) / log(d2 / d1),
    g the runs' own drifts (as the study's q), where both are positive.  Its
    lower bound comes from the excess drifts (a run's drift less its
    replica's hold's, 1/s, with the run's interval): log(lo2 / hi1) /
    log(d2 / d1) where the interval of e2 is above zero -- the part of the
    drift that the modulation adds grows at least that fast, unless one of
    the two intervals misses its run's drift.  The letter's secular drift
    has exponent 1 at every step.
    """
    runs = replica_runs(study_dir)
    out = []
    for rep in sorted({k[0] for k in runs}):
        levels = sorted(k[1] for k in runs if k[0] == rep and k[2] == freq)
        for d1, d2 in zip(levels, levels[1:]):
            r1, r2 = runs[(rep, d1, freq)], runs[(rep, d2, freq)]
            e1, e2, g1, g2 = r1["excess"], r2["excess"], r1["strain_per_cycle"], r2["strain_per_cycle"]
            if not e1 or not e2 or None in e1 or None in e2 or g1 is None or g2 is None:
                continue
            span = math.log(d2 / d1)
            est = math.log(g2 / g1) / span if g1 > 0 and g2 > 0 else None
            low = math.log(e2[1] / e1[2]) / span if e2[1] > 0 and e1[2] > 0 else None
            out.append({"replica": rep, "delta_levels": [d1, d2], "freq": freq, "excess": [e1, e2],
                        "exponent": est, "exponent_lower_bound": low})
    return out


def _beyond_hold(r: dict) -> bool:
    """A run's excess over its hold is resolved above zero (its interval's lower end > 0)."""
    return bool(r["excess"]) and None not in r["excess"] and r["excess"][1] > 0


def amplitude_threshold(study_dir: Path, freq: float = 40.0) -> dict:
    """Where in delta (at ``freq``) the drift begins, if it has a threshold: a bracket from the replicas' states.

    Per amplitude, how many replicas creep beyond their hold and how many
    are arrested (the study's states).  The bracket is [the largest
    amplitude at which every replica is arrested, the smallest at which one
    creeps beyond its hold]: a threshold amplitude, if there is one, lies in
    it.  With no amplitude arresting every replica the lower end is None: no
    threshold is shown (undecided runs neither show nor exclude one).
    """
    runs = replica_runs(study_dir)
    per = []
    for lv in sorted({k[1] for k in runs if k[2] == freq}):
        at = [r for k, r in runs.items() if k[1] == lv and k[2] == freq]
        per.append({"delta_level": lv, "n": len(at), "beyond_hold": sum(map(_beyond_hold, at)),
                    "arrested": sum(r["state"] == "arrested" for r in at)})
    lo = max((p["delta_level"] for p in per if p["n"] and p["arrested"] == p["n"]), default=None)
    hi = min((p["delta_level"] for p in per if p["beyond_hold"]), default=None)
    return {"freq": freq, "levels": per, "bracket": [lo, hi]}


def steps_table(name: str, steps: list[dict]) -> str:
    """The Markdown table of :func:`amplitude_steps` for one variant."""
    if not steps:
        return ""
    pairs = sorted({tuple(s["delta_levels"]) for s in steps})
    reps = sorted({s["replica"] for s in steps})
    by = {(s["replica"], tuple(s["delta_levels"])): s for s in steps}
    out = ["", f"`{name}`: local exponent of the drift in delta between neighbouring amplitudes at "
           f"{steps[0]['freq']:g} Hz, per replica: estimate from the runs' drifts (lower bound from the intervals of "
           "their excess over the hold; - where the larger amplitude's excess is not above zero). The letter: 1.", "",
           "| replica | " + " | ".join(f"{a:g} -> {b:g}" for a, b in pairs) + " |", "|---|" + "---|" * len(pairs)]
    for rep in reps:
        cells = []
        for pr in pairs:
            s_ = by.get((rep, pr))
            cells.append("-" if s_ is None else f"{_num(s_['exponent'])} (>= {_num(s_['exponent_lower_bound'])})")
        out.append(f"| r{rep:02d} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def paired(out: Path, variants: list[Variant], reference: str = "mindlin") -> list[dict]:
    """Each variant against the reference on the same packings: per point, the paired change of the strain per cycle.

    The packings of the ``models`` group are the reference's, replica by
    replica, so the difference of one run's strain per cycle and its twin's
    cancels the packing's own strength; its mean over replicas has Student's
    t interval (95 %, >= 3 replicas).  Also the paired ratio of sigma_Y (the
    threshold ramp runs with the variant's contact law) and both runs' states.
    """
    ref_v = next((v for v in variants if v.name == reference), None)
    if ref_v is None or not (folder(out, ref_v) / "summary.json").is_file():
        return []
    ref = replica_runs(folder(out, ref_v))
    rows = []
    for v in variants:
        if v.name == reference or v.group != ref_v.group or not (folder(out, v) / "summary.json").is_file():
            continue
        runs = replica_runs(folder(out, v))
        both = sorted(set(runs) & set(ref))
        sy = {k[0]: runs[k]["sigma_Y"] / ref[k]["sigma_Y"] for k in both if runs[k]["sigma_Y"] and ref[k]["sigma_Y"]}
        row_ = {"variant": v.name, "reference": reference,
                "sigma_Y_ratio": rp.replica_mean(sy.values(), what="sigma_Y ratio").as_dict(), "points": []}
        for point in sorted({k[1:] for k in both}, key=lambda x: (x[1], x[0])):
            keys = [k for k in both if k[1:] == point]
            diffs = [runs[k]["strain_per_cycle"] - ref[k]["strain_per_cycle"] for k in keys
                     if runs[k]["strain_per_cycle"] is not None and ref[k]["strain_per_cycle"] is not None]
            # where the reference's excess over its hold is resolved, the variant's is at most this share of it
            bounds = [max(runs[k]["excess"][2], 0.0) / ref[k]["excess"][1] for k in keys
                      if ref[k]["excess"] and runs[k]["excess"] and None not in ref[k]["excess"] + runs[k]["excess"]
                      and ref[k]["excess"][1] > 0]
            # the drifts' ratio run by run, where both drift forward: a geometric mean over replicas
            ratios = [runs[k]["strain_per_cycle"] / ref[k]["strain_per_cycle"] for k in keys
                      if (runs[k]["strain_per_cycle"] or 0) > 0 and (ref[k]["strain_per_cycle"] or 0) > 0]
            row_["points"].append({
                "delta_level": point[0], "freq": point[1], "n_pairs": len(diffs), "excess_ratio_bounds": bounds,
                "drift_ratio": rp.geometric_mean(ratios).as_dict() if ratios else None,
                "states": [runs[k]["state"] for k in keys], "reference_states": [ref[k]["state"] for k in keys],
                "strain_per_cycle_change": rp.replica_mean(diffs, what="paired change").as_dict(),
                "reference_strain_per_cycle": rp.replica_mean(
                    [ref[k]["strain_per_cycle"] for k in keys if ref[k]["strain_per_cycle"] is not None],
                    what="strain per cycle").as_dict()})
        rows.append(row_)
    return rows


def paired_table(rows: list[dict]) -> str:
    """The Markdown table of :func:`paired`."""
    if not rows:
        return ""
    out = ["", f"Paired against `{rows[0]['reference']}` on the same packings: the change of the strain per cycle",
           "(variant minus reference, run by run; mean over replicas and its t interval) and both runs' states",
           "(a = arrested, d = drifting, u = undecided, f = flowing); sigma_Y ratio = the variant's threshold over",
           "the reference's, per replica; excess ratio <= : where the reference's excess drift over its hold is",
           "resolved, the variant's excess is at most this share of it (upper end of its interval over the lower end",
           "of the reference's), per replica; drift ratio: the variant's drift over its twin's, geometric mean over",
           "the replicas where both drift forward, t interval of the logs.", "",
           "| variant | sigma_Y ratio | point | reference strain/cycle | change | states (variant / reference) "
           "| excess ratio <= | drift ratio |",
           "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        sy = r["sigma_Y_ratio"]
        for i, p in enumerate(r["points"]):
            ch, rf = p["strain_per_cycle_change"], p["reference_strain_per_cycle"]
            st = "".join(s[0] for s in p["states"]) + " / " + "".join(s[0] for s in p["reference_states"])
            out.append(f"| {r['variant'] if i == 0 else ''} | "
                       f"{(_num(sy['estimate']) + ' ' + _interval((sy['lo'], sy['hi']))) if i == 0 else ''} | "
                       f"{p['delta_level']:g} @ {p['freq']:g} Hz | {_num(rf['estimate'])} {_interval((rf['lo'], rf['hi']))} | "
                       f"{_num(ch['estimate'])} {_interval((ch['lo'], ch['hi']))} | {st} | "
                       f"{', '.join(_num(b) for b in p['excess_ratio_bounds']) or '-'} | "
                       f"{_ratio(p['drift_ratio'])} |")
    return "\n".join(out) + "\n"


#: the variants that are the base scene itself: their study is the ``models`` group's ``mindlin``
BASE_SCENE = {"E_1e+07", "R0_2d", "dt_0.25"}


def study_of(out: Path, v: Variant) -> Path | None:
    """The folder holding variant ``v``'s study (the base scene's variants read ``models/mindlin``), None if not run."""
    d = folder(out, v)
    if not (d / "summary.json").is_file() and v.name in BASE_SCENE:
        d = out / "models" / "mindlin"
    return d if (d / "summary.json").is_file() else None


def _scene(study_dir: Path) -> dict:
    """The scene of a study's runs, SI, as every record stores it."""
    return storage.read_record(next((study_dir / "replicas").glob("r*/runs/ramp.h5"))).meta["scene"]


def stiffness_number(study_dir: Path) -> float:
    """kappa = (E/P)^(2/3), P = rho phi g h at the vane depth, of a study's runs (``vane_dem.study.accuracy``'s)."""
    sc = _scene(study_dir)
    g = sc["grains"]
    return (g["youngs_modulus"] / (g["density"] * g["phi_nominal"] * sc["gravity"]["g"] * sc["vane"]["depth"])) ** (2 / 3)


def vane_size(study_dir: Path) -> float:
    """R0 / d of a study's runs."""
    sc = _scene(study_dir)
    return sc["vane"]["R0"] / sc["grains"]["diameter"]


def dt_fraction(study_dir: Path) -> float:
    """The time step of a study's runs, in Rayleigh times."""
    return float(_scene(study_dir)["numerics"]["dt_fraction"])


#: per trend group: the setting's name and how it is read, and where the letter sits on it (for the time step:
#: the finest step, the converged end; an exponent consistent with 0 is a converged drift)
TRENDS = {"stiffness": ("kappa", stiffness_number, 2e5), "size": ("R0/d", vane_size, 60.0),
          "timestep": ("dt/t_R", dt_fraction, 0.10)}


def trend(out: Path, group: str, point: tuple[float, float] = (0.24, 40.0)) -> dict | None:
    """The drift at one point across a group's settings: a power law over replicas, and its value at the letter's.

    Per setting (the base scene's is the ``models`` group's ``mindlin``
    study), the replicas whose run at ``point`` is drifting or undecided
    (neither arrested nor flowing: those are other populations) with a
    positive drift give a strain per cycle (gamma_dot_inf / f) and an
    eta = sigma0 / gamma_dot_inf (Pa s).  Undecided runs are kept because at
    the few replicas afforded the largest drifts are often the least steady
    ones; how many creep beyond their hold (the interval of the excess above
    zero) is counted alongside.
    :func:`vane_dem.analysis.replicas.power_law` fits y = A x^b across the
    settings, with intervals from each one's replica scatter (another E or
    size is another packing: unpaired), and gives its value at the letter's
    setting (:data:`TRENDS`: glass beads at the letter's depth, kappa ~ 2e5;
    a vane of R0 ~ 60 d).  Also sigma_Y, the states and each setting's q.
    """
    label, x_of, at = TRENDS[group]
    studies = {v.name: d for v in VARIANTS if v.group == group and (d := study_of(out, v)) is not None}
    if len(studies) < 2:
        return None
    fraction = BASE["study.sigma0_fraction"][0]
    strain, eta, sigma_Y, rows = {}, {}, {}, []
    for name, d in studies.items():
        x = x_of(d)
        runs = {k[0]: r for k, r in replica_runs(d).items() if k[1:] == point}
        moving = {rep: r for rep, r in runs.items()
                  if r["state"] in ("drifting", "undecided") and (r["strain_per_cycle"] or 0) > 0}
        beyond = [r for r in runs.values() if _beyond_hold(r)]
        strain[x] = [r["strain_per_cycle"] for r in moving.values()]
        eta[x] = [fraction * r["sigma_Y"] / (r["strain_per_cycle"] * point[1]) for r in moving.values()]
        sigma_Y[x] = [r["sigma_Y"] for r in runs.values() if r["sigma_Y"]]
        q = json.loads((d / "summary.json").read_text()).get("verdict", {}).get("delta_exponent", {})
        rows.append({"variant": name, "study": str(d.relative_to(out)), "x": x, "n_replicas": len(runs),
                     "n_used": len(moving), "n_beyond_hold": len(beyond), "states": [runs[k]["state"] for k in sorted(runs)],
                     "strain_per_cycle": rp.replica_median(strain[x]).as_dict(),
                     "sigma_Y": rp.replica_median(sigma_Y[x]).as_dict(),
                     "q": {k: q.get(k) for k in ("estimate", "ci", "status")}})
    return {"group": group, "x": label, "point": list(point), "at": at, "settings": sorted(rows, key=lambda r: r["x"]),
            "strain_per_cycle": rp.power_law(strain, at=at).as_dict(), "eta": rp.power_law(eta, at=at).as_dict(),
            "sigma_Y": rp.power_law(sigma_Y, at=at).as_dict()}


def trend_table(st: dict | None) -> str:
    """The Markdown of :func:`trend`."""
    if not st:
        return ""
    d, f = st["point"]
    x = st["x"]
    out = ["", f"{st['group'].capitalize()} at delta/sigma0 = {d:g}, {f:g} Hz: per {x} the replicas used (drifting or "
           "undecided, positive drift; how many creep beyond their hold), their strain per cycle (median, "
           "order-statistic interval), sigma_Y and the study's q; the power "
           f"law y = A ({x})^b across settings (t intervals from the replicas' scatter) and its value at {x} = "
           f"{st['at']:g}.", "",
           f"| variant | {x} | used (beyond hold) | states | strain/cycle | sigma_Y (Pa) | q |", "|---|---|---|---|---|---|---|"]
    for r in st["settings"]:
        sp, sy, q = r["strain_per_cycle"], r["sigma_Y"], r["q"]
        out.append(f"| {r['variant']} | {r['x']:.3g} | {r['n_used']} ({r['n_beyond_hold']}) of {r['n_replicas']} | "
                   f"{''.join(s[0] for s in r['states'])} | {_num(sp['estimate'])} {_interval((sp['lo'], sp['hi']))} | "
                   f"{_num(sy['estimate'])} {_interval((sy['lo'], sy['hi']))} | "
                   f"{_num(q['estimate'])} {_interval(q['ci'])} ({q['status']}) |")
    out.append("")
    for name, unit in (("strain_per_cycle", "1"), ("eta", "Pa s"), ("sigma_Y", "Pa")):
        law = st[name]
        b, a = law["exponent"], law["at"]
        out.append(f"* {name}: b = {_num(b['estimate'])} {_interval((b['lo'], b['hi']))}; at {x} = {st['at']:g}: "
                   f"{_num(a['estimate'])} {_interval((a['lo'], a['hi']))} {unit}")
    return "\n".join(out) + "\n"


def core_seconds(study_dir: Path) -> dict[str, float]:
    """Core-seconds a variant's runs took: each DEM record's last wall time (one core per run), by kind of run."""
    out = {"ramp": 0.0, "creep": 0.0, "mod": 0.0}
    for f in sorted((study_dir / "replicas").glob("r*/runs/*.h5")):
        kind = f.stem.split("_", 1)[0]
        wall = storage.read_record(f).timeseries.get("wall_time")  # records from a runner hook may lack it
        if kind in out and wall is not None and len(wall):
            out[kind] += float(wall[-1])
    return out | {"total": sum(out.values())}


def collect(out: Path, variants: list[Variant]) -> list[dict]:
    """The rows of every variant whose summary exists."""
    rows = []
    for v in variants:
        f = folder(out, v) / "summary.json"
        if f.is_file():
            rows.append(row(v, json.loads(f.read_text())) | {"core_seconds": core_seconds(folder(out, v)),
                                                             "amplitude_threshold": amplitude_threshold(folder(out, v))})
    return rows


def write_table(out: Path, variants: list[Variant]) -> list[dict]:
    rows = collect(out, variants)
    pairs = paired(out, [v for v in VARIANTS if v.group == "models"])
    out.mkdir(parents=True, exist_ok=True)
    steps = {r["variant"]: amplitude_steps(folder(out, v)) for r, v in zip(rows, [v for v in variants
                                                                                if (folder(out, v) / "summary.json").is_file()])}
    trends = {g: trend(out, g) for g in TRENDS}
    (out / "table.json").write_text(json.dumps({"variants": rows, "paired": pairs, "amplitude_steps": steps,
                                                "trends": trends}, indent=1))
    (out / "table.md").write_text(table(rows) + paired_table(pairs) + "".join(steps_table(n, s_) for n, s_ in steps.items())
                                  + "".join(trend_table(t) for t in trends.values()))
    return rows


def select(groups: list[str], only: list[str] | None) -> list[Variant]:
    """The variants of the groups asked for (in the groups' order), or of the names in ``only``."""
    for g in groups:
        if g not in GROUPS:
            raise SystemExit(f"--groups: unknown group {g!r}; known: {', '.join(GROUPS)}")
    chosen = [v for g in groups for v in VARIANTS if v.group == g]
    if only:
        unknown = set(only) - {v.name for v in chosen}
        if unknown:
            raise SystemExit(f"--only: no variant {sorted(unknown)} in groups {groups}")
        chosen = [v for v in chosen if v.name in only]
    return chosen


def sweep(variants: list[Variant], out: Path, *, extra: dict[str, Any] | None = None, runner=None,
          workers: int | None = None, scheduler: str | None = None, progress: bool = True) -> list[dict]:
    """Run (or resume) every variant in order, rewriting the table after each; the table's rows."""
    for v in variants:
        if progress:
            sys.stderr.write(f"drift_origin: {v.group}/{v.name}\n")
        run_variant(v, out, extra=extra or {}, runner=runner, workers=workers, scheduler=scheduler,
                    progress=progress)
        write_table(out, variants)
    return write_table(out, variants)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--groups", default=",".join(GROUPS))
    ap.add_argument("--only", help="comma-separated variant names within the groups")
    ap.add_argument("--replicas", type=int, help="replicas per variant (default: the letter scene's 8)")
    ap.add_argument("--workers", type=int)
    ap.add_argument("--scheduler", help="Dask scheduler address")
    ap.add_argument("--out", default=str(HERE / "drift_origin"))
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scene or study.* override")
    ap.add_argument("--table-only", action="store_true", help="only rewrite the table from the summaries")
    ap.add_argument("--keep", metavar="DEST", help="copy the table and each variant's summaries and reports (not its "
                                                   "records) to DEST, e.g. analysis/drift_origin")
    a = ap.parse_args(argv)
    variants = select(a.groups.split(","), a.only.split(",") if a.only else None)
    extra = dict(parse_override(item) for item in a.set)  # the CLI's own --set syntax and refusal
    if a.replicas:
        extra["study.replicas"] = a.replicas
    out = Path(a.out)
    if a.table_only:
        write_table(out, variants)
    else:
        sweep(variants, out, extra=extra, workers=a.workers, scheduler=a.scheduler)
    if a.keep:
        keep_products(out, Path(a.keep), variants)
    sys.stdout.write((out / "table.md").read_text())
    return 0


def keep_products(out: Path, dest: Path, variants: list[Variant]) -> None:
    """Copy what the repository keeps of a sweep (as ``analysis/letter.py`` does for the letter study)."""
    import shutil

    from letter import keep

    dest.mkdir(parents=True, exist_ok=True)
    for name in ("table.md", "table.json"):
        shutil.copy2(out / name, dest / name)
    for v in variants:
        if (folder(out, v) / "summary.json").is_file():
            (folder(dest, v) / "replicas").mkdir(parents=True, exist_ok=True)
            keep(folder(out, v), folder(dest, v))


if __name__ == "__main__":
    sys.exit(main())
