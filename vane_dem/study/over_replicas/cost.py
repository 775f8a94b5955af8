"""What each point cost, observed: core-seconds from the records' own wall times.

A DEM record's ``wall_time`` column counts the wall time since its first
chunk started, the segments before a resume or an extension included
(:mod:`vane_dem.dem.observers`), so its last sample is what the whole
record cost, however many invocations and lengthenings it took; times its
MPI ranks (``meta["provenance"]["mpi_ranks"]``) and OpenMP threads
(``numerics.omp_threads``) it is the record's core-seconds.  A rerun that
reuses a record reads the same cost from it.  The packing's preparation is
in every record's ``meta["packing"]["wall_s"]["total"]`` (the wall time it
took when it was prepared, also when a later study found it in the cache).

A point's cost (:func:`point_costs`) is, summed over the replicas whose run
it is:

* its modulated run;
* its share of the hold at its level: the hold divided equally among the
  replica's modulated runs at that level (the points: each is compared with
  it, and it is as long as the longest of them);
* its share of the replica's ramp, flow-threshold probes and packing,
  divided equally among all the replica's modulated runs.

So the points' costs add up to every record and packing of the replicas
that have a plan; a replica without one (no sigma_Y) is in the study's
total alone.  A record without a ``wall_time`` column (a runner that does
not time its runs) or without a file makes the cost unknown (None, with the
reason); records without packing statistics had no packing to prepare
(0 s).  Pure functions of files; SI units (s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

from ... import storage
from ..specify.plan import CREEP, MODULATED, RAMP, RunSpec

#: the parts of a point's cost, in the order the report gives them
PARTS = ("runs", "holds", "ramps", "probes", "packings")


@dataclass(frozen=True)
class RecordCost:
    """One record's cost.

    Attributes
    ----------
    core_s : float or None
        Last ``wall_time`` x MPI ranks x OpenMP threads, core-s; None
        without a record or without wall times.
    packing_core_s : float or None
        The preparation of the packing it ran on, core-s; 0 where the
        record names no packing statistics, None where they hold no wall time.
    why : str or None
        Why ``core_s`` is None.
    """

    core_s: float | None
    packing_core_s: float | None
    why: str | None = None


def record_cost(path: Path) -> RecordCost:
    """The cost of the record at ``path`` (:class:`RecordCost`)."""
    try:
        rec = storage.read_record(path)
    except (OSError, ValueError, KeyError):
        return RecordCost(None, None, "no readable record")
    meta = rec.meta or {}
    ranks = int((meta.get("provenance") or {}).get("mpi_ranks") or 1)
    threads = max(1, int(((meta.get("scene") or {}).get("numerics") or {}).get("omp_threads") or 0))
    cores = ranks * threads
    packing = meta.get("packing")
    if not packing:
        pack = 0.0
    else:
        total = (packing.get("wall_s") or {}).get("total")
        pack = float(total) * cores if total is not None and math.isfinite(total) else None
    wall = rec.timeseries.get("wall_time")
    if wall is None or len(wall) == 0 or not math.isfinite(float(wall[-1])):
        return RecordCost(None, pack, "no wall_time column")
    return RecordCost(float(wall[-1]) * cores, pack)


@dataclass(frozen=True)
class ReplicaCost:
    """One replica's records and packing, costed.

    Attributes
    ----------
    index : int
    runs : list of (RunSpec or None, str, RecordCost)
        Every record of the study's runs in this replica: its plan entry
        (None for a probe, which is planned wave by wave), its name and cost.
    packing_core_s : float or None
        Its packing's preparation, core-s (None: unknown).
    planned : bool
        The replica has a plan (holds and modulated runs).
    """

    index: int
    runs: list[tuple[RunSpec | None, str, RecordCost]]
    packing_core_s: float | None
    planned: bool = True

    @property
    def runs_core_s(self) -> float | None:
        """Every record's core-s together (None when one is unknown)."""
        vals = [c.core_s for _, _, c in self.runs]
        return None if any(v is None for v in vals) else float(sum(vals))


