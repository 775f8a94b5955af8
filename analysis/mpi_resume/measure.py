"""SIGKILL-resumes of a 2-rank DEM run against the uninterrupted 2-rank run with the same checkpoints.

The scene is the tiny one in a flowing state (``protocol.sigma0`` = 10 Pa, a
step load held ``protocol.t_w`` = 0.05 s, a checkpoint every 0.002 s of
simulated time, i.e. every 4 samples): a chaotic packing, so that any
perturbation at a checkpoint would grow and show.  The uninterrupted run is
run once; then, ``--kills`` times, the same run is started under ``mpiexec``
in a session of its own, the whole job (launcher and ranks) is killed with
SIGKILL once its record holds a random number of samples, and the record is
resumed with ``--resume`` under as many ranks.  Each resumed record is
compared with the uninterrupted one sample by sample: bit for bit or not,
and where not, the first sample that differs and the largest difference
relative to the largest magnitude of the uninterrupted series, for every
recorded series (``alpha`` rad, ``omega`` rad/s, ``gamma`` and the rest;
``wall_time`` excluded).

Writes ``results.json`` beside this script (``--json`` elsewhere).  Run from
the repository root with the project's environment active::

    python analysis/mpi_resume/measure.py --ranks 2 --kills 5 --seed 2027
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from vane_dem import dem, scene, storage

#: the flowing packing of tests/test_dem_resume.py: step load, held 0.05 s, a checkpoint every 0.002 s
OVER = {"protocol.sigma0": 10.0, "protocol.t_w": 0.05, "numerics.checkpoint_interval": 0.002}
#: the series reported by name in the summary (all are compared)
MAIN = ("alpha", "omega", "gamma")
HERE = Path(__file__).resolve().parent


def _bin(name: str) -> str:
    """An executable of the active environment (``mpiexec``, ``vane-dem``): beside the Python running this."""
    return os.path.join(os.path.dirname(sys.executable), name)


def command(out: Path, ranks: int, over: dict, *, resume: bool = False) -> list[str]:
    """The ``mpiexec -n ranks vane-dem run tiny`` command line of record ``out``."""
    sets = [a for k, v in over.items() for a in ("--set", f"{k}={v!r}")]
    return [_bin("mpiexec"), "-n", str(ranks), _bin("vane-dem"), "run", "tiny", "--out", str(out), "--quiet",
            *(["--resume"] if resume else []), *sets]


def samples_in(out: Path) -> int:
    """Samples in a record being written (0 while it cannot be read yet)."""
    try:
        return len(storage.read_record(out))
    except (OSError, KeyError, ValueError):
        return 0


def kill_after(out: Path, ranks: int, over: dict, n_kill: int, timeout: float = 300.0) -> int:
    """Start the run, SIGKILL its whole job once the record holds >= ``n_kill`` samples; the samples it held.

    The job runs in a session of its own, so that one ``killpg`` ends the
    launcher and every rank at the same instant (as a node failure would),
    and nothing else.
    """
    child = subprocess.Popen(command(out, ranks, over), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             start_new_session=True)
    n = 0
    try:
        deadline = time.time() + timeout
        while time.time() < deadline and child.poll() is None:
            time.sleep(0.05)
            n = samples_in(out)
            if n >= n_kill:
                break
        os.killpg(child.pid, signal.SIGKILL)
    except ProcessLookupError:  # the job ended by itself first
        pass
    finally:
        child.wait(timeout=30)
    return n


def compare(ref: storage.Record, rec: storage.Record) -> dict:
    """How far ``rec`` is from ``ref``, series by series.

    Returns
    -------
    dict
        ``bit_identical`` (every series, every sample), ``first_diff_sample``
        (0-based index of the first sample where any series differs, or None),
        and per series ``max_rel`` = max |rec - ref| / max |ref| (0 where equal)
        and ``first_diff``.
    """
    series = {}
    first_any = None
    for k in ref.timeseries:
        if k == "wall_time":
            continue
        a, b = np.asarray(ref[k], dtype=float), np.asarray(rec[k], dtype=float)
        differ = np.flatnonzero(~((a == b) | (np.isnan(a) & np.isnan(b))))
        first = int(differ[0]) if len(differ) else None
        scale = float(np.nanmax(np.abs(a))) if np.any(np.isfinite(a)) else 0.0
        rel = float(np.nanmax(np.abs(b - a)) / scale) if len(differ) and scale > 0 else 0.0
        series[k] = {"max_rel": rel, "first_diff": first}
        if first is not None and (first_any is None or first < first_any):
            first_any = first
    return {"bit_identical": first_any is None, "first_diff_sample": first_any, "series": series}


def main(argv: list[str] | None = None) -> int:
    """Measure; write the JSON; print one line per resume."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ranks", type=int, default=2)
    ap.add_argument("--kills", type=int, default=5)
    ap.add_argument("--seed", type=int, default=2027)
    ap.add_argument("--json", type=Path, default=HERE / "results.json")
    ap.add_argument("--workdir", type=Path, default=None, help="where the records go (default: a temporary folder)")
    args = ap.parse_args(argv)

    dem.prepare(scene.load_scene("tiny"))  # the packing cache, before any timing or killing
    with tempfile.TemporaryDirectory(prefix="mpi-resume-") as tmp:
        work = args.workdir or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        ref_path = work / "ref.h5"
        subprocess.run(command(ref_path, args.ranks, OVER) + ["--overwrite"], check=True)
        ref = storage.read_record(ref_path)
        assert ref.status == "complete", ref.status
        rng = random.Random(args.seed)
        kills = []
        for i in range(args.kills):
            out = work / f"k{i}.h5"
            for p in (out, dem.checkpoint_dir(out)):
                if p.is_dir():
                    storage.remove_tree(p)
                elif p.exists():
                    p.unlink()
            n_kill = rng.randrange(6, len(ref) - 10)
            n = kill_after(out, args.ranks, OVER, n_kill)
            state = dem.read_checkpoint(out)
            subprocess.run(command(out, args.ranks, OVER, resume=True), check=True)
            res = storage.read_record(out)
            cmp = compare(ref, res)
            entry = {"kill_after_samples": n_kill, "samples_at_kill": n,
                     "resumed_from_sample": None if state is None else int(state["n_samples"]),
                     "status": res.status, "samples": len(res), **cmp}
            kills.append(entry)
            worst = {k: cmp["series"][k]["max_rel"] for k in MAIN}
            print(f"kill {i}: killed at {n} samples, resumed from {entry['resumed_from_sample']}, "
                  f"bit for bit: {cmp['bit_identical']}, first differing sample: {cmp['first_diff_sample']}, "
                  f"max rel: " + ", ".join(f"{k} {v:.1e}" for k, v in worst.items()))
    result = {
        "scene": "tiny", "overrides": OVER, "ranks": args.ranks, "seed": args.seed,
        "reference_samples": len(ref), "reference_final_gamma": float(ref["gamma"][-1]),
        "lammps_version": ref.meta.get("provenance", {}).get("lammps_version"),
        "all_bit_identical": all(k["bit_identical"] for k in kills),
        "max_rel": {k: max(e["series"][k]["max_rel"] for e in kills) for k in MAIN},
        "kills": kills,
    }
    args.json.write_text(json.dumps(result, indent=2) + "\n")
    print(f"written {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
