"""Rearrangements against sliding: what goes with the vane's drift, run by run (issue 13, part 5).

Usage::

    python analysis/drift_mechanism.py STUDY_DIR [STUDY_DIR ...] [--out DIR] [--lag FRAMES] [--p P]

Reads one or more replicated studies (``analysis/drift_origin.py`` variants)
whose runs recorded the share of sliding contacts (``sampling.sliding``)
and/or dumped the grains (``sampling.dump_interval``).  Per run, against the
same replica's unmodulated hold over the same span (the hold is the
replica's noise floor, as in the study's own classification):

* **sliding**: the mean share of loaded pair contacts at the Coulomb limit
  over the modulation (after its first period, the load's transient), less
  the hold's mean over the same times;
* **rearrangements**: Falk and Langer's D2min of each grain of the sheared
  annulus (R0 < r < R, below the fill height) over windows of ``--lag`` dump
  frames.  With dumps one modulation period apart and ``--lag 1`` the
  windows are stroboscopic: the reversible, elastic part of the cycle
  cancels and what is left is what the cycle did not undo.  Positions are
  read in float64 from the dump's 10 digits (MDAnalysis's float32 reader
  cannot see a nearly arrested packing move); the values at or below the
  rounding's own D2min (the resolution floor) are not motion.  The event
  threshold is what the replica's *hold* (the same packing at rest under the
  same load) exceeds in one grain-window in 1000
  (:func:`vane_dem.measure.rearrangements.reference_threshold`), not a fixed 0.05 d^2,
  which a cell a few grains wide never reaches; events per grain per window,
  less the hold's share (1e-3 by construction); and the annulus's median
  D2min per window (d^2), less the hold's: how much the typical grain, not
  only the tail, moves out of its neighbours' affine motion in a cycle;
* **drift**: the run's excess creep rate over its hold (1/s, with the
  run's interval) and state, from the study's ``summary.json``.

Then, per point, the medians over replicas (with their order-statistic
intervals), within each replica the log-slope of each excess against delta
at the frequency with the most amplitudes (a mean over replicas with its t
interval, over the amplitudes where that excess is positive), and over all
runs Spearman's rank correlation of the drift with each of the others.  Writes ``OUT/mechanism.json`` and
``OUT/mechanism.md`` (and a figure, ``OUT/mechanism.png``).
"""

from __future__ import annotations

import argparse
import functools
import math
import re
import sys
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from vane_dem import read_study, storage
from vane_dem.measure import rearrangements as rea
from vane_dem.measure import replicas as rp
from vane_dem.study.products.summary import finite_or_none

_NAME = re.compile(r"^(creep|mod)_s([-+.\deE]+)(?:_d([-+.\deE]+)_f([-+.\deE]+))?$")


def _level(delta: float, sigma0: float, levels: list[float]) -> float:
    """The study's delta/sigma0 level nearest to this run's (names carry 6 significant digits)."""
    return min(levels, key=lambda x: abs(x - delta / sigma0))


def runs_of(study_dir: Path) -> dict[int, dict[str, Any]]:
    """Each replica's hold record and modulated records, by (delta/sigma0, f in Hz), with the study's verdict per run."""
    summary = read_study(study_dir)
    levels = sorted({p.delta_level for p in summary.points})
    state = {(r.replica, p.delta_level, p.freq): r for p in summary.points for r in p.runs}
    out: dict[int, dict[str, Any]] = {}
    for rep in summary.replica_list:
        i, runs = rep.index, {}
        hold = None
        for f in sorted((study_dir / rep.folder / "runs").glob("*.h5")):
            m = _NAME.match(f.stem)
            if not m:
                continue
            if m[1] == "creep":
                hold = f
                continue
            key = (_level(float(m[3]), float(m[2]), levels), float(m[4]))
            run = state.get((i,) + key)
            runs[key] = {"path": f, "state": None if run is None else run.state,
                         "excess": None if run is None else run.excess}
        out[i] = {"hold": hold, "runs": runs, "sigma_Y": rep.sigma_Y}
    return out


