"""Replica throughput: one worker against two, through the local pool and through a Dask LocalCluster.

Usage::

    python analysis/bench_throughput.py [SCENE] [--replicas K] [--runs M] [--modulation-time S] [--repeats N]
                                         [--json OUT]

A replica's work, here: prepare its packing (a fresh cache every time) and
run M of the modulated runs a study gives it (the middle sigma0 level's
first M points; sigma_Y taken as ``--sigma-Y``, 10.6 Pa by default, the
letter study's median, so that no threshold ramp is needed;
``--modulation-time`` shortens the runs).  The study's machinery waits for
every packing before the runs start, so with few jobs per worker the wait
for the slowest one shows in the ratio: a study has many runs per replica
(19 in the letter's), and so should this benchmark.  K replicas go through the study's own machinery
(:func:`vane_dem.study.running.execute.prepare_all`, then
:func:`~vane_dem.study.running.execute.execute_jobs`) four ways: the local pool of
spawned processes with 1 and 2 workers, and a Dask ``LocalCluster`` on
loopback with 1 and 2 single-threaded worker processes (started before the
clock, as a user's cluster would be).  The order of the four rotates from
one repeat to the next, so a change of the machine's load spreads over all
of them.  It prints every timing and, per engine, the median over repeats
of the throughput ratio 2 workers / 1 worker; its last line is ``median
2-worker/1-worker throughput: pool X, dask Y over N repeats`` (target
>= 1.8 on 2 idle cores).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import vane_dem
from vane_dem import scene
from vane_dem.study.running.execute import Job, execute_jobs, prepare_all, record_path
from vane_dem.study.replicated import replica_seed
from vane_dem.study.running.runner import LammpsRunner
from vane_dem.study.specify.spec import load_study, resolve

# the module, not the function vane_dem.study.specify.plan that shadows it as an attribute
from vane_dem.study.specify import plan as plan_mod

MODES = (("pool", 1), ("pool", 2), ("dask", 1), ("dask", 2))


def replica_jobs(name: str, replicas: int, runs_each: int, sigma_Y: float, modulation_time: float | None):
    """The replicas' scenes and ``runs_each`` modulated runs of each."""
    sc, spec = load_study(name)
    if modulation_time is not None:
        spec = dataclasses.replace(spec, modulation_time=modulation_time)
    mine = resolve(spec, sigma_Y)
    scenes, runs = [], []
    for k in range(replicas):
        sck = scene.with_overrides(sc, {"seed": replica_seed(sc.seed, k)})
        mod = [r for r in plan_mod.plan_runs(sck, mine) if r.role == plan_mod.MODULATED]
        level = sorted({r.level for r in mod})[(len({r.level for r in mod}) - 1) // 2]
        scenes.append(sck)
        runs.append([r for r in mod if r.level == level][:runs_each])
    return scenes, runs


def one(engine: str, workers: int, scenes, runs) -> float:
    """Wall time (s) of preparing every replica and running its run, one engine and worker count."""
    runner = LammpsRunner()
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["VANE_DEM_CACHE"] = str(Path(tmp) / "packings")  # inherited by the workers started below
        cluster = None
        if engine == "dask":
            from dask.distributed import LocalCluster

            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address=None)
        try:
            where = {"scheduler": cluster.scheduler_address} if cluster else {"workers": workers}
            t0 = time.perf_counter()
            packings = prepare_all(runner, scenes, progress=False, **where)
            jobs = [Job(f"r{k:02d}/{r.name}", r, record_path(Path(tmp) / f"r{k:02d}", r), p)
                    for k, (mine, p) in enumerate(zip(runs, packings)) for r in mine]
            info = execute_jobs(jobs, runner, progress=False, **where)
            wall = time.perf_counter() - t0
        finally:
            if cluster is not None:
                cluster.close()
    bad = [k for k, i in info.items() if not i.ok]
    if bad:
        raise SystemExit(f"{engine} x {workers}: runs failed: {bad}")
    return wall


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scene", nargs="?", default="letter")
    ap.add_argument("--replicas", type=int, default=4)
    ap.add_argument("--runs", type=int, default=3, help="modulated runs per replica")
    ap.add_argument("--sigma-Y", type=float, default=10.6, help="Pa: sets the runs' sigma0 from the fractions")
    ap.add_argument("--modulation-time", type=float, default=0.05, help="s of modulation per run")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    scenes, runs = replica_jobs(a.scene, a.replicas, a.runs, a.sigma_Y, a.modulation_time)
    print(f"{a.replicas} replicas of {a.scene}: prepare + {', '.join(r.name for r in runs[0])} "
          f"({a.modulation_time} s of modulation) each; {os.cpu_count()} cores", flush=True)
    walls: dict[str, list[float]] = {f"{e}-{w}": [] for e, w in MODES}
    for rep in range(a.repeats):
        order = MODES[rep % len(MODES):] + MODES[:rep % len(MODES)]
        for engine, workers in order:
            w = one(engine, workers, scenes, runs)
            walls[f"{engine}-{workers}"].append(w)
            print(f"repeat {rep}: {engine} x {workers}: {w:.1f} s, {60 * a.replicas / w:.2f} replicas/min", flush=True)
    ratios = {e: [w1 / w2 for w1, w2 in zip(walls[f"{e}-1"], walls[f"{e}-2"])] for e in ("pool", "dask")}
    for e, r in ratios.items():
        print(f"{e}: 2-worker/1-worker throughput per repeat {', '.join(f'{x:.2f}' for x in r)}")
    if a.json:
        Path(a.json).write_text(json.dumps({"scene": a.scene, "replicas": a.replicas, "runs": a.runs, "modulation_time":
                                            a.modulation_time, "sigma_Y": a.sigma_Y, "version": vane_dem.__version__,
                                            "cores": os.cpu_count(), "walls_s": walls, "ratios": ratios}, indent=1))
    print(f"median 2-worker/1-worker throughput: pool {statistics.median(ratios['pool']):.2f}, "
          f"dask {statistics.median(ratios['dask']):.2f} over {a.repeats} repeats")


if __name__ == "__main__":
    sys.exit(main())
