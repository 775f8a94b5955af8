"""Where a result comes from: invocation, scene source, code version, machine, dependency versions.

Every record and study stores :func:`collect` under ``/meta/provenance``
(``summary.json`` ``provenance``), so that a number can be traced to the
command that made it, the exact scene text, the commit of the code and the
versions of everything it ran on.  The CLI notes its command line and
``--set`` overrides once (:func:`note_invocation`); a Python caller gets
``sys.argv`` and no overrides.

JSON has no infinity: :func:`collect` writes an infinite float (``--set
protocol.ramp_rate=inf``) as the string ``"inf"`` (``"-inf"``, and ``"nan"``),
as :meth:`vane_dem.scene.Scene.to_dict` does (:func:`json_safe`); such an
override loads again as it was (:func:`vane_dem.scene.load_scene` reads
``"inf"`` in a float field as infinity).
"""

from __future__ import annotations

import functools
import importlib.metadata
import math
import os
import platform
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any, Mapping

from . import __version__

#: distributions whose versions shape a result (None where not installed)
DEPENDENCIES = ("lammps", "mpich", "numpy", "scipy", "h5py", "MDAnalysis", "matplotlib", "tqdm", "dask",
                "distributed")

_INVOCATION: dict[str, Any] = {}


def json_safe(obj: Any) -> Any:
    """``obj`` with every non-finite float written as the string ``"inf"``, ``"-inf"`` or ``"nan"``.

    Dicts, lists and tuples are copied with their items converted (tuples as
    lists); anything else is returned as it is.  What JSON writes with
    ``allow_nan=False`` (:func:`vane_dem.storage.to_json`) without refusing it.
    """
    if isinstance(obj, float) and not math.isfinite(obj):  # numpy's float64 is a float too
        return "nan" if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


def note_invocation(argv: list[str], overrides: Mapping[str, Any] | None = None) -> None:
    """Remember the command line and the ``--set`` overrides of this process (called by the CLI)."""
    _INVOCATION.clear()
    _INVOCATION.update(command_line=["vane-dem", *argv], overrides=dict(overrides or {}))


def invocation() -> dict[str, Any]:
    """The noted command line and overrides, or ``sys.argv`` and none for a Python caller."""
    return dict(_INVOCATION) if _INVOCATION else {"command_line": list(sys.argv), "overrides": {}}


@functools.lru_cache(maxsize=1)
def versions() -> dict[str, str | None]:
    """Installed versions of vane_dem's dependencies (``None`` for one not installed)."""
    out: dict[str, str | None] = {}
    for pkg in DEPENDENCIES:
        try:
            out[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            out[pkg] = None
    return out


@functools.lru_cache(maxsize=1)
def git_commit() -> str | None:
    """The commit of the package's source tree (with ``+dirty`` for local changes), or None outside a checkout."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=5)
        if head.returncode != 0:
            return None
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no", "--", "."],
                               capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def collect(*, scene: Any = None, lammps_version: int | None = None, mpi_ranks: int = 1,
            started: str | None = None) -> dict[str, Any]:
    """Everything that traces a result to its origin (JSON-ready: non-finite floats as strings, :func:`json_safe`).

    Parameters
    ----------
    scene : Scene, optional
        Its name, origin (bundled name or file path) and source text are stored.
    lammps_version : int, optional
        ``lammps.version()`` of the instance that ran (None for no DEM).
    mpi_ranks : int
        MPI ranks of that instance.
    started : str, optional
        ISO 8601 start time (default: now).
    """
    from .storage import now

    out: dict[str, Any] = {
        "vane_dem": __version__,
        "git_commit": git_commit(),
        "lammps_version": lammps_version,
        "mpi_ranks": mpi_ranks,
        "packages": versions(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "started": started or now(),
        **invocation(),
    }
    if scene is not None:
        out["scene"] = {"name": scene.name, "origin": scene.origin, "text": scene.source}
    return json_safe(out)
