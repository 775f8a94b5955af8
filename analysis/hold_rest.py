"""Where a study's holds come to rest, and whether they stay there: the check behind ``[study] rest_strain``.

Reads every unmodulated record of a study folder that ran its whole length
without flowing (the creep holds, and the probes that did not stop at their
flow strain), applies :class:`vane_dem.study.running.rest.RestRule` to it offline
for a grid of (``rest_window``, ``rest_strain``), and reports for each
setting: how many records would have ended at rest, the simulated time that
saves, and the fastest strain rate any of them showed after its rest point
over any later stretch of at least one window -- what the carried-on floor
must bound (:attr:`vane_dem.study.specify.spec.StudySpec.rest_bound` = strain / window).
Only holds that ran on past their rest point can answer that, so the input
is a study run *without* the rule (here the ``letter`` study of commit
1d23961, every hold at its full length).

    python analysis/hold_rest.py STUDY_DIR --out analysis/hold_rest

Writes ``results.json`` and ``table.md`` in ``--out``.  SI units.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import outputs
from vane_dem import scene, storage
from vane_dem.study.running.early_stop import first_stop
from vane_dem.study.running.rest import RestRule

WINDOWS = (0.05, 0.1, 0.2)  # s
STRAINS = (1e-7, 2e-7, 3e-7, 1e-6)


def unmodulated(study_dir: Path) -> list[tuple[str, storage.Record]]:
    """Every creep hold and every probe that ran its whole length (``complete``), as (``rNN/name``, record)."""
    out = []
    for f in sorted(study_dir.glob("replicas/r*/runs/*.h5")):
        if not f.stem.startswith(("creep_", "probe_")):
            continue
        rec = storage.read_record(f)
        if rec.status == "complete":
            out.append((f"{f.parent.parent.name}/{f.stem}", rec))
    return out


def later_rate(t: np.ndarray, g: np.ndarray, i: int, window: float) -> float:
    """The fastest |gamma(t_j) - gamma(t_k)| / (t_j - t_k) over every later pair at least ``window`` apart (1/s)."""
    tt, gg = t[i:], g[i:]
    worst = 0.0
    for k in range(len(tt)):
        far = tt >= tt[k] + window - 1e-12
        if far.any():
            worst = max(worst, float(np.max(np.abs(gg[far] - gg[k]) / (tt[far] - tt[k]))))
    return worst


def sweep(records, t_w: float) -> list[dict]:
    """One row per (window, strain): records ended, time saved (s), the worst later rate (1/s) and the bound."""
    rows = []
    for window in WINDOWS:
        for strain in STRAINS:
            ended, saved, worst = 0, 0.0, 0.0
            for _, rec in records:
                sc = scene.from_dict(rec.meta["scene"])
                rule = RestRule(sc.ramp_time + t_w + window, window, strain)
                cols = {"time": np.asarray(rec["time"]), "gamma": np.asarray(rec["gamma"])}
                at = first_stop(rule, cols)
                if at is None:
                    continue
                n = at[0]
                ended += 1
                saved += float(cols["time"][-1] - cols["time"][n - 1])
                worst = max(worst, later_rate(cols["time"][::4], cols["gamma"][::4], (n - 1) // 4, window))
            rows.append({"window_s": window, "strain": strain, "records": len(records), "ended_at_rest": ended,
                         "sim_s_saved": saved, "sim_s_total": float(sum(r["time"][-1] for _, r in records)),
                         "worst_later_rate": worst, "bound": strain / window, "within": worst <= strain / window})
    return rows


def table(rows: list[dict], study_dir: str) -> str:
    lines = [f"# Holds at rest: where they stop and whether they stay (`python analysis/hold_rest.py {study_dir}`)",
             "",
             "Every creep hold and every probe that ran its whole length without flowing; the rule applied offline. "
             "`worst later rate`: the fastest |d gamma| / d t over any later stretch of at least one window after "
             "the rest point (every 4th sample), against the bound the carried-on floor uses (strain / window).", "",
             "| window (s) | strain | ended at rest | sim s saved (of total) | worst later rate (1/s) | bound (1/s) "
             "| within |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['window_s']:g} | {r['strain']:g} | {r['ended_at_rest']} of {r['records']} | "
                     f"{r['sim_s_saved']:.1f} ({r['sim_s_total']:.1f}) | {r['worst_later_rate']:.2g} | "
                     f"{r['bound']:.2g} | {'yes' if r['within'] else 'no'} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("study_dir", type=Path)
    ap.add_argument("--out", type=Path, default=Path("hold_rest"))
    ap.add_argument("--t-w", type=float, default=0.05, help="the study's t_w, s (letter: 0.05)")
    args = ap.parse_args(argv)
    recs = unmodulated(args.study_dir)
    rows = sweep(recs, args.t_w)
    outputs.write(args.out, {"study": args.study_dir.name, "t_w": args.t_w, "records": [k for k, _ in recs],
                             "rows": rows}, table(rows, args.study_dir.name),
                  settings=vars(args), scene=outputs.study_scene(args.study_dir))


if __name__ == "__main__":
    main()
