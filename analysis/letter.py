"""Run (or resume) a bundled study (``letter`` by default) and keep its products in ``analysis/<scene>/``.

Usage::

    python analysis/letter.py --out letter_out [--workers 2]
    python analysis/letter.py --scene threshold --out threshold_out

The study itself is ``vane-dem study letter --out letter_out``; a rerun
reuses every complete record and lengthens only runs still undecided.  This
script then copies what the repository keeps -- the top-level ``report.md``,
``summary.json`` and ``fig_replicas.png``, and each replica's
``report.md`` and ``summary.json`` (figures: replica 0's) -- into ``analysis/<scene>/``
(records, CSVs and checkpoints stay in ``--out``: hundreds of MB).  The wall
time of each invocation is appended to ``analysis/<scene>/timing.json``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

import outputs

HERE = Path(__file__).resolve().parent
KEEP = ("report.md", "summary.json")


def keep(out: Path, dest: Path) -> list[Path]:
    """Copy the products worth committing from the study folder ``out`` to ``dest``; the files written."""
    written = []
    for src in [out / k for k in KEEP] + sorted(out.glob("fig*.png")):
        written.append(Path(shutil.copy2(src, dest / src.name)))
    for rep in sorted((out / "replicas").glob("r*")):
        (dest / "replicas" / rep.name).mkdir(parents=True, exist_ok=True)
        # every replica's numbers, but the figures of replica 0 only (~2 MB a replica)
        figs = sorted(rep.glob("fig*.png")) if rep.name == "r00" else []
        for src in [rep / k for k in KEEP] + figs:
            if src.exists():
                written.append(Path(shutil.copy2(src, dest / "replicas" / rep.name / src.name)))
    return written


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", default="letter", help="the bundled study (default letter)")
    p.add_argument("--out", required=True, type=Path, help="the study folder (resumable)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--no-run", action="store_true", help="only copy the products of a finished study")
    p.add_argument("--dest", type=Path, default=None, help="where to keep the products (default analysis/<scene>)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="passed on to vane-dem study")
    args = p.parse_args(argv)
    args.dest = args.dest or HERE / args.scene
    from vane_dem import cli

    t0 = time.perf_counter()
    rc = 0
    if not args.no_run:
        sets = [x for kv in args.set for x in ("--set", kv)]
        rc = cli.main(["study", args.scene, "--out", str(args.out), "--workers", str(args.workers), *sets])
        # exit 1 with a summary written: some runs failed (the summary and report say which); keep it all the same
        if rc and not (rc == 1 and (args.out / "summary.json").is_file()):
            return rc
    wall = time.perf_counter() - t0
    args.dest.mkdir(parents=True, exist_ok=True)
    files = keep(args.out, args.dest)
    if not args.no_run:
        outputs.write_statepoint(args.dest, vars(args), args.scene)
    timing = args.dest / "timing.json"
    log = json.loads(timing.read_text()) if timing.exists() else []
    if not args.no_run:
        log.append({"wall_s": wall, "workers": args.workers, "set": args.set, "exit_code": rc,
                    "finished": time.strftime("%Y-%m-%dT%H:%M:%S")})
        timing.write_text(json.dumps(log, indent=1) + "\n")
    sys.stderr.write(f"{args.scene}: {len(files)} files kept in {args.dest} ({wall:.0f} s)\n")
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
