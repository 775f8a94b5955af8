"""Where an analysis script's products go: ``results.json`` (every number, with units), ``table.md`` and
``statepoint.json`` (what made them: settings, scene, commit, date, cores).

One helper for the scripts that write both (``decide_replay.py``,
``hold_rest.py``, ``bench_skin.py``, ``paired_change.py``,
``probe_rule_check.py``, ``bench_checksum.py``); the scripts that write their own
results (``letter.py``, ``bench_early_stop.py``, ``dem_accuracy.py``,
``drift_origin.py``) call :func:`write_statepoint` beside them. All through
:mod:`vane_dem.storage`, the package's one writer (atomic: an interrupted
script leaves the previous files, never half a file).
"""

from __future__ import annotations

import json
import os
import subprocess
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Mapping

import vane_dem
from vane_dem import storage

#: the keys of every statepoint.json (a kept folder's reconstructed one adds ``source``, ``commit_first_kept``, ``commit_last_changed``)
STATEPOINT_KEYS = ("scene", "settings", "commit", "date", "cores", "vane_dem", "reconstructed")


def _commit() -> str | None:
    """``git rev-parse HEAD`` of the checkout this file is in, or None (no git, not a checkout)."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent, capture_output=True,
                             text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return (out.stdout.strip() or None) if out.returncode == 0 else None


def study_scene(study_dir: Path) -> str | None:
    """The scene name a finished study ran (its summary.json's provenance), or None where it has none."""
    try:
        return json.loads((Path(study_dir) / "summary.json").read_text())["provenance"]["scene"]["name"]
    except (OSError, ValueError, KeyError, TypeError):
        return None


def statepoint(settings: Mapping[str, Any] | None = None, scene: str | None = None) -> dict:
    """What a run of a script was: its settings (an argparse namespace as a dict: paths as text), the scene, the
    commit, the UTC date, the machine's cores and the package's version."""
    plain = json.loads(json.dumps(dict(settings or {}), default=str))
    return {"scene": scene, "settings": plain, "commit": _commit(),
            "date": datetime.now(timezone.utc).isoformat(timespec="seconds"), "cores": os.cpu_count(),
            "vane_dem": vane_dem.__version__, "reconstructed": False}


def write_statepoint(out: Path, settings: Mapping[str, Any] | None = None, scene: str | None = None) -> dict:
    """Write ``out/statepoint.json`` (``out`` created) and return it."""
    sp = statepoint(settings, scene)
    Path(out).mkdir(parents=True, exist_ok=True)
    storage.write_json(Path(out) / "statepoint.json", sp)
    return sp


def write(out: Path, results: dict, table: str, settings: Mapping[str, Any] | None = None,
          scene: str | None = None) -> None:
    """Write ``out/results.json``, ``out/table.md`` and ``out/statepoint.json`` (``out`` created); print the table."""
    out.mkdir(parents=True, exist_ok=True)
    storage.write_json(out / "results.json", results)
    storage.write_text(out / "table.md", table)
    write_statepoint(out, settings, scene)
    print(table)