def _t_mod(rec: storage.Record) -> float:
    """When the modulation starts in a run, s (the load's ramp, then the hold t_w)."""
    p = rec.meta["scene"]["protocol"]
    rate = float(p["ramp_rate"])  # "inf": a step load
    return (p["sigma0"] / rate if math.isfinite(rate) else 0.0) + float(p["t_w"])


def sliding_share(rec: storage.Record, t_from: float, t_to: float) -> float | None:
    """Mean share of sliding contacts over the samples in [t_from, t_to) s (None if not recorded)."""
    ts = rec.timeseries
    if "sliding_fraction" not in ts:
        return None
    t, s = np.asarray(ts["time"]), np.asarray(ts["sliding_fraction"])
    sel = (t >= t_from) & (t < t_to)
    return float(np.mean(s[sel])) if sel.any() else None


def d2min_windows(rec: storage.Record, path: Path, lag: int):
    """The D2min analysis (per neighbour, m^2) of the annulus's grains, windows of ``lag`` frames; None without a dump.

    The study's own analysis (:class:`vane_dem.measure.rearrangements.Rearrangements`,
    positions in float64 from the dump's text: a nearly arrested packing
    moves less in a period than MDAnalysis's float32 reader resolves) with
    every window's values kept: its ``results`` (``times``, the windows' end
    times, s; ``window``, s; ``d2min_values``, per window those of the grains
    inside the annulus at its start; ``noise_floor_m2``, the largest
    per-neighbour D2min that the text's rounding alone can give).
    """
    dump = path.with_suffix(".dump")
    if not dump.is_file() or dump.stat().st_size == 0:
        return None
    sc = rec.meta["scene"]
    shell = rea.Shell(r_in=sc["vane"]["R0"], r_out=sc["cell"]["R"], z_lo=0.0, z_hi=sc["grains"]["fill_height"])
    # cutoff: the first neighbour shell, as the study's own D2min (the analysis's default 1.5 d)
    return rea.Rearrangements.from_dump(dump, timestep=float(rec.meta["run"]["dt"]), diameter=sc["grains"]["diameter"],
                                        shell=shell, lag=lag, per_neighbour=True, keep_values=True).run().results


def _share_above(v: np.ndarray, threshold: float) -> float:
    return float(np.mean(v > threshold))


def _median_in(v: np.ndarray, unit: float) -> float:
    return float(np.median(v)) / unit


def _per_window(res, stat, t_from: float, t_to: float) -> float | None:
    """Mean over the windows lying wholly in [t_from, t_to] s of ``stat`` of each window's D2min values."""
    per = [stat(v) for tt, v in zip(res.times, res.d2min_values)
           if v.size and tt - res.window >= t_from - 1e-12 and tt <= t_to + 1e-12]
    return float(np.mean(per)) if per else None


def measure(study_dir: Path, *, lag: int = 1, p: float = 1e-3) -> dict[str, Any]:
    """Per run of one study: drift, sliding and rearrangement excesses over the replica's hold."""
    rows, thresholds = [], {}
    for rep, d in runs_of(study_dir).items():
        if d["hold"] is None:
            continue
        hold = storage.read_record(d["hold"])
        recs = {key: storage.read_record(r["path"]) for key, r in d["runs"].items()}
        hold_win = d2min_windows(hold, d["hold"], lag)
        thr = None
        if hold_win is not None:
            # the hold's load transient is left out of its bulk: from the modulated runs' start, as their windows
            t0 = min((_t_mod(rec) for rec in recs.values()), default=0.0)
            diameter = hold.meta["scene"]["grains"]["diameter"]
            thr = rea.reference_threshold(hold_win, diameter=diameter, t_from=t0, p=p)
            thresholds[rep] = thr | {"diameter": diameter, "window_s": hold_win.window}
        for (level, freq), r in sorted(d["runs"].items()):
            rec = recs[(level, freq)]
            t_end = float(np.asarray(rec.timeseries["time"])[-1])
            t_from = _t_mod(rec) + 1.0 / freq
            slide = sliding_share(rec, t_from, t_end)
            slide0 = sliding_share(hold, t_from, t_end)
            row = {"replica": rep, "delta_level": level, "freq": freq, "state": r["state"], "excess": r["excess"],
                   "t_end": t_end, "sliding": slide, "sliding_hold": slide0,
                   "sliding_excess": None if slide is None or slide0 is None else slide - slide0}
            win = d2min_windows(rec, r["path"], lag) if thr is not None else None
            if win is not None:
                share = functools.partial(_share_above, threshold=thr["threshold_m2"])
                median = functools.partial(_median_in, unit=thresholds[rep]["diameter"] ** 2)
                ev, ev0 = (_per_window(w, share, t_from, t_end) for w in (win, hold_win))
                md, md0 = (_per_window(w, median, t_from, t_end) for w in (win, hold_win))
                row |= {"events": ev, "events_hold": ev0,
                        "events_excess": None if ev is None or ev0 is None else ev - ev0,
                        "d2min_median": md, "d2min_median_hold": md0,
                        "d2min_excess": None if md is None or md0 is None else md - md0}
            rows.append(row)
    return {"study": str(study_dir), "lag_frames": lag, "p": p, "thresholds": thresholds, "runs": rows}


