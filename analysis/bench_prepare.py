"""Cost and quality of packing preparation, against one modulated run of the same scene.

Usage::

    python analysis/bench_prepare.py [SCENE] [--replicas K] [--json OUT.json]
    python analysis/bench_prepare.py [SCENE] --seeds N [--offset O] [--jsonl OUT.jsonl]

The first form prepares the study's first K replicas of SCENE (default
``letter``; replica seeds as a study derives them), one after the other in
one process, and after each preparation runs on that packing what a study
runs first: the threshold ramp (sigma_Y of the packing) and one modulated
run, the first segment of the middle sigma0 level at the middle point of the
scene's ``[study]`` table.  Preparation and run alternate, so both see the
same load on a shared machine.  It prints, per replica, the wall time of the
preparation and of the run, their ratio, the packing fraction phi, the mean
coordination and sigma_Y, then the distributions (median, quartiles, range)
over the replicas.  Its last line is ``median preparation/run ratio: X over
K replicas`` (target <= 0.25).  Packings go to a temporary cache, so nothing
is reused from an earlier preparation.

The second form only prepares, for N consecutive seeds ``scene.seed + O + i``
(``i < N``), and counts the failures; each seed's outcome is appended to ``--jsonl`` as it
finishes, and a rerun with the same file skips the seeds already there (an
interrupted sweep resumes).  Its last line is ``prepared M of N consecutive
seeds``.

Both forms work with any version of the package on ``PYTHONPATH`` (they use
its public API only), which is how ``analysis/bench_prepare/`` holds the same
benchmark run on the code before and after a change of the procedure.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import vane_dem
from vane_dem import dem, scene
from vane_dem.measure.threshold import threshold_stress
from vane_dem.study.replicated import replica_seed
from vane_dem.study.specify.spec import load_study, resolve

# the module, not the function vane_dem.study.specify.plan that shadows it as an attribute
from vane_dem.study.specify import plan as plan_mod

#: packing statistics kept per replica (present in every version of the cache's json)
STATS = ("phi", "coordination", "n_grains", "settle_time", "resettle_time")


def _middle(seq):
    return seq[(len(seq) - 1) // 2]


def _modulated_run(sc: scene.Scene, spec, sigma_Y: float):
    """The run a study starts with: middle sigma0 level, middle point, first segment."""
    mine = resolve(spec, sigma_Y)
    runs = [r for r in plan_mod.plan_runs(sc, mine) if r.role == plan_mod.MODULATED]
    level = _middle(sorted({r.level for r in runs}))
    at_level = [r for r in runs if r.level == level]
    return _middle(at_level)


def replica(sc: scene.Scene, spec, k: int, folder: Path) -> dict:
    """Prepare replica k, measure its sigma_Y, run its first modulated run; times and statistics."""
    sck = scene.with_overrides(sc, {"seed": replica_seed(sc.seed, k)})
    t0 = time.perf_counter()
    pk = dem.prepare(sck, force=True)
    t_prep = time.perf_counter() - t0
    ramp = plan_mod.ramp_run(sck, spec)
    t0 = time.perf_counter()
    dem.run(ramp.scene, folder / f"ramp_{k}.h5", overwrite=True, packing=pk)
    t_ramp = time.perf_counter() - t0
    sigma_Y = threshold_stress(vane_dem.read_record(folder / f"ramp_{k}.h5"), spec.threshold_strain)
    out = {"k": k, "seed": sck.seed, "prepare_s": t_prep, "ramp_s": t_ramp, "sigma_Y": sigma_Y,
           **{s: pk.stats.get(s) for s in STATS}, "phases_s": pk.stats.get("wall_s")}
    if np.isfinite(sigma_Y):
        run = _modulated_run(sck, spec, sigma_Y)
        t0 = time.perf_counter()
        dem.run(run.scene, folder / f"mod_{k}.h5", overwrite=True, packing=pk)
        out.update(run=run.name, run_s=time.perf_counter() - t0,
                   run_sim_s=run.scene.ramp_time + run.scene.protocol.t_w + run.scene.protocol.modulation_time)
        out["ratio"] = t_prep / out["run_s"]
    return out


def describe(values) -> dict:
    """Median, quartiles and range of finite values."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], float)
    if v.size == 0:
        return {"n": 0}
    q1, med, q3 = np.percentile(v, [25, 50, 75])
    return {"n": int(v.size), "median": float(med), "q1": float(q1), "q3": float(q3),
            "min": float(v.min()), "max": float(v.max()), "mean": float(v.mean()),
            "std": float(v.std(ddof=1)) if v.size > 1 else 0.0}


