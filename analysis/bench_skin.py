"""What the runs' neighbour skin (``numerics.run_skin``) costs and changes, on the letter study's own runs.

Usage::

    python analysis/bench_skin.py [--skins 0.2 0.05 0.02] [--repeats 2] [--bare-repeats 7] [--out analysis/bench_skin]

Pair forces are about 80 % of a run's steps (``analysis/bench_dem/``), and
a granular pair style loops over every listed pair, touching or not: the
list holds the pairs whose gap is under the skin.  A thinner skin lists
fewer pairs and rebuilds the lists more often (LAMMPS rebuilds once a
grain has moved half the skin).  A study's runs creep, a strain of about
0.02 under the load: the vane's tip moves some 0.05 d, so the first effect
wins.

Two measurements, both on replica 0 of the ``letter`` scene (its packing,
its contact law):

1. **The pair loop, side by side.**  One bare LAMMPS instance of the
   packing per skin (:class:`baseline.BareRun`: contacts, walls, gravity,
   integration), all alive at once, each running ``--bare-steps`` steps in
   turn, ``--bare-repeats`` times: the ratio of ms per step to the first
   skin's, repeat by repeat, is the machine-noise-free saving.
2. **Whole runs, end to end**, each at every skin in turn within a repeat
   (the order rotated from repeat to repeat):

   * ``mod``: the modulated run at sigma0 = 0.45 sigma_Y, delta / sigma0 =
     0.06, 40 Hz, over its first segment (load, t_w, 8 periods), from t = 0;
   * ``hold``: the creep hold at the same sigma0 over the same length;
   * ``probe_flows``: a flow-threshold probe at 1.5 times the replica's
     measured sigma_D, run until it has flowed (strain 2), the run that
     moves its grains the furthest.

   Their CPU times are a single run each, so the machine's noise (10 % from
   run to run here) is in them; the first measurement gives the ratio.  The
   error a skin makes is measured against the first skin's record of the
   same run: whether it is bit for bit the same, the largest difference in
   gamma relative to gamma's range, and ``excess_strain``, the modulated
   run's strain beyond its hold's (at the same skin) over the modulation,
   what its drift is measured on.  The runs are deterministic (a repeat
   gives the same bits); another skin changes the lists' order (the bins
   follow the cutoff), hence the round-off, which the packing's chaos
   grows.  A difference is to be read against the replicas' own scatter,
   0.58 in log drift (``analysis/decide_replay``).

Replica 0's sigma_Y and sigma_D are read from the kept letter study
(``analysis/letter/summary.json``).

Writes ``results.json`` (every repeat) and ``table.md`` (medians) to
``--out``.  SI units; skins in grain diameters d.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

import outputs
from baseline import BareRun
from vane_dem import dem, scene, storage
from vane_dem.study.specify import plan, spec as spec_mod

ROOT = Path(__file__).resolve().parent


def letter_runs(sigma_Y: float, sigma_D: float) -> dict[str, scene.Scene]:
    """The three runs' scenes (before the skin is set): the letter's own run specs for replica 0."""
    sc, spec = spec_mod.load_study("letter")
    spec = spec_mod.resolve(spec, sigma_Y)
    runs = {r.name: r for r in plan.plan_runs(sc, spec)}
    s0 = spec.sigma0[1]
    mod = next(r for r in runs.values() if r.role == plan.MODULATED and r.sigma0 == s0 and r.freq == 40.0
               and abs(r.delta - 0.06 * s0) < 1e-9 * s0)
    hold = runs[plan.creep_name(s0)]
    length = mod.scene.duration
    probe = plan.probe_run(sc, spec, 1.5 * sigma_D)
    return {"mod": mod.scene,
            "hold": scene.with_overrides(hold.scene, {"protocol.t_w": length - hold.scene.ramp_time}),
            "probe_flows": probe.scene}


def bare_ratios(sc: scene.Scene, packing, skins: list[float], d: float, repeats: int, steps: int) -> dict:
    """Pair-dominated cost of the bare packing (no drive, no record) at each skin, ms per step, chunk by chunk.

    One bare LAMMPS instance per skin (:class:`baseline.BareRun`), all alive
    at once; each repeat runs ``steps`` steps in every instance in turn, so
    that they share the machine's load to within a few seconds.
    """
    runs = {s: BareRun(scene.with_overrides(sc, {"numerics.run_skin": s * d}), packing) for s in skins}
    try:
        per = {s: [] for s in skins}
        for _ in range(repeats):
            for s in skins:
                w0 = runs[s].wall
                runs[s].chunk(steps)
                per[s].append(1e3 * (runs[s].wall - w0) / steps)
    finally:
        for r in runs.values():
            r.close()
    return {str(s): {"ms_per_step": per[s], "ratio": [a / b for a, b in zip(per[s], per[skins[0]])]}
            for s in skins}


def timed_run(sc: scene.Scene, out: Path, packing) -> dict:
    """One run, timed (wall and this process's CPU), with its record's time and gamma."""
    t0, c0 = time.perf_counter(), time.process_time()
    dem.run(sc, out, overwrite=True, packing=packing)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    rec = storage.read_record(out)
    return {"wall_s": wall, "cpu_s": cpu, "sim_s": float(rec.timeseries["time"][-1]), "status": rec.status,
            "time": rec.timeseries["time"], "gamma": rec.timeseries["gamma"]}


def excess_strain(mod: dict, hold: dict, t_start: float) -> float:
    """The modulated run's strain beyond its hold's over the modulation (what its drift is measured on)."""
    t, i0 = mod["time"], int(np.searchsorted(mod["time"], t_start))
    return float((mod["gamma"][-1] - hold["gamma"][len(t) - 1]) - (mod["gamma"][i0] - hold["gamma"][i0]))


def bench(skins: list[float], repeats: int, bare_repeats: int, bare_steps: int) -> dict:
    summary = json.loads((ROOT / "letter" / "summary.json").read_text())["replica_list"][0]
    scenes = letter_runs(summary["sigma_Y"], summary["sigma_D_measured"])
    d = float(scene.load_scene("letter").grains.diameter)
    packing = dem.prepare(scenes["mod"])
    bare = bare_ratios(scenes["mod"], packing, skins, d, bare_repeats, bare_steps)
    print(json.dumps({s: float(np.median(b["ratio"])) for s, b in bare.items()}), flush=True)
    t_start = scenes["mod"].ramp_time + scenes["mod"].protocol.t_w
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(repeats):
            order = skins[k % len(skins):] + skins[:k % len(skins)]
            got = {name: {} for name in scenes}
            for name, sc in scenes.items():
                for s in order:
                    at = scene.with_overrides(sc, {"numerics.run_skin": s * d})
                    got[name][s] = timed_run(at, Path(tmp) / f"{name}.h5", packing)
            for name in scenes:
                ref = got[name][skins[0]]["gamma"]
                for s in skins:
                    g = got[name][s]["gamma"]
                    n = min(len(g), len(ref))
                    row = {"repeat": k, "run": name, "skin_d": s,
                           **{k2: v for k2, v in got[name][s].items() if k2 not in ("time", "gamma")},
                           "samples": len(g), "identical": bool(len(g) == len(ref) and np.array_equal(g, ref)),
                           "max_dgamma_rel": float(np.max(np.abs(g[:n] - ref[:n])) / (float(np.ptp(ref[:n])) or 1.0)),
                           "end_gamma": float(g[-1])}
                    if name == "mod":
                        row["excess_strain"] = excess_strain(got["mod"][s], got["hold"][s], t_start)
                    rows.append(row)
                    print(json.dumps(row), flush=True)
    return {"scene": "letter", "replica": 0, "tangential": scene.load_scene("letter").grains.tangential,
            "sigma_Y": summary["sigma_Y"], "sigma_D": summary["sigma_D_measured"], "skins_d": skins,
            "repeats": repeats, "bare": {"repeats": bare_repeats, "steps": bare_steps, "skins": bare},
            "units": {"wall_s": "s", "cpu_s": "s", "sim_s": "s", "skin_d": "grain diameters", "ms_per_step": "ms"},
            "rows": rows}


def table(res: dict) -> str:
    skins, ref = res["skins_d"], res["skins_d"][0]
    b = res["bare"]
    lines = [f"Neighbour skin of the runs, letter scene replica 0, law {res['tangential']}.", "",
             f"Bare packing, {b['repeats']} repeats of {b['steps']} steps, interleaved (medians; ratio against "
             f"skin {ref} d in the same repeat):", "",
             "| skin (d) | ms per step | ratio |", "|---:|---:|---:|"]
    for s in skins:
        x = b["skins"][str(s)]
        lines.append(f"| {s:g} | {np.median(x['ms_per_step']):.4f} | {np.median(x['ratio']):.3f} |")
    lines += ["", f"Whole runs, {res['repeats']} repeats (medians; ratio: CPU time against skin {ref} d in the same "
                  f"repeat; excess strain: the modulated run's strain beyond its hold's over the modulation):", "",
              "| run | skin (d) | CPU s | ratio | bit for bit | max dgamma / range | end gamma | excess strain |",
              "|---|---:|---:|---:|---|---:|---:|---:|"]
    for name in dict.fromkeys(r["run"] for r in res["rows"]):
        base = {r["repeat"]: r["cpu_s"] for r in res["rows"] if r["run"] == name and r["skin_d"] == ref}
        for s in skins:
            rs = [r for r in res["rows"] if r["run"] == name and r["skin_d"] == s]
            ratio = np.median([r["cpu_s"] / base[r["repeat"]] for r in rs])
            ex = f"{np.median([r['excess_strain'] for r in rs]):.3g}" if "excess_strain" in rs[0] else ""
            lines.append(f"| {name} | {s:g} | {np.median([r['cpu_s'] for r in rs]):.1f} | {ratio:.3f} | "
                         f"{sum(r['identical'] for r in rs)} of {len(rs)} | "
                         f"{np.median([r['max_dgamma_rel'] for r in rs]):.2g} | "
                         f"{np.median([r['end_gamma'] for r in rs]):.4g} | {ex} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--skins", type=float, nargs="+", default=[0.2, 0.05, 0.02],
                   help="skins in grain diameters, the first the reference (default 0.2 0.05 0.02)")
    p.add_argument("--repeats", type=int, default=2, help="repeats of the whole runs (default 2)")
    p.add_argument("--bare-repeats", type=int, default=7)
    p.add_argument("--bare-steps", type=int, default=2000)
    p.add_argument("--out", type=Path, default=ROOT / "bench_skin")
    a = p.parse_args()
    res = bench(a.skins, a.repeats, a.bare_repeats, a.bare_steps)
    outputs.write(a.out, res, table(res), settings=vars(a), scene="letter")


if __name__ == "__main__":
    main()
