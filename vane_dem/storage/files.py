"""Whole-or-nothing files: text, JSON, CSV, figures and LAMMPS's own outputs, moved into place atomically.

A final product appears whole or not at all: it is written to a temporary
file in the same folder, flushed to the disk, and moved into place with
:func:`os.replace` (atomic on POSIX), its folder flushed after.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np

from ..errors import DiskFullError, is_disk_full


def now() -> str:
    """The current UTC time, ISO 8601, to the second."""
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


# --------------------------------------------------------------------------
# whole-or-nothing files


def _umask() -> int:
    """The process's umask (read by setting it and setting it back: there is no other portable way)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _part_prefix(path: Path) -> str:
    """The start of a temporary file's name beside ``path``: ``.<name>.<host>-<pid>.``, so its writer can be told."""
    import socket

    return f".{path.name}.{socket.gethostname()}-{os.getpid()}."


def remove_leftover_parts(path: str | os.PathLike) -> list[Path]:
    """Remove the temporary files of earlier writes of ``path`` whose writer is gone (killed mid-write); the removed.

    A temporary file names its writer's host and pid (:func:`_part_prefix`):
    one of this host whose process no longer runs is a leftover.  Files of
    other hosts (a shared folder) and of live writers are left alone.
    """
    import glob
    import socket

    path = Path(path)
    host, removed = socket.gethostname(), []
    for part in path.parent.glob(f".{glob.escape(path.name)}.*.part"):
        # ".<name>." + "<host>-<pid>.<random>" + ".part": a host name may hold dots, mkstemp's random part none
        who = part.name[len(path.name) + 2:-len(".part")].rpartition(".")[0]
        part_host, _, pid = who.rpartition("-")
        if part_host != host or not pid.isdigit() or _alive(int(pid)):
            continue
        with contextlib.suppress(FileNotFoundError):
            part.unlink()
            removed.append(part)
    return removed


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs on this host."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def _fsync(path: Path, *, folder: bool = False) -> None:
    """Flush ``path`` (a file, or a folder's entries) to the disk: a rename is durable only after both are."""
    fd = os.open(path, os.O_RDONLY | (os.O_DIRECTORY if folder else 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; move it onto ``path`` on success.

    On any exception the temporary file is removed and ``path`` is left as it
    was (absent, or its previous complete content).  The published file has
    the mode the user's umask gives a new file.  The file is flushed to the
    disk before the rename and its folder after it, so that a power loss
    publishes the whole new file or keeps the old one, never an empty one.
    Temporary files that an earlier, killed write of ``path`` left are
    removed first (:func:`remove_leftover_parts`).

    Raises
    ------
    DiskFullError
        The disk filled (one line; the previous file is intact).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_leftover_parts(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=_part_prefix(path), suffix=".part", dir=path.parent)
    except OSError as exc:
        if is_disk_full(exc):
            raise DiskFullError(path, _PRODUCT_KEPT) from None
        raise
    try:
        # mkstemp makes the file 0600 whatever the umask; the published file gets the mode any new file of
        # the user's would (0644 under umask 022), so that other users and workers can read the results
        os.fchmod(fd, 0o666 & ~_umask())
    finally:
        os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        _fsync(tmp_path)
        os.replace(tmp_path, path)
        _fsync(path.parent, folder=True)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        if is_disk_full(exc) and not isinstance(exc, DiskFullError):
            raise DiskFullError(path, _PRODUCT_KEPT) from None
        raise


#: what a full disk leaves of a product written whole (:func:`atomic_path`)
_PRODUCT_KEPT = "the file it replaces, if any, is intact (free some space, then run the command again)"


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` atomically and return the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def to_json(obj: Any, *, indent: int | None = 2) -> str:
    """Serialise ``obj`` (numpy scalars and arrays allowed) to strict JSON.

    Non-finite floats are refused (``allow_nan=False``): a JSON file of
    vane_dem never contains NaN or Infinity.  Callers encode an infinite
    ramp rate or an undefined quantity explicitly (``None`` or a string).
    """
    return json.dumps(obj, indent=indent, default=_json_default, allow_nan=False, sort_keys=False)


def write_json(path: str | os.PathLike, obj: Any) -> Path:
    """Write ``obj`` as JSON to ``path`` atomically."""
    return write_text(path, to_json(obj) + "\n")


def save_figure(fig: Any, path: str | os.PathLike, **kwargs: Any) -> Path:
    """Save a matplotlib figure to ``path`` atomically (format from the suffix)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=path.suffix.lstrip(".") or "png", **kwargs)
    return path


def write_csv(path: str | os.PathLike, columns: Mapping[str, np.ndarray], units: Mapping[str, str]) -> Path:
    """Write equal-length columns to a CSV file atomically.

    The header names each column with its unit, ``name [unit]`` (a column
    without one, text or a count, by its name alone).  Numeric
    columns are written with 10 significant digits (``nan`` where
    undetermined); a column of strings (a point's name) as text.
    """
    names = list(columns)
    cols = [np.asarray(columns[n]) for n in names]
    text = [c.dtype.kind in "USO" for c in cols]
    cols = [c if t else c.astype(float) for c, t in zip(cols, text)]
    header = ",".join(f"{n} [{units[n]}]" if units.get(n) else n for n in names)  # no empty brackets
    rows = [",".join(str(c[i]) if t else f"{c[i]:.10g}" for c, t in zip(cols, text))
            for i in range(len(cols[0]) if cols else 0)]
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join([header, *rows]) + "\n", encoding="utf-8")
    return Path(path)


# --------------------------------------------------------------------------
# files written by LAMMPS itself (packings, body files)


@contextlib.contextmanager
def lammps_output(path: str | os.PathLike, *, root: bool = True) -> Iterator[Path]:
    """Yield a temporary path for LAMMPS to write (``write_data``); publish it atomically.

    Under MPI every rank enters the block but only rank 0 (``root``) moves
    the file into place: LAMMPS writes data files from rank 0 alone.
    """
    path = Path(path)
    if root:
        path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f"{_part_prefix(path)}lammps.part"
    if root:
        remove_leftover_parts(path)
    try:
        yield tmp
        if root:
            os.replace(tmp, path)
    except BaseException:
        if root:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
        raise


def remove_file(path: str | os.PathLike) -> None:
    """Remove a file if it is there."""
    with contextlib.suppress(FileNotFoundError):
        Path(path).unlink()


def remove_tree(path: str | os.PathLike) -> None:
    """Remove a folder of vane_dem's own files (a checkpoint) if it is there."""
    import shutil

    path = Path(path)
    if path.is_dir():
        shutil.rmtree(path, ignore_errors=True)


def check_writable(path: str | os.PathLike) -> Path:
    """Raise ``OSError`` unless a file can be created at ``path``.

    Probes with a temporary file in the nearest existing ancestor folder
    (removed at once); ``path`` itself is not created.
    """
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{path} is a directory")
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise NotADirectoryError(f"{parent} is not a directory")
    fd, probe = tempfile.mkstemp(prefix=".probe.", dir=parent)
    os.close(fd)
    os.unlink(probe)
    if path.exists() and not os.access(path, os.W_OK):
        raise PermissionError(f"{path} is not writable")
    return path
