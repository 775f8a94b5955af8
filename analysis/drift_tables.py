"""The drift-origin sweep's tables: what ``analysis/drift_origin.py`` reads back from each variant's study.

Pure readers of one study folder (its ``summary.json`` and records) and the
Markdown they render: the row of a variant (:func:`row`, :func:`table`),
each replica's runs (:func:`replica_runs`), the local exponents between
neighbouring amplitudes (:func:`amplitude_steps`), the amplitude bracket of
a threshold (:func:`amplitude_threshold`), the run core-hours
(:func:`core_seconds`), the settings a trend is drawn over
(:func:`stiffness_number`, :func:`vane_size`, :func:`dt_fraction`) and the
Markdown of the comparisons across variants that ``drift_origin`` makes
(:func:`paired_table`, :func:`trend_table`).  Units: strain per cycle
dimensionless, rates 1/s, stresses Pa, times s.
"""

from __future__ import annotations

import math
from pathlib import Path

import accuracy
from vane_dem import StudySummary, read_study, scene, storage

#: the verdict's entries the sweep reads: q, p and whether every amplitude drifts
CLAIMS = ("delta_exponent", "omega_exponent", "no_threshold")


def _interval(ci) -> str:
    return "-" if not ci or ci[0] is None or math.isnan(ci[0]) else f"[{ci[0]:.3g}, {ci[1]:.3g}]"


def _ratio(iv) -> str:
    return "-" if not iv else f"{_num(iv['estimate'])} {_interval((iv['lo'], iv['hi']))} (n = {iv['n']})"


def _num(x) -> str:
    return "-" if x is None or math.isnan(x) else f"{x:.3g}"


def row(v, summary: StudySummary) -> dict:
    """What the table keeps of one variant's summary (``v``: its :class:`drift_origin.Variant`)."""
    keep = {"name", "delta_level", "freq", "n_replicas", "states", "fraction_drifting", "fraction_drifting_ci",
            "strain_per_cycle", "strain_per_cycle_ci"}
    points = [p.model_dump(mode="json", include=keep) for p in summary.points]
    verdict = {c: (summary.verdict[c].model_dump(mode="json", include={"estimate", "ci", "status", "why"})
                   if c in summary.verdict else dict.fromkeys(("estimate", "ci", "status", "why"))) for c in CLAIMS}
    return {"group": v.group, "variant": v.name, "overrides": v.overrides, "replicas": summary.replicas,
            "sigma_Y": summary.sigma_Y.as_json(), "verdict": verdict, "points": points,
            "timing": summary.timing.as_json()}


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
    summary = read_study(study_dir)
    sigma_Y = {r.index: r.sigma_Y for r in summary.replica_list}
    out = {}
    for p in summary.points:
        for r in p.runs:
            g = r.gamma_dot_inf
            out[(r.replica, p.delta_level, p.freq)] = {
                "sigma_Y": sigma_Y.get(r.replica), "state": r.state,
                "strain_per_cycle": None if g is None else g / p.freq, "excess": r.excess}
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


def beyond_hold(r: dict) -> bool:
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
        per.append({"delta_level": lv, "n": len(at), "beyond_hold": sum(map(beyond_hold, at)),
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


def paired_table(rows: list[dict]) -> str:
    """The Markdown tables of ``drift_origin.paired``, one per reference."""
    refs = dict.fromkeys(r["reference"] for r in rows)
    return "".join(_paired_table([r for r in rows if r["reference"] == ref]) for ref in refs)


def _paired_table(rows: list[dict]) -> str:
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


def _scene(study_dir: Path) -> dict:
    """The scene of a study's runs, SI, as every record stores it."""
    return storage.read_record(next((study_dir / "replicas").glob("r*/runs/ramp.h5"))).meta["scene"]


def stiffness_number(study_dir: Path) -> float:
    """kappa = (E/P)^(2/3), P = rho phi g h at the vane depth, of a study's runs.

    :func:`accuracy.stiffness_number` of the scene the runs' records store.
    """
    return accuracy.stiffness_number(scene.from_dict(_scene(study_dir)))


def vane_size(study_dir: Path) -> float:
    """R0 / d of a study's runs."""
    sc = _scene(study_dir)
    return sc["vane"]["R0"] / sc["grains"]["diameter"]


def dt_fraction(study_dir: Path) -> float:
    """The time step of a study's runs, in Rayleigh times (:func:`vane_dem.scene.dt_fraction` of their scene)."""
    return float(scene.dt_fraction(scene.from_dict(_scene(study_dir)), run=True))


#: how each trend group's table is headed
TREND_NAMES = {"stiffness": "Stiffness", "size": "Size", "timestep": "Time step",
               "rescale_size": "Size under `mindlin_rescale`"}


def trend_table(st: dict | None) -> str:
    """The Markdown of :func:`trend`."""
    if not st:
        return ""
    d, f = st["point"]
    x = st["x"]
    what = TREND_NAMES.get(st["group"], st["group"])
    out = ["", f"{what} at delta/sigma0 = {d:g}, {f:g} Hz: per {x} the replicas used (drifting or "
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
