"""Where an analysis script's products go: ``results.json`` (every number, with units) and ``table.md``.

One helper for the scripts that write both (``decide_replay.py``,
``hold_rest.py``, ``bench_skin.py``, ``paired_change.py``,
``probe_rule_check.py``), through
:mod:`vane_dem.storage`, the package's one writer (atomic: an interrupted
script leaves the previous files, never half a file).
"""

from __future__ import annotations

from pathlib import Path

from vane_dem import storage


def write(out: Path, results: dict, table: str) -> None:
    """Write ``out/results.json`` and ``out/table.md`` (``out`` created) and print the table."""
    out.mkdir(parents=True, exist_ok=True)
    storage.write_json(out / "results.json", results)
    storage.write_text(out / "table.md", table)
    print(table)