def _positive(x) -> bool:
    return x is not None and math.isfinite(x) and x > 0


def _amplitude_frequency(rows: list[dict]) -> float | None:
    """The frequency (Hz) with the most amplitudes: where the slopes in delta are taken."""
    freqs = [r["freq"] for r in rows]
    return max(sorted(set(freqs)), key=lambda f: len({r["delta_level"] for r in rows if r["freq"] == f}), default=None)


def digest(m: dict[str, Any]) -> dict[str, Any]:
    """Per point over replicas, the within-replica slopes in delta, and the rank correlations over runs."""
    rows = m["runs"]
    if not rows:
        return {"points": [], "slopes": {}, "spearman": {}}
    f0 = _amplitude_frequency(rows)
    quantities = ("drift", "sliding_excess", "events_excess", "d2min_excess")

    def value(r, q):
        return (r["excess"] or [None])[0] if q == "drift" else r.get(q)

    points = []
    for level, freq in sorted({(r["delta_level"], r["freq"]) for r in rows}, key=lambda k: (k[1], k[0])):
        at = [r for r in rows if (r["delta_level"], r["freq"]) == (level, freq)]
        points.append({"delta_level": level, "freq": freq, "states": [r["state"] for r in at],
                       **{q: rp.replica_median([value(r, q) for r in at]).as_dict() for q in quantities}})
    slopes = {}
    for q in quantities:
        by = {}
        for rep in sorted({r["replica"] for r in rows}):
            at = [r for r in rows if r["replica"] == rep and r["freq"] == f0 and _positive(value(r, q))]
            by[rep] = ([r["delta_level"] for r in at], [value(r, q) for r in at])
        slopes[q] = rp.paired_exponent(by).as_dict()
    spearman = {}
    for q in quantities[1:]:
        pairs = [(value(r, "drift"), value(r, q)) for r in rows
                 if value(r, "drift") is not None and value(r, q) is not None]
        if len(pairs) >= 4:
            res = stats.spearmanr(*zip(*pairs))
            spearman[q] = {"rho": float(res.statistic), "p": float(res.pvalue), "n": len(pairs)}
    return {"freq": f0, "points": points, "slopes": slopes, "spearman": spearman}


def _iv(d: dict) -> str:
    def n(x):
        return "-" if x is None or not math.isfinite(x) else f"{x:.3g}"
    return f"{n(d['estimate'])} [{n(d['lo'])}, {n(d['hi'])}]"


