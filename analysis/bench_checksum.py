"""What the records' checksums cost: fletcher32 on write and on read, against a plain writer of the same layout.

A record of layout 1.2 carries HDF5's fletcher32 checksum on every chunk of
every time series (:mod:`vane_dem.storage`).  This benchmark writes a record of
the ``letter`` scene's shape -- its columns, its sampling interval, one
modulated run of 32 periods at 40 Hz (the study's longest), appended and
flushed in batches of one wall second of DEM each, as the recorder does --
three times per repeat, interleaved:

* **baseline**: h5py alone, the same SWMR file layout, chunks and flushes, no filter;
* **h5py + fletcher32**: the same with the checksum: the difference is the checksum's own cost;
* **vane_dem**: :class:`vane_dem.storage.RecordWriter` (for reference: the whole layer).

It then reads each back (h5py; the record with :func:`vane_dem.storage.read_record`,
which verifies every checksum) and states the checksum's cost as a share of
what the DEM run itself costs on this machine
(``--dem-core-s``, core-s per simulated second; the letter's modulated runs
cost 107 on the day of ``analysis/letter/timing.json``'s last entry).

Run: ``python analysis/bench_checksum.py [--repeats 7] [--dem-core-s 107]``;
results in ``analysis/bench_checksum/``.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

import outputs
from vane_dem import scene, storage
from vane_dem.dem.observers import columns as record_columns


def _rows(n: int, columns: dict[str, str], rng: np.random.Generator) -> dict[str, np.ndarray]:
    return {k: rng.standard_normal(n) for k in columns}


def _plain(path: Path, columns: dict[str, str], batches: list[dict[str, np.ndarray]], chunk: int,
           fletcher32: bool = False) -> None:
    """The baseline: the record's layout written by h5py alone (the checksum only where asked)."""
    with h5py.File(path, "w", libver="latest") as f:
        ts = f.create_group("timeseries")
        ds = {k: ts.create_dataset(k, shape=(0,), maxshape=(None,), dtype="f8", chunks=(chunk,), fletcher32=fletcher32)
              for k in columns}
        f.swmr_mode = True
        n = 0
        for rows in batches:
            m = len(next(iter(rows.values())))
            for k, a in rows.items():
                ds[k].resize((n + m,))
                ds[k][n:] = a
            for d in ds.values():
                d.flush()
            n += m


def _checked(path: Path, columns: dict[str, str], batches: list[dict[str, np.ndarray]], chunk: int) -> None:
    with storage.RecordWriter(path, kind="dem_run", columns=columns, chunk=chunk, overwrite=True) as w:
        for rows in batches:
            w.append(rows)
        w.set_status("complete")


def _read_plain(path: Path) -> None:
    with h5py.File(path, "r", libver="latest", swmr=True) as f:
        for k in f["timeseries"]:
            f["timeseries"][k][()]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--periods", type=float, default=32.0, help="modulation periods of the run (40 Hz)")
    ap.add_argument("--dem-core-s", type=float, default=107.0,
                    help="DEM cost of the letter's modulated runs, core-s per simulated second")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "bench_checksum"))
    args = ap.parse_args(argv)

    sc = scene.load_scene("letter")
    columns = record_columns(sc)
    interval = sc.sampling.interval
    sim_s = sc.protocol.t_w + args.periods / 40.0
    n = int(round(sim_s / interval))
    per_batch = max(1, int(round(1.0 / (args.dem_core_s * interval))))  # samples one wall second of DEM gives
    rng = np.random.default_rng(1)
    batches = [_rows(min(per_batch, n - i), columns, rng) for i in range(0, n, per_batch)]
    chunk = 1024
    steps = {  # (what, how): each timed once per repeat, in this order
        "write_plain": lambda: _plain(paths["plain"], columns, batches, chunk),
        "write_fletcher32": lambda: _plain(paths["fletcher32"], columns, batches, chunk, fletcher32=True),
        "write_vane_dem": lambda: _checked(paths["vane_dem"], columns, batches, chunk),
        "read_plain": lambda: _read_plain(paths["plain"]),
        "read_fletcher32": lambda: _read_plain(paths["fletcher32"]),
        "read_vane_dem": lambda: storage.read_record(paths["vane_dem"]),
    }
    times: dict[str, list[float]] = {k: [] for k in steps}
    with tempfile.TemporaryDirectory() as tmp:
        paths = {k: Path(tmp) / f"{k}.h5" for k in ("plain", "fletcher32", "vane_dem")}
        for _ in range(args.repeats):  # interleaved: the machine's drift falls on every variant alike
            for k, step in steps.items():
                t0 = time.perf_counter()
                step()
                times[k].append(time.perf_counter() - t0)
        sizes = {k: p.stat().st_size for k, p in paths.items()}
    med = {k: statistics.median(v) for k, v in times.items()}
    dem_s = args.dem_core_s * sim_s
    extra = (med["write_fletcher32"] - med["write_plain"]) + (med["read_fletcher32"] - med["read_plain"])
    results = {
        "scene": "letter", "columns": len(columns), "samples": n, "simulated_s": sim_s, "batch_samples": per_batch,
        "chunk_samples": chunk, "repeats": args.repeats, "dem_core_s_per_simulated_s": args.dem_core_s,
        "dem_core_s": dem_s, "median_s": med, "all_s": times, "bytes": sizes,
        "write_ratio_fletcher32_over_plain": med["write_fletcher32"] / med["write_plain"],
        "read_ratio_fletcher32_over_plain": med["read_fletcher32"] / med["read_plain"],
        "checksum_s": extra, "checksum_share_of_run": extra / dem_s,
        "units": {"median_s": "s", "all_s": "s", "bytes": "B", "dem_core_s": "core-s", "simulated_s": "s",
                  "checksum_s": "s"},
    }
    table = "\n".join([
        f"# Checksum cost on a letter-sized record ({n} samples x {len(columns)} columns, "
        f"batches of {per_batch}, {args.repeats} interleaved repeats, medians)",
        "",
        "| step | h5py, no checksum (baseline), s | h5py + fletcher32, s | ratio | vane_dem's whole layer, s |",
        "|---|---|---|---|---|",
        f"| write, flushed per batch | {med['write_plain']:.4f} | {med['write_fletcher32']:.4f} | "
        f"{results['write_ratio_fletcher32_over_plain']:.3f} | {med['write_vane_dem']:.4f} |",
        f"| read back whole | {med['read_plain']:.4f} | {med['read_fletcher32']:.4f} | "
        f"{results['read_ratio_fletcher32_over_plain']:.3f} | {med['read_vane_dem']:.4f} |",
        "",
        f"File size: {sizes['plain']} B plain, {sizes['fletcher32']} B with checksums.",
        f"The checksum's own write + read time, {extra:.4f} s, is {100 * results['checksum_share_of_run']:.4f} % of "
        f"the run's {dem_s:.0f} core-s of DEM ({args.dem_core_s:g} core-s per simulated second x {sim_s:.3f} s). "
        f"vane_dem's layer adds its status, metadata, disk reserve and (on read) its cut-short checks.",
        "",
    ])
    outputs.write(Path(args.out), results, table, settings=vars(args), scene="letter")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