def bench(name: str, replicas: int, out_json: str | None) -> None:
    sc, spec = load_study(name)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["VANE_DEM_CACHE"] = str(Path(tmp) / "packings")
        for k in range(replicas):
            r = replica(sc, spec, k, Path(tmp))
            rows.append(r)
            print(f"replica {k} (seed {r['seed']}): prepare {r['prepare_s']:.1f} s, ramp {r['ramp_s']:.1f} s, "
                  f"run {r.get('run_s', float('nan')):.1f} s, ratio {r.get('ratio', float('nan')):.3f}; "
                  f"phi {r['phi']:.4f}, Z {r['coordination']:.3f}, sigma_Y {r['sigma_Y']:.3g} Pa, "
                  f"settle {r['settle_time']:.4f} + {r['resettle_time']:.4f} s sim", flush=True)
    dist = {q: describe(r.get(q) for r in rows) for q in ("phi", "coordination", "sigma_Y", "prepare_s", "run_s",
                                                          "ratio", "settle_time", "resettle_time")}
    for q, d in dist.items():
        if d["n"]:
            print(f"{q:14s} median {d['median']:.4g}  IQR [{d['q1']:.4g}, {d['q3']:.4g}]  range [{d['min']:.4g}, "
                  f"{d['max']:.4g}]  mean {d['mean']:.4g} +- {d['std']:.2g} (sd)")
    if out_json:
        Path(out_json).write_text(json.dumps({"scene": name, "replicas": replicas, "version": vane_dem.__version__,
                                              "rows": rows, "distributions": dist}, indent=1))
    ratios = [r["ratio"] for r in rows if "ratio" in r]
    print(f"median preparation/run ratio: {statistics.median(ratios):.3f} over {len(ratios)} replicas")


def seeds(name: str, n: int, jsonl: str | None, offset: int = 0) -> None:
    sc = scene.load_scene(name)
    done: dict[int, dict] = {}
    if jsonl and Path(jsonl).is_file():
        for line in Path(jsonl).read_text().splitlines():
            if line.strip():
                row = json.loads(line)
                done[row["seed"]] = row
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["VANE_DEM_CACHE"] = tmp
        for i in range(n):
            seed = sc.seed + offset + i
            if seed in done:
                continue
            t0 = time.perf_counter()
            try:
                pk = dem.prepare(scene.with_overrides(sc, {"seed": seed}), force=True)
                row = {"seed": seed, "ok": True, **{s: pk.stats.get(s) for s in STATS},
                       "rest_spin_ke": pk.stats.get("rest_spin_ke")}
            except vane_dem.RunError as exc:
                row = {"seed": seed, "ok": False, "error": str(exc)}
            row["prepare_s"] = time.perf_counter() - t0
            done[seed] = row
            print(json.dumps(row), flush=True)
            if jsonl:
                with open(jsonl, "a") as fh:
                    fh.write(json.dumps(row) + "\n")
    ok = [r for s, r in done.items() if sc.seed + offset <= s < sc.seed + offset + n and r["ok"]]
    for r in done.values():
        if not r["ok"]:
            print(f"seed {r['seed']} failed: {r['error']}")
    print(f"prepared {len(ok)} of {n} consecutive seeds")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scene", nargs="?", default="letter")
    ap.add_argument("--replicas", type=int, default=8)
    ap.add_argument("--json")
    ap.add_argument("--seeds", type=int, default=0, help="only prepare N consecutive seeds")
    ap.add_argument("--offset", type=int, default=0, help="with --seeds: start at scene.seed + OFFSET")
    ap.add_argument("--jsonl", help="with --seeds: append each seed's outcome here; seeds already there are skipped")
    a = ap.parse_args(argv)
    if a.seeds:
        seeds(a.scene, a.seeds, a.jsonl, a.offset)
    else:
        bench(a.scene, a.replicas, a.json)


if __name__ == "__main__":
    sys.exit(main())