def replica_cost(index: int, plan: list[RunSpec], names: Iterable[str], run_dir: Path, *,
                 planned: bool = True) -> ReplicaCost:
    """Cost every record ``names`` (the study's runs of this replica) in ``run_dir``; ``plan`` gives their roles."""
    by_name = {r.name: r for r in plan}
    runs = [(by_name.get(n), n, record_cost(run_dir / f"{n}.h5")) for n in names]
    packs = [c.packing_core_s for _, _, c in runs if c.why != "no readable record"]
    # every record of a replica ran on its one packing: the first that knows its cost says it
    known = [p for p in packs if p is not None and p > 0]
    pack = known[0] if known else (0.0 if packs and all(p == 0.0 for p in packs) else None)
    return ReplicaCost(index, runs, pack, planned)


@dataclass(frozen=True)
class PointCost:
    """What one point cost over its replicas, core-s.

    Attributes
    ----------
    core_s : float or None
        The sum of :attr:`parts` (None when one is unknown).
    parts : dict
        ``runs`` (its modulated runs), ``holds``, ``ramps``, ``probes`` and
        ``packings`` (its shares of them), core-s; None where unknown.
    reason : str or None
        Why :attr:`core_s` is None.
    """

    core_s: float | None
    parts: dict[str, float | None]
    reason: str | None = None


def _add(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None else a + b


def point_costs(replicas: list[ReplicaCost]) -> dict[tuple[float, float, float], PointCost]:
    """Each point's cost, by ``(level, delta_key, freq)`` as the study names the point.

    See the module docstring for the shares: a hold is divided among its
    level's modulated runs, the ramp, probes and packing among all the
    replica's modulated runs.
    """
    sums: dict[tuple, dict[str, float | None]] = {}
    missing: dict[tuple, list[str]] = {}
    for rep in replicas:
        if not rep.planned:
            continue
        mods = [(r, n, c) for r, n, c in rep.runs if r is not None and r.role == MODULATED]
        if not mods:
            continue
        per_level: dict[float, int] = {}
        for r, _, _ in mods:
            per_level[r.level] = per_level.get(r.level, 0) + 1
        holds = {r.level: (n, c) for r, n, c in rep.runs if r is not None and r.role == CREEP}
        ramps = [(n, c) for r, n, c in rep.runs if r is not None and r.role == RAMP]
        probes = [(n, c) for r, n, c in rep.runs if r is None]
        for r, name, c in mods:
            key = (r.level, r.delta_key, r.freq)
            part = sums.setdefault(key, dict.fromkeys(PARTS, 0.0))
            miss = missing.setdefault(key, [])
            hold_name, hold = holds.get(r.level, (None, RecordCost(0.0, 0.0)))
            shares = {"runs": (c.core_s, [name] if c.core_s is None else []),
                      "holds": (None if hold.core_s is None else hold.core_s / per_level[r.level],
                                [hold_name] if hold.core_s is None else [])}
            for part_name, group in (("ramps", ramps), ("probes", probes)):
                vals = [x.core_s for _, x in group]
                shares[part_name] = (None if any(v is None for v in vals) else sum(vals) / len(mods),
                                     [n for n, x in group if x.core_s is None])
            shares["packings"] = (None if rep.packing_core_s is None else rep.packing_core_s / len(mods),
                                  ["packing"] if rep.packing_core_s is None else [])
            for part_name, (v, names) in shares.items():
                part[part_name] = _add(part[part_name], v)
                miss += [f"r{rep.index:02d}/{n}" for n in names]
    out = {}
    for key, part in sums.items():
        vals = list(part.values())
        total = None if any(v is None for v in vals) else float(sum(vals))
        why = None
        if total is None:
            miss = missing[key]
            why = (f"{len(miss)} records without wall times (first: {miss[0]})" if miss
                   else "a record's cost is unknown")
        out[key] = PointCost(total, part, why)
    return out
