"""How far a change of numerics moved a replicated study's drifts, run by run on the same packings.

Usage::

    python analysis/paired_change.py OLD_DIR NEW_DIR [--out analysis/paired_change]

Two studies of the same scene and seeds (the same packings, replica by
replica) whose runs differ only in their numerics -- here the runs' skin
(``numerics.run_skin``) and the probes' rest rule.  Round-off grows in a
packing, so no run is the same run; what may not move is the statistics.
Each modulated run of OLD is paired with the run of the same replica at
the same point in NEW (points named by their levels, so a replica's
sigma0 in Pa may differ by its sigma_Y's own change).  Reported:

* how many runs changed state (drifting, arrested, flowing, undecided);
* over the runs drifting in both, the paired change d = log(excess_new /
  excess_old), its median with the order-statistic 95 % interval (the
  sign test's), its scatter, how many runs moved by less than 0.1 % and
  how far the others did (90th percentile and largest |d|);
* the replicas' own scatter of log excess at a point (the median over the
  points of the standard deviation over replicas, OLD's), what a change
  must be read against: the verdict's intervals come from it;
* per point, the ratio of NEW's to OLD's geometric-mean drift over its
  drifting replicas;
* each replica's measured sigma_D in both, and the sigma_D probes at the
  same load whose fate (arrests, flows) changed (from the replicas' own
  summaries where kept).

Writes ``results.json`` and ``table.md`` to ``--out``.  Drifts in 1/s.
"""

from __future__ import annotations

import argparse
import json
import math
import tomllib
from pathlib import Path

import numpy as np
from scipy import stats

import outputs


def paired_runs(old: dict, new: dict) -> list[dict]:
    """Every (point, replica) of OLD with its state and excess drift in both studies."""
    by_name = {p["name"]: p for p in new["points"]}
    out = []
    for p in old["points"]:
        q = by_name.get(p["name"])
        if q is None:
            continue
        runs = {r["replica"]: r for r in q["runs"]}
        for r in p["runs"]:
            s = runs.get(r["replica"])
            if s is None:
                continue
            out.append({"point": p["name"], "replica": r["replica"], "old_state": r["state"], "new_state": s["state"],
                        "old_excess": (r.get("excess") or [None])[0], "new_excess": (s.get("excess") or [None])[0]})
    return out


def median_ci(x: np.ndarray, level: float = 0.95) -> tuple[float, float]:
    """The order-statistic interval of a median: ranks k and n + 1 - k, k from the binomial (the sign test's)."""
    xs = np.sort(np.asarray(x, dtype=float))
    n = len(xs)
    k = max(int(stats.binom.ppf((1 - level) / 2, n, 0.5)), 1)  # 1-based rank
    return float(xs[k - 1]), float(xs[n - k])


def numerics(summary: dict) -> dict:
    """The contact law and the runs' skin (as written in the scene file) a study ran under, from its provenance."""
    raw = tomllib.loads(summary["provenance"]["scene"]["text"])
    n = raw.get("numerics", {})
    return {"tangential": raw.get("grains", {}).get("tangential"), "run_skin": n.get("run_skin", n.get("skin")),
            "probe_rest": [raw["study"].get("probe_rest_strain"), raw["study"].get("probe_rest_window")]}


def _probes(study_dir: Path, folder: str) -> list[dict]:
    """A replica's sigma_D probes (``sigma`` in Pa, ``state``) from its own summary; none where it was not kept."""
    path = study_dir / folder / "summary.json"
    if not path.is_file():
        return []
    return (json.loads(path.read_text()).get("sigma_D_measured") or {}).get("probes") or []


def thresholds(old_dir: Path, new_dir: Path, old: dict, new: dict) -> dict:
    """Each replica's measured sigma_D in both studies, and the probes at the same load whose fate changed.

    A bisection's probes stay the same loads until one's fate changes; from
    there on the two studies probe different loads, which are not paired.
    """
    new_reps = {r["index"]: r for r in new.get("replica_list", [])}
    per, fates = [], []
    for r in old.get("replica_list", []):
        q = new_reps.get(r["index"])
        if q is None:
            continue
        per.append({"replica": r["index"], "old": r.get("sigma_D_measured"), "new": q.get("sigma_D_measured")})
        later = _probes(new_dir, q["folder"])
        for a in _probes(old_dir, r["folder"]):
            b = next((b for b in later if math.isclose(a["sigma"], b["sigma"], rel_tol=1e-9)), None)
            if b is not None and a["state"] != b["state"]:
                fates.append({"replica": r["index"], "sigma": a["sigma"], "old": a["state"], "new": b["state"]})
    d = [math.log(x["new"] / x["old"]) for x in per if x["old"] and x["new"]]
    return {"sigma_D": per, "sigma_D_changed": sum(abs(x) > 1e-9 for x in d),
            "sigma_D_abs_log_change_max": max(map(abs, d)) if d else None, "probe_fate_changes": fates}


