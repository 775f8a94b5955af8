"""Whether a probe's own at-rest rule ever ends a probe that would have flowed: each such probe run again to its end.

Usage::

    python analysis/probe_rule_check.py STUDY_DIR [--workers 2] [--out analysis/probe_rule_check]

A sigma_D probe asks one thing, whether its load flows (reaches
``study.sigma_D_flow_strain``).  With ``study.probe_rest_strain`` and
``probe_rest_window`` it ends once its strain stays within the strain over
the window, and counts as arrested.  A probe that ended so might have
flowed later, and the bisection would then have gone the other way: the
replica's measured sigma_D would move by a bracket.  :mod:`analysis.hold_rest`
answers "does a hold at rest stay at rest" on holds run to their full
length; this script asks it of the probes themselves.

For every probe of STUDY_DIR that ended at rest (its record's status), it
plans the same probe again (the replica's scene and seed, its own resolved
``[study]``, the same packing from the cache) and runs it with no stop rule
but its flow strain, to the probe's planned end.  Up to the rest point the
two runs are the same run (same packing, same input, no fork); after it
the long one says what the rule cut off.  Reported per probe: the rest
point (s), the fate of the long run
(:func:`vane_dem.measure.flow_threshold.probe_state`), the strain it gained
after the rest point, its fastest rate over any later stretch of at least
one rest window, and the long record's own core-seconds.  Writes ``results.json`` and ``table.md`` to ``--out``
(created); scratch records go to ``--scratch`` (default ``--out``'s
``runs/``, not kept in the project: ``.gitignore``).  SI units: s, 1/s, Pa.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

import hold_rest
import outputs
from vane_dem import scene as scene_mod
from vane_dem import storage
from vane_dem.measure.flow_threshold import at_rest, probe_state
from vane_dem.study.over_replicas import cost
from vane_dem.study.running.execute import Job, execute_jobs, record_path
from vane_dem.study.specify.plan import probe_run
from vane_dem.study.running.runner import LammpsRunner
from vane_dem.study.specify.spec import load_study, resolve


def rested_probes(study_dir: Path) -> list[dict]:
    """Every probe record of the study that ended at rest: replica, folder, load (Pa), rest point (s), strain there."""
    summary = json.loads((study_dir / "summary.json").read_text())
    out = []
    for rep in summary["replica_list"]:
        for f in sorted((study_dir / rep["folder"] / "runs").glob("probe_*.h5")):
            rec = storage.read_record(f)
            if not at_rest(rec.status):
                continue
            t, g = np.asarray(rec.timeseries["time"]), np.asarray(rec.timeseries["gamma"])
            out.append({"replica": rep["index"], "seed": rep["seed"], "sigma_Y": rep["sigma_Y"], "name": f.stem,
                        "sigma": float(rec.meta["scene"]["protocol"]["sigma0"]), "rest_at": float(t[-1]),
                        "gamma_at_rest": float(g[-1])})
    return out


def after_rest(t: np.ndarray, gamma: np.ndarray, t_rest: float, window: float) -> dict:
    """What a record did after ``t_rest`` (s): strain gained, fastest mean rate (1/s) over any stretch >= ``window``.

    The rate is :func:`hold_rest.later_rate`'s (every later pair of samples
    at least a window apart), None where no such pair is left.
    """
    i = int(np.searchsorted(t, t_rest - 1e-12))
    if i >= len(t) - 1:
        return {"gained": 0.0, "fastest_rate": None}
    fits = t[-1] - t[i] >= window - 1e-12
    return {"gained": float(gamma[-1] - gamma[i]),
            "fastest_rate": hold_rest.later_rate(t, gamma, i, window) if fits else None}


def check(study_dir: Path, scratch: Path, workers: int) -> dict:
    summary = json.loads((study_dir / "summary.json").read_text())
    prov = summary["provenance"]
    sc, spec = load_study(prov["scene"]["origin"] or prov["scene"]["name"], prov.get("overrides") or {})
    _, window = spec.rest_rule(True)
    probes = rested_probes(study_dir)
    runner = LammpsRunner()
    jobs, packings = [], {}
    for p in probes:
        rep_sc = scene_mod.with_overrides(sc, {"seed": p["seed"]})
        run = probe_run(rep_sc, resolve(spec, p["sigma_Y"]), p["sigma"])
        if run.name != p["name"]:
            raise RuntimeError(f"{p['name']}: planned again as {run.name}; the study's scene or spec differs")
        if p["seed"] not in packings:  # a replica's probes share its packing
            packings[p["seed"]] = runner.prepare(rep_sc)
        jobs.append(Job(f"r{p['replica']:02d}/{run.name}", run, record_path(scratch / f"r{p['replica']:02d}", run),
                        packings[p["seed"]], stop=None))
    execute_jobs(jobs, runner, workers=workers)  # a record already complete in the scratch folder is reused
    rows = []
    for p, job in zip(probes, jobs):
        rec = storage.read_record(job.path)
        t, g = np.asarray(rec.timeseries["time"]), np.asarray(rec.timeseries["gamma"])
        load = job.run.scene.ramp_time
        fate = probe_state(rec.status, t, g, t_load=load, t_start=load + spec.fit_skip)
        i = min(np.searchsorted(t, p["rest_at"] - 1e-12), len(t) - 1)
        rows.append({**p, "long_fate": fate, "long_status": rec.status, "long_end": float(t[-1]),
                     "same_to_rest": abs(float(g[i]) - p["gamma_at_rest"]) <= 1e-9 * max(1.0, abs(p["gamma_at_rest"])),
                     "core_s": cost.record_cost(job.path).core_s, **after_rest(t, g, p["rest_at"], window)})
    return {"study": study_dir.name, "study_commit": prov.get("git_commit"), "law": sc.grains.tangential,
            "probe_rest": list(spec.rest_rule(True)), "probes": rows,
            "flowed_after_rest": sum(r["long_fate"] == "flows" for r in rows),
            "units": {"sigma": "Pa", "rest_at": "s", "long_end": "s", "gained": "1", "fastest_rate": "1/s",
                      "core_s": "s"}}


def table(res: dict) -> str:
    strain, window = res["probe_rest"]
    lines = [f"# Probes ended at rest in `{res['study']}`, run again to their end", "",
             f"Rule: strain within {strain:g} over {window:g} s.  {len(res['probes'])} probes ended at rest; "
             f"{res['flowed_after_rest']} of them flow when run on.", "",
             "| replica | probe | load (Pa) | at rest from (s) | run on to (s) | fate run on | strain gained after | "
             "fastest rate after (1/s) | same run to the rest point |", "|---|---|---:|---:|---:|---|---:|---:|---|"]
    for r in res["probes"]:
        rate = "-" if r["fastest_rate"] is None else f"{r['fastest_rate']:.2g}"
        lines.append(f"| {r['replica']} | {r['name']} | {r['sigma']:.4g} | {r['rest_at']:.4g} | {r['long_end']:.4g} "
                     f"| {r['long_fate']} | {r['gained']:.2g} | {rate} | {'yes' if r['same_to_rest'] else 'NO'} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    here = Path(__file__).resolve().parent / "probe_rule_check"
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("study", type=Path, help="a finished study folder with its records (replicas/rNN/runs)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", type=Path, default=here)
    p.add_argument("--scratch", type=Path, default=None, help="where the long probes' records go (default OUT/runs)")
    a = p.parse_args()
    res = check(a.study, a.scratch or a.out / "runs", a.workers)
    outputs.write(a.out, res, table(res), settings=vars(a), scene=outputs.study_scene(a.study))


if __name__ == "__main__":
    main()
