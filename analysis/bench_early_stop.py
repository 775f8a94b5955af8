"""What stopping once decided saves: the same study with ``study.decide_every`` = 0 and = k, side by side.

Usage::

    python analysis/bench_early_stop.py --out bench_es [--scene demo] [--every 2] [--workers 2] \
        [--set grains.tangential=mindlin_rescale/force ...]

Runs ``vane-dem study <scene>`` twice on the same packings (one cache: the
first study prepares them, the second reuses them), first judged only at
its runs' ends (the baseline, ``decide_every = 0``), then judged every
``--every`` whole periods and stopped once decided.  Compares, from the
records and the summaries: the modulated runs' core-seconds (the records'
own wall_time x ranks x threads), the samples they ran, each run's state in
both studies (the paired comparison: same packing, same run), and the
study's wall time.  Writes ``results.json`` and ``table.md`` into
``analysis/bench_early_stop/`` (``--dest``).  SI units; the machine is
shared: the ratio of the two studies' run core-seconds is the number to
quote, not either alone.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from statistics import median

import outputs

HERE = Path(__file__).resolve().parent / "bench_early_stop"


def runs_of(out: Path) -> dict[str, dict]:
    """Every modulated record of a study: samples, core-seconds (the study's own costing), status (``rNN/name``)."""
    from vane_dem import storage
    from vane_dem.study.over_replicas.cost import record_cost

    rows = {}
    for f in sorted(out.glob("replicas/*/runs/mod_*.h5")):
        rec = storage.read_record(f)
        rows[f"{f.parent.parent.name}/{f.stem}"] = {"samples": int(len(rec["time"])), "core_s": record_cost(f).core_s,
                                                   "status": rec.status}
    return rows


def states_of(summary: dict) -> dict[tuple[int, str], str]:
    """Each modulated run's state, keyed by (replica, point name)."""
    return {(r["replica"], p["name"]): r["state"] for p in summary["points"] for r in p["runs"]}


def drifts_of(summary: dict) -> dict[tuple[int, str], float | None]:
    """Each modulated run's drift gamma_dot_inf (1/s), keyed by (replica, point name)."""
    return {(r["replica"], p["name"]): r.get("gamma_dot_inf") for p in summary["points"] for r in p["runs"]}


def decided_point_core_s(summary: dict) -> list[float]:
    """core_seconds of every point decided on all its replicas."""
    return [p["core_seconds"] for p in summary["points"] if p.get("decided") and p.get("core_seconds") is not None]


def _by_replica(base: dict[str, dict], stop: dict[str, dict]) -> dict[str, float | None]:
    """Per replica (``rNN``): its stopped modulated runs' core-s over its baseline runs'."""
    out = {}
    for rep in sorted({k.split("/")[0] for k in base}):
        b = sum(r["core_s"] or 0.0 for k, r in base.items() if k.startswith(rep + "/"))
        s = sum(r["core_s"] or 0.0 for k, r in stop.items() if k.startswith(rep + "/"))
        out[rep] = s / b if b else None
    return out


def _tangential(out: Path) -> str | None:
    """The contact law the study's runs used (``run_contact.tangential``, else ``grains.tangential``)."""
    from vane_dem import storage

    for f in sorted(out.glob("replicas/*/runs/mod_*.h5")):
        sc = storage.read_record(f).meta.get("scene") or {}
        return (sc.get("run_contact") or {}).get("tangential") or (sc.get("grains") or {}).get("tangential")
    return None


def compare(base: Path, stop: Path, every: int) -> dict:
    """The side-by-side numbers of the two study folders."""
    sb, ss = (json.loads((d / "summary.json").read_text()) for d in (base, stop))
    rb, rs = runs_of(base), runs_of(stop)
    stb, sts = states_of(sb), states_of(ss)
    gb, gs = drifts_of(sb), drifts_of(ss)
    core_b = sum(r["core_s"] or 0.0 for r in rb.values())
    core_s = sum(r["core_s"] or 0.0 for r in rs.values())
    pairs = sorted(stb)
    agree = sum(stb[k] == sts.get(k) for k in pairs)
    dec_b, dec_s = decided_point_core_s(sb), decided_point_core_s(ss)
    return {
        "decide_every": every,
        "tangential": _tangential(base),
        "modulated_runs": len(rb),
        "core_s": {"baseline": core_b, "stopped": core_s, "ratio": core_s / core_b if core_b else None},
        "samples": {"baseline": sum(r["samples"] for r in rb.values()),
                    "stopped": sum(r["samples"] for r in rs.values())},
        "runs_stopped": sum("stopped: decided" in r["status"] for r in rs.values()),
        "states_agree": [agree, len(pairs)],
        "states": {f"r{k[0]:02d}/{k[1]}": [stb[k], sts.get(k)] for k in pairs},
        # the paired drift of each run: over its whole length, and where it stopped
        "gamma_dot_inf": {f"r{k[0]:02d}/{k[1]}": [gb[k], gs.get(k)] for k in pairs},
        # each packing's own ratio: the scatter between packings, which a pooled ratio hides
        "core_s_ratio_by_replica": _by_replica(rb, rs),
        "decided_runs": {"baseline": sum(v != "undecided" for v in stb.values()),
                         "stopped": sum(v != "undecided" for v in sts.values())},
        "decided_point_core_s_median": {"baseline": median(dec_b) if dec_b else None,
                                        "stopped": median(dec_s) if dec_s else None},
        "timing": {"baseline": sb.get("timing"), "stopped": ss.get("timing")},
        "units": {"core_s": "s", "samples": "1", "decided_point_core_s_median": "s", "gamma_dot_inf": "1/s"},
    }


def _g(x: float | None) -> str:
    return "-" if x is None else f"{x:.3f}"


def _e(x: float | None) -> str:
    return "-" if x is None else f"{x:.3g}"


def table(res: dict) -> str:
    """The results as a Markdown table."""
    c, n = res["core_s"], res["samples"]
    tb, ts = res["timing"]["baseline"] or {}, res["timing"]["stopped"] or {}
    lines = [f"decide_every = {res['decide_every']}, tangential law of the runs = {res['tangential']}, "
             f"{res['modulated_runs']} modulated runs", "",
             "| | baseline (decide_every = 0) | stopped once decided | ratio |", "|---|---|---|---|",
             f"| modulated runs' core-s | {c['baseline']:.1f} | {c['stopped']:.1f} | {_g(c['ratio'])} |",
             "| the same, per packing | | | " + ", ".join(f"{k}: {_g(v)}" for k, v in
                                                       res["core_s_ratio_by_replica"].items()) + " |",
             f"| modulated samples | {n['baseline']} | {n['stopped']} | {n['stopped'] / n['baseline']:.3f} |",
             f"| study wall s | {tb.get('wall_s', float('nan')):.1f} | {ts.get('wall_s', float('nan')):.1f} | |",
             f"| decided runs | {res['decided_runs']['baseline']} | {res['decided_runs']['stopped']} | |",
             f"| runs stopped early | | {res['runs_stopped']} | |",
             f"| runs in the same state | {res['states_agree'][0]} of {res['states_agree'][1]} | | |", "",
             "| run | state, baseline | state, stopped | drift 1/s, baseline | drift 1/s, stopped |",
             "|---|---|---|---|---|"]
    for k, (a, b) in res["states"].items():
        ga, gb = res["gamma_dot_inf"][k]
        lines.append(f"| {k} | {a} | {b} | {_e(ga)} | {_e(gb)} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, type=Path, help="folder of the two studies (resumable)")
    p.add_argument("--scene", default="demo")
    p.add_argument("--every", type=int, default=2, help="study.decide_every of the second study (whole periods)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--dest", type=Path, default=HERE)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="passed on to both studies")
    p.add_argument("--no-run", action="store_true", help="only compare two finished studies in --out")
    args = p.parse_args(argv)
    from vane_dem import cli

    sets = [x for kv in args.set for x in ("--set", kv)]
    folders = {0: args.out / "every_0", args.every: args.out / f"every_{args.every}"}
    for every, folder in folders.items() if not args.no_run else ():
        rc = cli.main(["study", args.scene, "--out", str(folder), "--workers", str(args.workers), "--quiet",
                       *sets, "--set", f"study.decide_every={every}"])
        if rc:
            return rc
    res = compare(folders[0], folders[args.every], args.every)
    # the command that ran the studies (a --no-run rereads them)
    given = [a for a in (sys.argv[1:] if argv is None else argv) if a != "--no-run"]
    res["command"] = " ".join(["python analysis/bench_early_stop.py",
                               *(args.out.name if a == str(args.out) else a for a in given)])
    args.dest.mkdir(parents=True, exist_ok=True)
    (args.dest / "results.json").write_text(json.dumps(res, indent=1) + "\n")
    (args.dest / "table.md").write_text(table(res))
    outputs.write_statepoint(args.dest, vars(args), args.scene)
    print(table(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
