"""The top-level products of a study over replicas: summary.json and report.md from one :class:`Aggregate`.

``summary.json`` keeps every key of a single-packing summary, at replica
level (``sigma_Y``, ``G``, ``a``, ``r``, ``sigma_D`` are medians over
replicas with an interval from their scatter; each point's
``gamma_dot_inf``, ``eta_dem``, ``eta_pred`` and ``ratio`` are medians over
its drifting replicas) and adds ``replicas``, ``G_inphase``, ``verdict`` and,
per point, ``n_replicas``, ``fraction_drifting`` (with ``_ci``),
``strain_per_cycle`` (with ``_ci``) and ``eta_dem_ci``.  Each replica's own
products are in ``replicas/rNN/``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__, provenance, storage
from ..analysis import replicas as rp
from ..fluidity import theory
from .aggregate import Aggregate
from .results import RunInfo
from .summary import finite_or_none
from .verdict import PointStats

UNITS = {"sigma_Y": "Pa", "G": "Pa", "a": "1", "r": "1", "sigma_D": "Pa", "G_inphase": "Pa"}


def interval_json(iv: rp.Interval, units: str, method: str | None = None) -> dict[str, Any]:
    """A replica-level value: estimate, interval, units, how many replicas, and how."""
    out = {"value": iv.estimate, "ci": [iv.lo, iv.hi], "level": iv.level, "n_replicas": iv.n, "units": units,
           "method": method or iv.method}
    if not iv.finite:
        out["reason"] = iv.method or "not determined"
    return out


def verdict_json(agg: Aggregate) -> dict[str, dict]:
    """``summary.json`` ``verdict``: one entry per claim (estimate, ci, expected, status, n_runs, why)."""
    return {c.name: {k: v for k, v in c.as_dict().items() if k != "name"} for c in agg.claims}


def _median(vals: list[float]) -> float | None:
    vals = [v for v in vals if v is not None and math.isfinite(v)]
    return float(np.median(vals)) if vals else None


def point_json(agg: Aggregate, ps: PointStats) -> dict[str, Any]:
    """One point over replicas: the single-packing keys at replica level, and the replica statistics."""
    runs = [r for r in agg.runs if (r.level, r.delta_key, r.freq) == (ps.level, ps.delta_key, ps.freq)]
    drifting = [r for r in runs if r.drifting]
    gdot = _median([r.gamma_dot_inf for r in drifting])
    eta_pred = _median([r.eta_pred for r in drifting])
    ratio = _median([r.eta / r.eta_pred for r in drifting if r.eta_pred])
    delta = _median([r.delta for r in runs])
    out = {
        "name": f"level{ps.level:g}_delta{ps.delta_key:g}_f{ps.freq:g}", "sigma0_level": ps.level,
        "sigma0": _median([r.sigma0 for r in runs]), "delta_level": ps.delta_key, "delta": delta, "freq": ps.freq,
        "R_sigma": theory.r_sigma(delta, ps.freq) if delta else None, "status": "complete" if drifting else "no drift",
        "n_replicas": ps.n_replicas, "states": ps.states,
        "fraction_drifting": ps.fraction_drifting.estimate,
        "fraction_drifting_ci": [ps.fraction_drifting.lo, ps.fraction_drifting.hi],
        "gamma_dot_inf": gdot, "strain_per_cycle": ps.strain_per_cycle.estimate,
        "strain_per_cycle_ci": [ps.strain_per_cycle.lo, ps.strain_per_cycle.hi],
        "strain_per_cycle_gmean": ps.strain_per_cycle_gmean.estimate,
        "strain_per_cycle_gmean_ci": [ps.strain_per_cycle_gmean.lo, ps.strain_per_cycle_gmean.hi],
        "eta_dem": ps.eta_dem.estimate if drifting else None, "eta_dem_ci": [ps.eta_dem.lo, ps.eta_dem.hi],
        "eta_dem_gmean": ps.eta_dem_gmean.estimate, "eta_pred": eta_pred, "ratio": ratio if drifting else None,
        "units": {"sigma0": "Pa", "delta": "Pa", "freq": "Hz", "R_sigma": "Pa/s", "gamma_dot_inf": "1/s",
                  "strain_per_cycle": "1", "eta_dem": "Pa s", "eta_pred": "Pa s", "ratio": "1"},
    }
    if not drifting:
        out["reason"] = ps.reason
    return out


def replicated_summary(sc, agg: Aggregate, info: dict[str, RunInfo], wall_s: float) -> dict:
    """The top-level summary.json of a study over replicas."""
    reps = []
    for o in agg.replicas:
        reps.append({"index": o.index, "seed": o.seed, "folder": f"replicas/r{o.index:02d}",
                     "sigma_Y": None if o.results is None else o.results.threshold.sigma_Y.value,
                     "G_inphase": o.G_inphase, "reason": o.reason})
    points = [point_json(agg, ps) for ps in agg.points]
    summary = {
        "layout": "vane_dem_study_summary", "layout_version": "1.1", "vane_dem": __version__, "scene": sc.name,
        "units_system": "SI", "replicas": len(agg.replicas), "replica_list": reps,
        **{k: interval_json(getattr(agg, k), UNITS[k]) for k in ("sigma_Y", "sigma_D", "G", "a", "r")},
        "G_inphase": interval_json(agg.G_inphase, "Pa", "lock-in G' at the modulation frequency, median over each "
                                                        "replica's runs, then over replicas"),
        "verdict": verdict_json(agg), "points": points,
        "creep": [], "fig3_lines": {}, "fit": None,
        "fit_error": "one fit per replica: see replicas/rNN/summary.json (medians above)",
        "study": agg.spec.as_dict(),
        "runs": {k: {"reused": v.reused, "ok": v.ok, "wall_s": v.wall_s, "error": v.error} for k, v in info.items()},
        "timing": {"runs_wall_s": wall_s}, "rearrangements": [],
        "unresolved_points": sum(1 for p in points if p["status"] != "complete"),
        "provenance": provenance.collect(scene=sc),
    }
    return finite_or_none(summary)


def _cell(x: Any, fmt: str = ".3g") -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


def verdict_markdown(verdict: dict[str, dict]) -> list[str]:
    """The verdict table a report opens with."""
    lines = ["## Verdict", "", "| claim | estimate | 95 % CI | expected | status | runs | why |", "|---|---|---|---|---|---|---|"]
    for name, c in verdict.items():
        lo, hi = c["ci"]
        lines.append(f"| `{name}` | {_cell(c['estimate'])} | [{_cell(lo)}, {_cell(hi)}] | {_cell(c['expected'], 'g')} "
                     f"| **{c['status']}** | {c['n_runs']} | {c['why']} |")
    return lines + [""]


def replicated_report(summary: dict) -> str:
    """report.md of a study over replicas: the verdict first, then the points and the replicas."""
    L = [f"# vane_dem study over {summary['replicas']} replicas: scene `{summary['scene']}`", ""]
    L += verdict_markdown(summary["verdict"])
    gi = summary["G_inphase"]
    L += [f"In-phase modulus G' = {_cell(gi['value'])} Pa, CI [{_cell(gi['ci'][0])}, {_cell(gi['ci'][1])}] "
          f"({gi['n_replicas']} replicas). sigma_Y = {_cell(summary['sigma_Y']['value'])} Pa, CI "
          f"[{_cell(summary['sigma_Y']['ci'][0])}, {_cell(summary['sigma_Y']['ci'][1])}].", "",
          "## Points over replicas", "",
          "Drift statistics over the drifting replicas only; the fraction drifting is over decided runs "
          "(drifting or arrested), with a Wilson interval.", "",
          "| sigma0 level | delta level | f (Hz) | replicas | drifting / arrested / flowing / undecided | "
          "fraction drifting (CI) | strain/cycle (CI) | eta_DEM (Pa s, CI) | eta_pred (Pa s) | ratio |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for p in summary["points"]:
        fr, sp, et = p["fraction_drifting_ci"], p["strain_per_cycle_ci"], p["eta_dem_ci"]
        st = p["states"]
        L.append(f"| {p['sigma0_level']:g} | {p['delta_level']:g} | {p['freq']:g} | {p['n_replicas']} | "
                 f"{st['drifting']} / {st['arrested']} / {st['flowing']} / {st['undecided']} | {_cell(p['fraction_drifting'], '.2f')} [{_cell(fr[0], '.2f')}, "
                 f"{_cell(fr[1], '.2f')}] | {_cell(p['strain_per_cycle'])} [{_cell(sp[0])}, {_cell(sp[1])}] | "
                 f"{_cell(p['eta_dem'])} [{_cell(et[0])}, {_cell(et[1])}] | {_cell(p['eta_pred'])} | "
                 f"{_cell(p['ratio'])} |")
    L += ["", "## Replicas", "", "| replica | seed | sigma_Y (Pa) | G' (Pa) | report |", "|---|---|---|---|---|"]
    for r in summary["replica_list"]:
        rep = f"[report]({r['folder']}/report.md)" if r["reason"] is None else r["reason"]
        L.append(f"| {r['index']} | {r['seed']} | {_cell(r['sigma_Y'])} | {_cell(r['G_inphase'])} | {rep} |")
    return "\n".join(L) + "\n"


def write_replicated(sc, agg: Aggregate, info: dict[str, RunInfo], out: Path, *, wall_s: float) -> dict:
    """Write the top-level summary.json and report.md of a study over replicas; return the summary."""
    summary = replicated_summary(sc, agg, info, wall_s)
    storage.write_json(out / "summary.json", summary)
    storage.write_text(out / "report.md", replicated_report(summary))
    return summary
