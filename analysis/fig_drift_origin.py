"""Figures of the drift-origin sweep: the drift against delta, stiffness and size, per variant and replica.

Usage::

    python analysis/fig_drift_origin.py [SWEEP_DIR] [--out DIR]

Reads what ``analysis/drift_origin.py`` wrote (each variant's
``summary.json`` and ``table.json``; the kept copy in
``analysis/drift_origin/`` is enough) and draws ``drift_delta.png`` (excess
creep rate over the hold, per replica, against delta/sigma0 at 40 Hz, one
panel per variant, the letter's slope 1 for reference), and, where a trend
group ran (:data:`drift_origin.TRENDS`), ``drift_<group>.png``:
``drift_stiffness.png``, ``drift_size.png``, ``drift_timestep.png`` and
``drift_rescale_size.png`` (strain per cycle at the group's point against
the stiffness number, R0/d or dt/t_R, with the fitted power law and its
value at the letter's setting, or at the finest step).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import drift_origin as do
import numpy as np

from vane_dem import storage

HERE = Path(__file__).resolve().parent


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def drift_delta(sweep: Path, path: Path, freq: float = 40.0) -> Path | None:
    """Per variant, each replica's excess drift (and its interval) against delta/sigma0 at ``freq``."""
    studies = [(v, do.folder(sweep, v)) for v in do.VARIANTS if (do.folder(sweep, v) / "summary.json").is_file()]
    if not studies:
        return None
    plt = _plt()
    cols = min(3, len(studies))
    rows = -(-len(studies) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 3.3 * rows), sharex=True, sharey=True,
                             constrained_layout=True, squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, (v, d) in zip(axes.flat, studies):
        runs = do.replica_runs(d)
        for rep in sorted({k[0] for k in runs}):
            pts = sorted((k[1], r["excess"]) for k, r in runs.items() if k[0] == rep and k[2] == freq
                         and r["excess"] and None not in r["excess"])
            x = np.array([p[0] for p in pts])
            e = np.array([p[1] for p in pts])
            c = colours[rep % len(colours)]
            ok = e[:, 1] > 0  # resolved above the hold: a point with its interval
            ax.errorbar(x[ok], e[ok, 0], yerr=[e[ok, 0] - e[ok, 1], e[ok, 2] - e[ok, 0]], fmt="o-", color=c,
                        ms=4, capsize=2, label=f"r{rep:02d}")
            up = ~ok & (e[:, 2] > 0)  # not resolved: its upper bound only
            ax.plot(x[up], e[up, 2], "v", color=c, ms=5, alpha=0.6)
        xs = np.array([0.03, 0.24])
        ax.plot(xs, 1e-5 * xs / 0.24, "k--", lw=1, label="slope 1 (letter)")
        ax.set(xscale="log", yscale="log", title=f"{v.group}/{v.name}", xlabel="delta / sigma0")
        levels = sorted({k[1] for k in runs if k[2] == freq})
        ax.set_xticks(levels, [f"{x:g}" for x in levels])
        ax.xaxis.set_minor_formatter(plt.NullFormatter())
        ax.grid(alpha=0.3, which="both")
    for ax in axes[:, 0]:
        ax.set_ylabel(f"excess drift over hold at {freq:g} Hz (1/s)")
    for ax in list(axes.flat)[len(studies):]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=7)
    fig.suptitle("points with intervals: resolved above the replica's hold; triangles: upper bounds only")
    storage.save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def drift_trend(table: dict, group: str, path: Path) -> Path | None:
    """Strain per cycle across a trend group's settings (replicas beyond their hold), the power law and its extrapolation."""
    st = (table.get("trends") or {}).get(group)
    if not st:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5, 3.6), constrained_layout=True)
    for r in st["settings"]:
        sp = r["strain_per_cycle"]
        if sp["estimate"] is not None and np.isfinite(sp["estimate"]):
            lo, hi = sp["lo"], sp["hi"]
            yerr = None if lo is None or not np.isfinite(lo) else [[sp["estimate"] - lo], [hi - sp["estimate"]]]
            ax.errorbar([r["x"]], [sp["estimate"]], yerr=yerr, fmt="o", color="C0", capsize=3)
    law = st["strain_per_cycle"]
    b, at = law["exponent"], law["at"]
    if np.isfinite(b["estimate"]):
        xs = [r["x"] for r in st["settings"]] + [st["at"]]
        kk = np.geomspace(min(xs), max(xs), 50)  # the settings and the value quoted, on either side
        ax.plot(kk, law["prefactor"] * kk ** b["estimate"], "C1-",
                label=f"b = {b['estimate']:.2g} [{b['lo']:.2g}, {b['hi']:.2g}]")
        ax.errorbar([st["at"]], [at["estimate"]], yerr=[[at["estimate"] - at["lo"]], [at["hi"] - at["estimate"]]],
                    fmt="s", color="C1", capsize=3, label=f"the law at {st['x']} = {st['at']:g}")
    d, f = st["point"]
    ax.set(xscale="log", yscale="log", xlabel=st["x"], ylabel="strain per cycle",
           title=f"{group}: delta/sigma0 = {d:g} at {f:g} Hz\nmedian over replicas")
    ticks = sorted({r["x"] for r in st["settings"]} | {st["at"]})
    ax.set_xticks(ticks, [f"{t:.3g}" for t in ticks])  # R0/d 2-4 and dt 0.1-0.25 sit within one decade
    ax.xaxis.set_minor_formatter(plt.NullFormatter())
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both")
    storage.save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    import json

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("sweep", nargs="?", default=str(HERE / "drift_origin"))
    ap.add_argument("--out", help="figure folder (default: the sweep folder)")
    a = ap.parse_args(argv)
    sweep = Path(a.sweep)
    out = Path(a.out or sweep)
    made = [drift_delta(sweep, out / "drift_delta.png")]
    table = sweep / "table.json"
    if table.is_file():
        t = json.loads(table.read_text())
        made += [drift_trend(t, g, out / f"drift_{g}.png") for g in do.TRENDS]
    for p in made:
        if p:
            print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
