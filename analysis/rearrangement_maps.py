"""Rearrangement rate and space-time maps of one run's grain dump.

Usage::

    python analysis/rearrangement_maps.py RUN.dump --timestep 1e-6 --diameter 2e-4 \\
        --r-in 0.0127 --r-out 0.05 --z-lo 0.0 --z-hi 0.05 --lag 2 --threshold 0.05 \\
        [--fluidity fluidity.csv] --out analysis/out/run1

Writes ``maps.png`` (space-time maps), ``rate.csv`` (t [s], rate
[m^-3 s^-1], events, grains in the shell) and ``summary.json`` (settings,
mean rate and, with ``--fluidity``, the correlation with the fitted
fluidity; the CSV has two columns t [s], f [s^-1] and one header line).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from vane_dem import storage
from vane_dem.measure.event_maps import plot_event_maps
from vane_dem.measure.fluidity_correlation import correlate_with_fluidity
from vane_dem.measure.rearrangements import Rearrangements, Shell


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dump", type=Path)
    p.add_argument("--timestep", type=float, required=True, help="LAMMPS timestep, s")
    p.add_argument("--diameter", type=float, required=True, help="mean grain diameter, m")
    for name in ("r-in", "r-out", "z-lo", "z-hi"):
        p.add_argument(f"--{name}", type=float, required=True, help="sheared shell, m")
    p.add_argument("--lag", type=int, default=1, help="window, frames")
    p.add_argument("--cutoff", type=float, default=1.5, help="neighbour distance, d")
    p.add_argument("--threshold", type=float, default=0.05, help="event threshold on D2min, d^2")
    p.add_argument("--per-neighbour", action="store_true", help="D2min per neighbour")
    p.add_argument("--fluidity", type=Path, help="CSV of t [s], f [1/s]")
    p.add_argument("--out", type=Path, required=True)
    a = p.parse_args(argv)

    shell = Shell(r_in=a.r_in, r_out=a.r_out, z_lo=a.z_lo, z_hi=a.z_hi)
    ana = Rearrangements.from_dump(a.dump, timestep=a.timestep, diameter=a.diameter, shell=shell, lag=a.lag,
                                   cutoff=a.cutoff, threshold=a.threshold, per_neighbour=a.per_neighbour).run()
    res = ana.results
    plot_event_maps(res, a.out / "maps.png", title=a.dump.name)
    storage.write_csv(a.out / "rate.csv",
                      {"t": res.times, "rate": res.rate, "events": res.n_events, "grains": res.n_grains},
                      {"t": "s", "rate": "m^-3 s^-1", "events": "", "grains": ""})
    summary = ana.summary()
    if a.fluidity is not None:
        t_f, f = np.loadtxt(a.fluidity, delimiter=",", skiprows=1, unpack=True)
        corr = correlate_with_fluidity(res.times, res.rate, t_f, f, window=res.window).as_dict()
        summary["fluidity_correlation"] = {k: (v if np.isfinite(v) else None) for k, v in corr.items()}
    storage.write_json(a.out / "summary.json", summary)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