def compare(old_dir: Path, new_dir: Path) -> dict:
    old = json.loads((old_dir / "summary.json").read_text())
    new = json.loads((new_dir / "summary.json").read_text())
    runs = paired_runs(old, new)
    both = [r for r in runs if r["old_state"] == r["new_state"] == "drifting"
            and (r["old_excess"] or 0) > 0 and (r["new_excess"] or 0) > 0]
    d = np.array([math.log(r["new_excess"] / r["old_excess"]) for r in both])
    scatter = []
    points = {}
    for p in old["points"]:
        ex = [r["excess"][0] for r in p["runs"] if r["state"] == "drifting" and r.get("excess") and r["excess"][0] > 0]
        if len(ex) >= 3:
            scatter.append(float(np.std(np.log(ex), ddof=1)))
        pr = [r for r in both if r["point"] == p["name"]]
        if pr:
            points[p["name"]] = {"paired_runs": len(pr), "gmean_ratio": float(np.exp(np.mean(
                [math.log(r["new_excess"] / r["old_excess"]) for r in pr])))}
    changed = [r for r in runs if r["old_state"] != r["new_state"]]
    return {"old": str(old_dir), "new": str(new_dir), "old_numerics": numerics(old), "new_numerics": numerics(new),
            "paired_runs": len(runs), "state_changes": len(changed),
            "state_change_list": [{k: r[k] for k in ("point", "replica", "old_state", "new_state")} for r in changed],
            "drifting_in_both": len(both), "log_change_median": float(np.median(d)),
            "log_change_median_ci": median_ci(d), "log_change_sd": float(np.std(d, ddof=1)),
            # round-off grows at its own pace in each packing: how many runs barely moved, and how far the rest did
            "abs_log_change_p90": float(np.quantile(np.abs(d), 0.9)), "abs_log_change_max": float(np.abs(d).max()),
            "within_0.1_percent": int(np.sum(np.abs(d) < 1e-3)),
            "replica_scatter_log": float(np.median(scatter)), "points": points,
            **thresholds(old_dir, new_dir, old, new),
            "units": {"excess": "1/s", "log_change": "natural log of a ratio"}}


def _pa(x: float | None) -> str:
    """A replica's sigma_D (Pa) for the table; ``-`` where it has none (no probe flowed, or no plan)."""
    return "-" if x is None else f"{x:.3g}"


def table(res: dict) -> str:
    lo, hi = res["log_change_median_ci"]
    o, n = res["old_numerics"], res["new_numerics"]
    lines = [f"# Paired change of the drifts, `{res['old']}` to `{res['new']}`", "",
             f"- law: {o['tangential']} (old), {n['tangential']} (new); runs' skin {o['run_skin']} -> {n['run_skin']}; "
             f"probes' rest rule (strain, window s) {o['probe_rest']} -> {n['probe_rest']}",
             f"- paired runs (replica x point): {res['paired_runs']}; state changed: {res['state_changes']}",
             f"- drifting in both: {res['drifting_in_both']}; median log(new / old excess drift) = "
             f"{res['log_change_median']:+.2g} [{lo:+.2g}, {hi:+.2g}] (x{math.exp(res['log_change_median']):.3f} "
             f"[{math.exp(lo):.3f}, {math.exp(hi):.3f}]); its scatter {res['log_change_sd']:.3f}",
             f"- |log change|: {res['within_0.1_percent']} of {res['drifting_in_both']} runs within 0.1 %; 90th "
             f"percentile {res['abs_log_change_p90']:.3g}, largest {res['abs_log_change_max']:.3g}",
             f"- the replicas' own scatter of log excess drift at a point (median over points): "
             f"{res['replica_scatter_log']:.3f}", "",
             "| point | paired drifting runs | gmean drift new / old |", "|---|---:|---:|"]
    for name, p in res["points"].items():
        lines.append(f"| {name} | {p['paired_runs']} | {p['gmean_ratio']:.3f} |")
    if res["sigma_D"]:
        lines += ["", f"sigma_D measured (Pa), replica by replica: changed on {res['sigma_D_changed']} of "
                  f"{len(res['sigma_D'])}" + (f", by up to x{math.exp(res['sigma_D_abs_log_change_max']):.2f}"
                                              if res["sigma_D_changed"] else "") + "; "
                  + ", ".join(f"r{x['replica']} {_pa(x['old'])} -> {_pa(x['new'])}" for x in res["sigma_D"])]
        lines += [f"- probe at {c['sigma']:.4g} Pa, replica {c['replica']}: {c['old']} -> {c['new']}"
                  for c in res["probe_fate_changes"]]
    if res["state_change_list"]:
        lines += ["", "State changes:", ""]
        lines += [f"- {c['point']} replica {c['replica']}: {c['old_state']} -> {c['new_state']}"
                  for c in res["state_change_list"]]
    return "\n".join(lines) + "\n"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("old", type=Path)
    p.add_argument("new", type=Path)
    p.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "paired_change")
    a = p.parse_args()
    res = compare(a.old, a.new)
    outputs.write(a.out, res, table(res), settings=vars(a), scene=outputs.study_scene(a.new))


if __name__ == "__main__":
    main()
