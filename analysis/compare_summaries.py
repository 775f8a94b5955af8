"""Two study folders' summaries compared key by key: does a newer vane_dem give the same numbers?

Usage::

    python analysis/compare_summaries.py OLD_DIR NEW_DIR

For every ``summary.json`` under OLD_DIR (the study's own and each replica's),
every key it has must be in the same file under NEW_DIR with the same value
(numbers equal as numbers, so ``3`` and ``3.0`` agree; a JSON ``true`` is not
``1``).  Keys that say when and how fast rather than what (wall times,
``reused``, ``provenance``, ``layout_version``) are left out; keys only the
new file has are listed, not counted as differences.  An old one-packing
folder (records in OLD_DIR/runs) is compared with NEW_DIR's replica 0, its
verdict with NEW_DIR's top.  Exit status 1 when anything differs.

How it was used for the one-pipeline, one-schema change (layout 2.0) is in
``docs/formats.md``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

#: keys that are not results: when, how fast, on which machine, which layout
NOT_RESULTS = {"wall_s", "runs_wall_s", "fit_wall_s", "analysis_fit_wall_s", "wall_s_all_starts", "provenance",
               "layout_version", "analysis_wall_s", "runs_core_s", "packings_core_s", "core_seconds",
               "core_seconds_parts"}


def differences(old, new, path: str = "$") -> list[str]:
    """Where ``new`` does not hold what ``old`` holds (``old``'s keys only; see the module docstring)."""
    if isinstance(old, dict):
        if not isinstance(new, dict):
            return [f"{path}: an object became {type(new).__name__}"]
        out = []
        for k, v in old.items():
            if k in NOT_RESULTS or (path.startswith("$.runs.") and k == "reused"):
                continue
            out += [f"{path}.{k}: missing"] if k not in new else differences(v, new[k], f"{path}.{k}")
        return out
    if isinstance(old, list):
        if not isinstance(new, list) or len(old) != len(new):
            return [f"{path}: a list of {len(old)} became {new!r:.60}"]
        return [d for i, (a, b) in enumerate(zip(old, new)) for d in differences(a, b, f"{path}[{i}]")]
    same = old == new and isinstance(old, bool) == isinstance(new, bool)
    return [] if same else [f"{path}: {old!r} became {new!r}"]


def pairs(old: Path, new: Path) -> list[tuple[str, dict, dict]]:
    """(name, old summary, new summary) for every summary of ``old``, matched to ``new``'s layout."""
    def load(p: Path) -> dict:
        return json.loads(p.read_text())

    if (old / "runs").is_dir() and not (old / "replicas").is_dir():  # the one-packing layout of vane_dem < 0.2
        one = load(old / "summary.json")
        top = load(new / "summary.json")
        replica = {k: v for k, v in one.items() if k not in ("replicas", "verdict")}
        return [("summary.json (replica keys) -> replicas/r00/summary.json", replica,
                 load(new / "replicas" / "r00" / "summary.json")),
                ("summary.json (replicas, verdict) -> summary.json",
                 {k: one[k] for k in ("replicas", "verdict") if k in one}, top)]
    return [(str(f.relative_to(old)), load(f), load(new / f.relative_to(old)))
            for f in sorted(old.rglob("summary.json"))]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    a = ap.parse_args(argv)
    total = 0
    for name, o, n in pairs(a.old, a.new):
        d = differences(o, n)
        total += len(d)
        added = sorted(set(n) - set(o)) if name.endswith("summary.json") and "->" not in name else []
        print(f"{name}: {len(d)} differences" + (f"; new keys at its top: {', '.join(added)}" if added else ""))
        for line in d[:20]:
            print("   ", line)
    return 1 if total else 0


if __name__ == "__main__":
    sys.exit(main())