def markdown(name: str, m: dict[str, Any], g: dict[str, Any]) -> str:
    """One study's tables."""
    out = [f"## `{name}`", ""]
    if m["thresholds"]:
        out += ["D2min event threshold per replica: what its hold exceeds in a share "
                f"{m['p']:g} of its grain-windows (window {next(iter(m['thresholds'].values()))['window_s']:.4g} s):",
                ""]
        out += [f"* r{k:02d}: {t['threshold']:.3g} d^2 ({t['basis']}; the hold's median "
                f"{t['median']:.3g} d^2, {100 * t['below_floor']:.0f} % of its {t['n']} values at or "
                "below the rounding floor)" for k, t in m["thresholds"].items()]
        out.append("")
    out += ["Per point, medians over replicas [order-statistic interval]: excess drift over the hold (1/s), excess "
            "share of sliding contacts, excess share of annulus grains rearranging per window, excess of the "
            "annulus's median D2min per window (d^2).", "",
            "| delta/sigma0 @ f | states | drift excess | sliding excess | events excess | median D2min excess |",
            "|---|---|---|---|---|---|"]
    for p in g["points"]:
        out.append(f"| {p['delta_level']:g} @ {p['freq']:g} Hz | {''.join((s or '?')[0] for s in p['states'])} | "
                   f"{_iv(p['drift'])} | {_iv(p['sliding_excess'])} | {_iv(p['events_excess'])} | "
                   f"{_iv(p['d2min_excess'])} |")
    out += ["", f"Within-replica log-slope in delta at {g.get('freq', 0):g} Hz (mean over replicas, t interval; "
            "only where the excess is positive): " + "; ".join(f"{q}: {_iv(s)} (n = {s['n']})"
                                                              for q, s in g["slopes"].items()) + ".", ""]
    if g["spearman"]:
        out += ["Spearman rank correlation of the drift excess with, over all runs: " + "; ".join(
            f"{q}: rho = {s['rho']:.2f} (p = {s['p']:.2g}, n = {s['n']})" for q, s in g["spearman"].items()) + ".", ""]
    return "\n".join(out)


def figure(results: list[tuple[str, dict]], path: Path) -> None:
    """Drift, sliding and rearrangement excesses against delta, one line per replica, a panel each."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    qs = (("drift", "excess drift (1/s)"), ("sliding_excess", "excess sliding share"),
          ("events_excess", "excess rearranging share / window"), ("d2min_excess", "excess median D2min / window (d^2)"))
    fig, axes = plt.subplots(1, 4, figsize=(16, 3.6), constrained_layout=True)
    for (name, m), colour in zip(results, plt.rcParams["axes.prop_cycle"].by_key()["color"]):
        rows = m["runs"]
        f0 = _amplitude_frequency(rows)
        for rep in sorted({r["replica"] for r in rows}):
            at = sorted((r for r in rows if r["replica"] == rep and r["freq"] == f0), key=lambda r: r["delta_level"])
            for ax, (q, _) in zip(axes, qs):
                pts = [(r["delta_level"], (r["excess"] or [None])[0] if q == "drift" else r.get(q)) for r in at]
                pts = [(x, y) for x, y in pts if _positive(y)]
                if pts:
                    ax.plot(*zip(*pts), "o-", color=colour, alpha=0.7, label=name if rep == 0 else None)
    levels = sorted({r["delta_level"] for _, m in results for r in m["runs"]})
    for ax, (_, label) in zip(axes, qs):
        ax.set(xscale="log", yscale="log", xlabel="delta / sigma0", ylabel=label)
        ax.set_xticks(levels, [f"{x:g}" for x in levels])
        ax.xaxis.set_minor_formatter(plt.NullFormatter())
    axes[0].legend(fontsize=8)
    storage.save_figure(fig, path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("studies", nargs="+", help="replicated study folders (with summary.json)")
    ap.add_argument("--out", required=True, help="folder for mechanism.json, mechanism.md and mechanism.png")
    ap.add_argument("--lag", type=int, default=1, help="D2min window, dump frames")
    ap.add_argument("--p", type=float, default=1e-3, help="event threshold: the share of the hold's values above it")
    a = ap.parse_args(argv)
    out = Path(a.out)
    results, text = [], ["# Rearrangements against sliding", "",
                         "Written by `analysis/drift_mechanism.py` (its docstring says what each number is).", ""]
    for s in a.studies:
        d = Path(s)
        m = measure(d, lag=a.lag, p=a.p)
        g = digest(m)
        name = f"{d.parent.name}/{d.name}"
        results.append((name, m))
        text.append(markdown(name, m, g))
        m["digest"] = g
    storage.write_json(out / "mechanism.json", finite_or_none({name: m for name, m in results}))
    storage.write_text(out / "mechanism.md", "\n".join(text))
    figure(results, out / "mechanism.png")
    sys.stdout.write("\n".join(text))
    return 0


if __name__ == "__main__":
    sys.exit(main())
