"""What a decided point costs, measured, and what a 64-replica study would take: the README's cost table.

Usage::

    python analysis/cost_table.py --study letter=letter_out --study demo=demo_out [--out analysis/cost_table]

Each ``--study LABEL=DIR`` is a finished study folder (its ``summary.json``
and its records under ``replicas/rNN/runs/``).  Written: ``OUT.md`` (the
table README copies) and ``OUT.json`` (every number, with units).

Measured, from the study's own ``summary.json``: the points decided on
every replica, the median and worst core-seconds per decided point (its
runs plus its shares of holds, ramps, probes and packings), the study's
core-seconds and its wall time on the workers it had.

Projected, not measured, for 64 replicas (the replicas are independent, so
the work scales with their number):

* core-seconds: ``64 / replicas`` times the measured runs, packings and
  analysis (analysis core-s = its wall time x the workers, the replicas'
  analyses running side by side);
* wall time on N cores: that work over N cores at the core occupancy the
  measured study reached (its core-seconds of records over workers x
  wall time of its runs: the cores idle at the tail of each wave), and no
  less than the critical path -- the longest replica's chain of records
  that run one after another: packing, ramp, its longest hold followed by
  that level's longest modulated run, and its probes (one per wave; the
  first runs beside the first segment and the others before the
  lengthenings, so counting them all makes the chain an upper bound),
  each record's own cost with every lengthening
  (:func:`vane_dem.study.over_replicas.cost.record_cost`; one core per record, as the
  bundled studies run), plus its analysis.  On 2 cores the first term
  rules, on a 64-core cluster it may be the second.

Units: s (core-s and wall s), SI throughout.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tomllib
from pathlib import Path
from typing import Any

from vane_dem import storage
from vane_dem.scene import loading
from vane_dem.study.over_replicas import cost

HERE = Path(__file__).resolve().parent / "cost_table"
#: the study size the table projects to, replicas
TARGET_REPLICAS = 64
#: the cores of the two projections: this machine's, and a Dask cluster's
PROJECTED_CORES = (2, 64)


def _role(name: str) -> str:
    """The role of a record by its file name (the study's naming: ramp, creep_*, probe_*, mod_*)."""
    for role in ("ramp", "creep", "probe", "mod"):
        if name.startswith(role):
            return role
    return "other"


def _level(name: str) -> str:
    """The sigma0 tag a creep or modulated record carries (``creep_s<sigma0>``, ``mod_s<sigma0>_d..``)."""
    return name.split("_")[1]


def critical_path(study_dir: Path) -> dict[str, Any]:
    """The longest replica's chain of records that run one after another, core-s of one core (see module doc)."""
    chains = {}
    for rep in sorted((study_dir / "replicas").glob("r*")):
        recs = {p.stem: cost.record_cost(p) for p in sorted((rep / "runs").glob("*.h5"))}
        if not recs or any(c.core_s is None for c in recs.values()):
            continue
        by = {role: {n: c.core_s for n, c in recs.items() if _role(n) == role} for role in ("ramp", "creep", "probe", "mod")}
        pack = max((c.packing_core_s or 0.0) for c in recs.values())
        hold_then_mod = max((h + max((m for n, m in by["mod"].items() if _level(n) == _level(hn)), default=0.0)
                             for hn, h in by["creep"].items()), default=0.0)
        chains[rep.name] = pack + sum(by["ramp"].values()) + sum(by["probe"].values()) + hold_then_mod
    if not chains:
        return {"core_s": None, "replica": None, "reason": "no costed records under replicas/rNN/runs"}
    worst = max(chains, key=chains.get)
    return {"core_s": chains[worst], "replica": worst}


def study_row(label: str, study_dir: Path) -> dict[str, Any]:
    """One row of the table: what the study at ``study_dir`` measured, and its 64-replica projections."""
    s = json.loads((study_dir / "summary.json").read_text())
    tm = s.get("timing") or {}
    pts = s.get("points") or []
    n_rep = int(s.get("replicas") or 0)
    decided = [p["core_seconds"] for p in pts if p.get("decided") and p.get("core_seconds") is not None]
    on_all = [p["core_seconds"] for p in pts
              if p.get("decided_replicas") == p.get("n_replicas") and p.get("core_seconds") is not None]
    every = [p["core_seconds"] for p in pts if p.get("core_seconds") is not None]
    runs, packs = tm.get("runs_core_s"), tm.get("packings_core_s")
    workers, runs_wall, analysis_wall = tm.get("workers"), tm.get("runs_wall_s"), tm.get("analysis_wall_s")
    row: dict[str, Any] = {
        "label": label, "scene": s.get("scene"), "tangential": _law(study_dir, s), "replicas": n_rep, "points": len(pts),
        "points_decided": len(decided), "points_decided_on_all_replicas": len(on_all),
        "decided_point_core_s_median": statistics.median(decided) if decided else None,
        "decided_point_core_s_worst": max(decided) if decided else None,
        "point_decided_on_all_core_s_median": statistics.median(on_all) if on_all else None,
        "point_decided_on_all_core_s_worst": max(on_all) if on_all else None,
        "point_core_s_median": statistics.median(every) if every else None,
        "runs_core_s": runs, "packings_core_s": packs, "analysis_wall_s": analysis_wall,
        "runs_wall_s": runs_wall, "wall_s": tm.get("wall_s"), "workers": workers,
    }
    if None in (runs, packs, workers, runs_wall, analysis_wall) or not n_rep or runs_wall <= 0:
        row["projection_reason"] = "the summary lacks timing or core-seconds"
        return row
    occupancy = min(1.0, (runs + packs) / (workers * runs_wall))
    analysis_core = analysis_wall * workers
    scale = TARGET_REPLICAS / n_rep
    chain = critical_path(study_dir)
    row.update(occupancy=occupancy, critical_path=chain,
               projected_core_s=scale * (runs + packs + analysis_core))
    for cores in PROJECTED_CORES:
        spread = scale * ((runs + packs) / occupancy + analysis_core) / cores
        floor = None if chain["core_s"] is None else chain["core_s"] + analysis_core / n_rep
        row[f"projected_wall_s_{cores}_cores"] = spread if floor is None else max(spread, floor)
    return row


def _law(study_dir: Path, summary: dict) -> str | None:
    """The runs' tangential law (``run_contact`` where set, else ``grains``).

    From a record's stored scene; where the records were not kept (a study
    folder of only its products), from the scene text and ``--set``
    overrides in the summary's provenance, built as the study built it (a
    Python caller's overrides are not in the provenance: for such a study
    only its records say the law).
    """
    for path in sorted(study_dir.glob("replicas/r*/runs/mod_*.h5"))[:1]:
        sc = storage.read_record(path).meta.get("scene") or {}
        return (sc.get("run_contact") or {}).get("tangential") or (sc.get("grains") or {}).get("tangential")
    prov = summary.get("provenance") or {}
    text = (prov.get("scene") or {}).get("text")
    if not text:
        return None
    raw = tomllib.loads(text)
    for key, value in (prov.get("overrides") or {}).items():
        loading.apply_override(raw, key, value)
    sc = loading.build_scene(raw)
    return sc.run_contact.tangential or sc.grains.tangential


def _fmt(x: float | None, unit: str = "") -> str:
    if x is None or not math.isfinite(x):
        return "-"
    if unit == "h":
        return f"{x / 3600:.2g} h" if x >= 3600 else f"{x / 60:.2g} min"
    return f"{x:,.0f}"


def markdown(rows: list[dict[str, Any]]) -> str:
    """The table (core-s: one core's seconds; walls measured on the machine the study ran on)."""
    out = ["| scene (law) | replicas | points decided on every replica | core-s per such point, median (worst) "
           "| points also within +-30 % | study wall, measured (workers) "
           f"| {TARGET_REPLICAS} replicas: core-hours "
           + "".join(f"| {TARGET_REPLICAS} replicas on {c} cores, wall " for c in PROJECTED_CORES) + "|",
           "|---" * (7 + len(PROJECTED_CORES)) + "|"]
    for r in rows:
        med, worst = r["point_decided_on_all_core_s_median"], r["point_decided_on_all_core_s_worst"]
        core_h = r.get("projected_core_s")
        out.append(
            f"| `{r['scene']}` ({r['tangential'] or '-'}) | {r['replicas']} | {r['points_decided_on_all_replicas']} "
            f"of {r['points']} | {_fmt(med)} ({_fmt(worst)}) | {r['points_decided']} | "
            f"{_fmt(r['wall_s'], 'h')} ({r['workers']}) | {f'{core_h / 3600:.2g}' if core_h else '-'} "
            + "".join(f"| {_fmt(r.get(f'projected_wall_s_{c}_cores'), 'h')} " for c in PROJECTED_CORES) + "|")
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--study", action="append", required=True, metavar="LABEL=DIR",
                   help="a finished study folder (repeatable)")
    p.add_argument("--out", type=Path, default=HERE, help=f"stem of the files written (default {HERE})")
    args = p.parse_args(argv)
    rows = []
    for item in args.study:
        label, _, folder = item.partition("=")
        if not folder or not (Path(folder) / "summary.json").is_file():
            p.error(f"--study {item!r}: give LABEL=DIR with DIR a finished study folder (its summary.json)")
        rows.append(study_row(label, Path(folder)))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    units = {"core_s": "s", "wall_s": "s", "occupancy": "1"}
    # the command with each study folder by its own name only: where it lay on the machine is nobody's business
    studies = [f"--study {lab}={Path(folder).name}" for lab, _, folder in (x.partition("=") for x in args.study)]
    args.out.with_suffix(".json").write_text(json.dumps({"rows": rows, "units": units,
                                                         "command": " ".join(["python analysis/cost_table.py",
                                                                              *studies])}, indent=1) + "\n")
    args.out.with_suffix(".md").write_text(markdown(rows))
    sys.stdout.write(markdown(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
