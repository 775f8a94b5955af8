"""How tight a run must be: the stop rule replayed on a study's records under other settings.

The check behind the ``letter`` scene's ``run_target_ci`` and ``decide_every``.
Input: a study folder whose modulated runs stopped once decided under a
*stricter and sparser* rule (here the ``letter`` study of commit ea4e222:
judged every 2 periods, each run's excess drift to +-30 %).  Every setting
replayed is no stricter (a target at least as loose, checks at least as
often), so each run stops under it at or before the sample its record ends
at, and the record's prefix up to there is exactly what that run would have
written: the replay is the run under that setting, sample for sample.  What
the replay cannot redo: the holds, which a study would have lengthened less
had fewer runs been undecided, keep their recorded cost (an upper bound).

For each setting: how many runs end in each state (and whether any changes
state against the recorded one), the points decided on every replica and the
median and worst core-seconds of those (the summary's own parts, the runs'
from the records' ``wall_time`` at the replayed stop), and what it does to
the points: the replica scatter of log(excess drift) over the drifting runs
against the recorded one, each run's own log-error, and how far each point's
geometric-mean drift moves.  Under the rule
:class:`vane_dem.study.running.early_stop.DecidedRule`, the study's own.

    python analysis/decide_replay.py STUDY_DIR --out analysis/decide_replay

Writes ``results.json`` and ``table.md`` in ``--out``.  SI units (core-s, 1/s).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np

import outputs
from vane_dem import scene, storage
from vane_dem.study.per_replica import analyse
from vane_dem.study.judging import judge
from vane_dem.study.specify import spec as spec_mod
from vane_dem.study.running.early_stop import DecidedRule, first_stop
from vane_dem.study.specify.plan import MODULATED, RunSpec, creep_name

#: (name, run_target_ci, decide_every); the first is the recorded study's own rule
SETTINGS = (("recorded: +-30 %, every 2", 0.3, 2), ("+-30 %, every period", 0.3, 1), ("+-40 %, every 2", 0.4, 2),
            ("+-50 %, every 2", 0.5, 2), ("+-50 %, every period", 0.5, 1), ("+-70 %, every period", 0.7, 1))


def replica_specs(study_dir: Path) -> dict[str, spec_mod.StudySpec]:
    """Each replica's resolved spec as its summary records it (``{"r03": StudySpec}``)."""
    out = {}
    for rdir in sorted(study_dir.glob("replicas/r*")):
        d = json.loads((rdir / "summary.json").read_text())["study"]
        tup = {k: tuple(map(tuple, v)) if k == "points" else tuple(v) for k, v in d.items()
               if k in ("sigma0", "points", "sigma0_fraction", "sigma_D_bracket") and v is not None}
        out[rdir.name] = spec_mod.StudySpec(**{**d, **tup})
    return out


def runs_of(study_dir: Path, specs: dict[str, spec_mod.StudySpec]):
    """Every modulated run as (replica, point key (level, delta level, Hz), RunSpec, record)."""
    for rep, spec in specs.items():
        pts = json.loads((study_dir / "replicas" / rep / "summary.json").read_text())["points"]
        for p in pts:
            f = study_dir / "replicas" / rep / "runs" / f"{p['name']}.h5"
            rec = storage.read_record(f)
            sc = scene.from_dict(rec.meta["scene"])
            level = spec.sigma0_fraction[int(np.argmin([abs(s - p["sigma0"]) for s in spec.sigma0]))]
            dkey = min((d for d, _ in spec.points), key=lambda d: abs(d - p["delta"] / p["sigma0"]))
            run = RunSpec(p["name"], MODULATED, p["sigma0"], p["delta"], p["freq"], sc, level, dkey)
            yield rep, (level, dkey, p["freq"]), run, rec


def replay(study_dir: Path) -> dict:
    """Every run under every setting: where it stops, its state, core-s there, its excess drift (1/s)."""
    specs = replica_specs(study_dir)
    out = []
    for rep, key, run, rec in runs_of(study_dir, specs):
        hold = study_dir / "replicas" / rep / "runs" / f"{creep_name(run.sigma0)}.h5"
        cols = {c: np.asarray(rec[c]) for c in DecidedRule.columns}
        wall = np.asarray(rec["wall_time"])
        row = {"replica": rep, "point": list(key), "run": run.name, "status": rec.status, "settings": []}
        for _, target, every in SETTINGS:
            spec = replace(specs[rep], run_target_ci=target, decide_every=every)
            rule = DecidedRule(run, spec, str(hold), run.scene.atwood.waveform)
            at = first_stop(rule, cols)
            n = at[0] if at else len(wall)
            p = analyse.measure_point(run, {c: v[:n] for c, v in cols.items()}, rule.hold_record, spec,
                                      run.scene.atwood.waveform)
            st = judge.run_state(spec, p)
            row["settings"].append({"samples": n, "state": st.state, "why": at[1] if at else None,
                                    "core_s": float(wall[n - 1]),
                                    "excess": [st.excess.estimate, st.excess.lo, st.excess.hi]})
        out.append(row)
    return {"study": study_dir.name, "runs": out}


