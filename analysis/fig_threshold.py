"""The letter's regime from the kept summaries: the elastic drift against s / sqrt(1 - s^2), and the drift's time course.

Usage::

    python analysis/fig_threshold.py [--letter analysis/letter] [--threshold analysis/threshold] [--out DIR]

Reads only the kept ``summary.json`` files (top level and ``replicas/rNN``)
of the ``letter`` and ``threshold`` studies and writes, into ``--out``
(default: the threshold study's folder):

* ``fig_drift_vs_s.png`` -- each drifting run's elastic drift (strain per
  period over delta / G) against s / sqrt(1 - s^2), s = sigma0 over the
  threshold the letter's formula took on that replica (`sigma_D_letter`:
  from flow in `threshold`, from rest in `letter`), the point medians over
  replicas with their intervals, and the letter's line for a triangle,
  4 s / sqrt(1 - s^2);
* ``fig_drift_windows.png`` -- the full-length runs' elastic drift window by
  window against periods / T_obs (windows that two runs or more share),
  median and range over replicas, one line per level, and the simple
  model's transient from each hold's state (dashed, median over the same runs).

Every number comes from the summaries; nothing is recomputed.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def _load(folder: Path) -> tuple[dict, list[dict]]:
    top = json.loads((folder / "summary.json").read_text())
    reps = [json.loads(p.read_text()) for p in sorted(folder.glob("replicas/r*/summary.json"))]
    return top, reps


def _runs(reps: list[dict], top: dict) -> list[tuple[float, float, tuple, str]]:
    """(s_factor, elastic drift, (level, delta level, frequency), state) of every run with a fit-free elastic drift."""
    states = {}
    for p in top["points"]:
        for r in p.get("runs", []):
            states[(p["sigma0_level"], p["delta_level"], p["freq"], r["replica"])] = r["state"]
    out = []
    for k, rep in enumerate(reps):
        for p in rep["points"]:
            if p.get("s_factor") and p.get("elastic_drift") is not None:
                key = (_level(p, rep, top), round(p["delta"] / p["sigma0"], 6), p["freq"])
                out.append((p["s_factor"], p["elastic_drift"], key, states.get((*key, k), "?")))
    return out


def _level(p: dict, rep: dict, top: dict) -> float:
    """The point's sigma0 level as the study names it (the closest of the study's fractions)."""
    levels = top["study"]["sigma0_fraction"] or top["study"]["sigma0"]
    sig = [c["sigma0"] for c in rep.get("creep", [])]
    if sig:
        order = sorted(sig)
        return levels[min(range(len(order)), key=lambda i: abs(order[i] - p["sigma0"]))]
    return levels[0]


def fig_drift_vs_s(studies: dict[str, tuple[dict, list[dict]]], out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.6), constrained_layout=True)
    colours = {"letter": "tab:blue", "threshold": "tab:red"}
    xs = []
    for name, (top, reps) in studies.items():
        runs = [r for r in _runs(reps, top) if r[3] == "drifting" and r[1] > 0]
        if not runs:
            continue
        x, y = np.array([r[0] for r in runs]), np.array([r[1] for r in runs])
        xs += list(x)
        ax.scatter(x, y, s=10, alpha=0.35, color=colours.get(name, "k"), lw=0,
                   label=f"{name}: each drifting run ({len(runs)})")
        # each point's median over its drifting replicas (each replica's s is its own), one line per (delta, f)
        for dk, f in sorted({(r[2][1], r[2][2]) for r in runs}):
            keys = sorted({r[2] for r in runs if r[2][1:] == (dk, f)})
            gx = [float(np.median([r[0] for r in runs if r[2] == key])) for key in keys]
            gy = [float(np.median([r[1] for r in runs if r[2] == key])) for key in keys]
            ax.plot(gx, gy, "-o", color=colours.get(name, "k"), ms=4, lw=1, alpha=0.35 + 0.65 * min(dk / 0.12, 1),
                    label=f"{name}: median, delta/sigma0 = {dk:g}, {f:g} Hz")
    if xs:
        grid = np.geomspace(min(xs) / 1.3, max(xs) * 1.3, 50)
        ax.plot(grid, 4 * grid, "k--", lw=1, label="the letter (triangle): 4 s / sqrt(1 - s²)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("s / sqrt(1 - s²),  s = σ0 / σ_D (σ_D as the formula took it)")
    ax.set_ylabel("elastic drift: strain per period / (δ / G)")
    ax.set_title("Elastic drift towards the threshold (mindlin_rescale/force)", fontsize=10)
    ax.legend(fontsize=6.5, loc="upper left")
    path = out / "fig_drift_vs_s.png"
    fig.savefig(path, dpi=140)
    plt.close(fig)
    return path


def fig_drift_windows(top: dict, reps: list[dict], out: Path) -> Path | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    full = top["study"].get("full_length_point")
    if not full:
        return None
    dk, f = full
    fig, ax = plt.subplots(figsize=(6.4, 4.4), constrained_layout=True)
    cmap = plt.get_cmap("viridis")
    levels = top["study"]["sigma0_fraction"]
    for i, lv in enumerate(levels):
        # the full-length runs (those with the model's windows beside their own) at this level, replica by replica
        runs = [q for rep in reps for q in rep["points"]
                if q.get("model_windows") and _level(q, rep, top) == lv and abs(q["delta"] / q["sigma0"] - dk) < 1e-6]
        if not runs:
            continue
        tobs = float(np.median([q["T_obs_periods"] for q in runs]))
        meas: dict[tuple[int, int], list[float]] = {}
        model: dict[tuple[int, int], list[float]] = {}
        for q in runs:
            for w in q["drift_windows"]:
                if w["elastic_drift"] is not None:
                    meas.setdefault((w["start"], w["end"]), []).append(w["elastic_drift"])
            for w in q["model_windows"]:
                model.setdefault((w["start"], w["end"]), []).append(w["elastic_drift"])
        keys = [k for k in sorted(meas) if len(meas[k]) >= 2]
        xc = np.array([0.5 * (a + b) / tobs for a, b in keys])
        y = np.array([np.median(meas[k]) for k in keys])
        lo = np.array([min(meas[k]) for k in keys])
        hi = np.array([max(meas[k]) for k in keys])
        c = cmap(i / max(1, len(levels) - 1))
        ax.errorbar(xc, y, yerr=[y - lo, hi - y], fmt="-o", color=c, ms=4, lw=1.2, capsize=2,
                    label=f"s = {lv:g}: {len(runs)} runs, T_obs = {tobs:.0f} periods")
        mk = sorted(model)
        ax.plot([0.5 * (a + b) / tobs for a, b in mk], [np.median(model[k]) for k in mk], "--", color=c, lw=1)
    ax.set_xscale("log")
    ax.set_yscale("log")
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        axis.set_major_formatter(ScalarFormatter())
        axis.set_minor_formatter(NullFormatter())
    ax.axvline(1.0, color="0.6", lw=0.8, ls=":")
    ax.set_xlabel("periods since the modulation started / T_obs  (window centres)")
    ax.set_ylabel("elastic drift: strain per period / (δ / G)")
    ax.set_title(f"The drift's time course, full-length runs, δ/σ0 = {dk:g} at {f:g} Hz\n"
                 "median and range over replicas; dashed: the fluidity model from each hold's state", fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    path = out / "fig_drift_windows.png"
    fig.savefig(path, dpi=140)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--letter", type=Path, default=HERE / "letter")
    p.add_argument("--threshold", type=Path, default=HERE / "threshold")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    out = args.out or args.threshold
    out.mkdir(parents=True, exist_ok=True)
    studies = {"letter": _load(args.letter), "threshold": _load(args.threshold)}
    print(fig_drift_vs_s(studies, out))
    print(fig_drift_windows(*studies["threshold"], out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