def tally(data: dict, summary: dict) -> list[dict]:
    """One row per setting: states, decided points and their cost, and the points' precision."""
    others = {(p["sigma0_level"], p["delta_level"], p["freq"]):
              sum(v for k, v in p["core_seconds_parts"].items() if k != "runs") for p in summary["points"]}
    by_point: dict[tuple, list] = {}
    for r in data["runs"]:
        by_point.setdefault(tuple(r["point"]), []).append(r["settings"])
    # the replicas' own scatter, under the recorded rule: what a run's error is to be small against
    own_scatter = float(np.median([np.std(np.log([s[0]["excess"][0] for s in runs if s[0]["state"] == "drifting"]),
                                          ddof=1) for runs in by_point.values()]))
    rows = []
    for i, (name, target, every) in enumerate(SETTINGS):
        states = {s: sum(1 for r in data["runs"] if r["settings"][i]["state"] == s)
                  for s in ("drifting", "arrested", "flowing", "undecided")}
        flips = sum(1 for r in data["runs"] if "undecided" not in (r["settings"][0]["state"], r["settings"][i]["state"])
                    and r["settings"][0]["state"] != r["settings"][i]["state"])
        decided, scatter, moved, errs = [], [], [], []
        for key, runs in by_point.items():
            pairs = [(s[0], s[i]) for s in runs]
            if all(b["state"] != "undecided" for _, b in pairs):
                decided.append(others[key] + sum(b["core_s"] for _, b in pairs))
            both = [(a, b) for a, b in pairs if a["state"] == b["state"] == "drifting"]
            x = np.log([b["excess"][0] for _, b in both])
            x0 = np.log([a["excess"][0] for a, _ in both])
            scatter.append(float(np.std(x, ddof=1) / np.std(x0, ddof=1)))
            moved.append(float(np.exp(x.mean() - x0.mean())))
            errs += [(b["excess"][2] - b["excess"][1]) / (2 * 1.96 * b["excess"][0]) for _, b in both]
        rows.append({"setting": name, "run_target_ci": target, "decide_every": every, "states": states,
                     "state_changes": flips, "points_decided_on_all": len(decided),
                     "median_core_s": float(np.median(decided)), "worst_core_s": float(max(decided)),
                     "modulated_core_s": sum(r["settings"][i]["core_s"] for r in data["runs"]),
                     "scatter_ratio_median": float(np.median(scatter)), "scatter_ratio_range": [min(scatter), max(scatter)],
                     "gmean_moved_range": [min(moved), max(moved)], "run_log_se_median": float(np.median(errs)),
                     "run_log_se_max": float(max(errs)), "replica_scatter_median": own_scatter})
    return rows


def table(rows: list[dict], study_dir: str) -> str:
    lines = [f"# The stop rule replayed (`python analysis/decide_replay.py {study_dir}`)", "",
             "Every modulated run of the study, its rule replayed on its own record under each setting (exact: "
             "each stops at or before its recorded end). `points decided`: on all 8 replicas; their cost with the "
             "holds', probes', ramps' and packings' shares as recorded. `scatter`: the replicas' sd of "
             "log(excess drift) at each point over the drifting runs, against the recorded rule's (median, "
             "range over the 15 points); `gmean moved`: each point's geometric-mean excess drift against the "
             "recorded one; `run se`: a run's own log-error (its interval / 2 x 1.96). The replicas' own "
             f"scatter (recorded rule, median over points): {rows[0]['replica_scatter_median']:.2f} in log.", "",
             "| setting | drifting / arrested / undecided | state changes | points decided | median (worst) core-s "
             "| modulated core-s | scatter | gmean moved | run se (median, max) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        s = r["states"]
        lines.append(f"| {r['setting']} | {s['drifting']} / {s['arrested']} / {s['undecided']} | {r['state_changes']} "
                     f"| {r['points_decided_on_all']} | {r['median_core_s']:.0f} ({r['worst_core_s']:.0f}) "
                     f"| {r['modulated_core_s']:,.0f} | {r['scatter_ratio_median']:.2f} "
                     f"[{r['scatter_ratio_range'][0]:.2f}, {r['scatter_ratio_range'][1]:.2f}] "
                     f"| {r['gmean_moved_range'][0]:.3f}-{r['gmean_moved_range'][1]:.3f} "
                     f"| {r['run_log_se_median']:.3f}, {r['run_log_se_max']:.3f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("study_dir", type=Path)
    ap.add_argument("--out", type=Path, default=Path("decide_replay"))
    args = ap.parse_args(argv)
    data = replay(args.study_dir)
    rows = tally(data, json.loads((args.study_dir / "summary.json").read_text()))
    outputs.write(args.out, {"study": args.study_dir.name, "settings": [list(s) for s in SETTINGS], "rows": rows},
                  table(rows, args.study_dir.name), settings=vars(args), scene=outputs.study_scene(args.study_dir))


if __name__ == "__main__":
    main()
