"""The HDF5 record of one run: its writer (SWMR, flushed as it goes), its reader (checksums verified), its layout.

The layout is documented in :mod:`vane_dem.storage`.
"""

from __future__ import annotations

import json
import os
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import h5py
import numpy as np

from ..errors import DamagedFileError, DiskFullError, NewerLayoutError, is_disk_full
from .files import atomic_path, now, remove_file, to_json
from ..status import Outcome, failure_status, outcome

LAYOUT_NAME = "vane_dem"
LAYOUT_VERSION = "1.2"
STUDY_LAYOUT_NAME = "vane_dem_study"
STUDY_LAYOUT_VERSION = "1.1"
_STATUS_DTYPE = h5py.string_dtype("utf-8", 512)


# --------------------------------------------------------------------------
# HDF5 records


class RecordWriter:
    """Write one run's record to HDF5 as the run goes.

    Parameters
    ----------
    path : path-like
        File to create.  It must not exist unless ``overwrite`` is true.
    kind : str
        What the record holds (``"dem_run"``, ``"fluidity_simulation"``).
    columns : mapping of str to str
        Time-series names and their units, fixed for the life of the file.
    meta : mapping of str to JSON-able
        Metadata stored as JSON strings under ``/meta`` (scene, provenance,
        seed, ...).  Written once, before the first sample.
    static : mapping of str to (array, units)
        Arrays written once under ``/static``.
    chunk : int
        HDF5 chunk length of the time series, in samples.
    overwrite : bool
        Replace an existing file.

    Notes
    -----
    Use as a context manager; leaving the block with an exception marks the
    record ``failed: <message>`` but keeps every appended sample.

    A full disk: the writer holds :data:`RESERVE_BYTES` of disk in a hidden
    file beside the record while it is open (``.<name>.reserve``).  When a
    write fails for want of space it gives them back and raises
    :class:`~vane_dem.errors.DiskFullError`, so that the rows in memory, the
    status ``failed: no space left on device`` and the file's closing still
    find room: the record stays readable with every sample.
    """

    #: disk held back for the last writes after a full disk (two chunks of every column and the metadata), bytes
    RESERVE_BYTES = 512 * 1024

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        kind: str,
        columns: Mapping[str, str],
        meta: Mapping[str, Any] | None = None,
        static: Mapping[str, tuple[np.ndarray, str]] | None = None,
        chunk: int = 1024,
        overwrite: bool = False,
    ):
        self.path = Path(path)
        if self.path.exists() and not overwrite:
            raise FileExistsError(f"{self.path} exists; pass overwrite=True or choose another path")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.columns = dict(columns)
        self._reserve = _hold_space(self.path, self.RESERVE_BYTES)
        try:
            self._create(kind, meta, static, chunk)
        except BaseException:
            self._release()
            raise

    def _create(self, kind: str, meta: Mapping[str, Any] | None, static: Mapping[str, tuple[np.ndarray, str]] | None,
                chunk: int) -> None:
        self._f = self._guard(lambda: h5py.File(self.path, "w", libver="latest"))
        f = self._f
        f.attrs["layout"] = LAYOUT_NAME
        f.attrs["layout_version"] = LAYOUT_VERSION
        f.attrs["kind"] = kind
        f.attrs["units_system"] = "SI"
        f.attrs["created"] = now()
        g = f.create_group("meta")
        for key, value in (meta or {}).items():
            g.attrs[key] = to_json(value, indent=None)
        s = f.create_group("static")
        for key, (arr, unit) in (static or {}).items():
            d = create_checked(s, key, np.asarray(arr))
            d.attrs["units"] = unit
        ts = f.create_group("timeseries")
        self._ds = {}
        for name, unit in self.columns.items():
            d = ts.create_dataset(name, shape=(0,), maxshape=(None,), dtype="f8", chunks=(chunk,), fletcher32=True)
            d.attrs["units"] = unit
            self._ds[name] = d
        self._status = f.create_dataset("status", shape=(), dtype=_STATUS_DTYPE)
        self._status[()] = "running"
        # SWMR allows no new attribute or dataset once it starts: the end time has its place now
        self._finished = f.create_dataset("finished", shape=(), dtype=_STATUS_DTYPE)
        self._finished[()] = ""
        self.n = 0
        f.swmr_mode = True
        f.flush()

    # the context-manager protocol keeps the "failed" status honest
    def __enter__(self) -> "RecordWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if self._f.id.valid:
            if exc is not None:
                self.set_status(failure_status(exc))
            self.close()

    def append(self, rows: Mapping[str, np.ndarray | float]) -> None:
        """Append samples (same length for every column) and flush them to disk."""
        missing = set(self.columns) - set(rows)
        if missing:
            raise KeyError(f"append() lacks columns {sorted(missing)}")
        arrays = {k: np.atleast_1d(np.asarray(rows[k], dtype=float)) for k in self.columns}
        lengths = {a.shape[0] for a in arrays.values()}
        if len(lengths) != 1:
            raise ValueError(f"columns of unequal length: { {k: a.shape for k, a in arrays.items()} }")
        m = lengths.pop()
        if m == 0:
            return

        def write() -> None:
            for k, a in arrays.items():
                d = self._ds[k]
                d.resize((self.n + m,))
                d[self.n :] = a
            for d in self._ds.values():
                d.flush()

        self._guard(write)  # a second try after a full disk writes the same rows to the same places
        self.n += m

    def _guard(self, write):
        """``write()``; on a full disk, the reserve given back and :class:`~vane_dem.errors.DiskFullError`."""
        try:
            return write()
        except (OSError, RuntimeError) as exc:
            if not is_disk_full(exc):
                raise
            self._release()
            raise DiskFullError(self.path) from None

    def _release(self) -> None:
        reserve, self._reserve = getattr(self, "_reserve", None), None
        if reserve is not None:
            remove_file(reserve)

    def truncate(self, n: int) -> None:
        """Drop samples past the first ``n`` (used when resuming from a checkpoint)."""
        if not 0 <= n <= self.n:
            raise ValueError(f"cannot truncate {self.n} samples to {n}")
        for d in self._ds.values():
            d.resize((n,))
            d.flush()
        self.n = n

    def set_status(self, status: str) -> None:
        """Set the record's status string (``running``, ``complete``, ``failed: ...``)."""
        def write() -> None:
            self._status[()] = status
            self._status.flush()
            self._finished[()] = "" if status == "running" else now()
            self._finished.flush()

        self._guard(write)

    def close(self) -> None:
        """Close the file; the status is left as last set."""
        try:
            if self._f.id.valid:
                self._guard(self._f.flush)
                self._f.close()
        finally:
            self._release()

    @classmethod
    def reopen(cls, path: str | os.PathLike, *, meta: Mapping[str, Any] | None = None) -> "RecordWriter":
        """Reopen an existing record to append more samples (resume after a kill).

        ``meta`` entries are (re)written under ``/meta`` before SWMR starts
        (e.g. the list of resumes).
        """
        self = cls.__new__(cls)
        self.path = Path(path)
        self._reserve = _hold_space(self.path, self.RESERVE_BYTES)
        try:
            self._open_existing(meta)
        except BaseException:
            self._release()
            raise
        return self

    def _open_existing(self, meta: Mapping[str, Any] | None) -> None:
        try:
            self._f = h5py.File(self.path, "r+", libver="latest")
        except OSError:
            # a SWMR writer that was killed leaves the superblock marked "open for
            # write"; HDF5 then refuses r+ (h5clear would reset the flag).  Copy
            # the readable content into a fresh file, replace the old one
            # atomically, and open that.
            _rewrite_record(self.path)
            self._f = h5py.File(self.path, "r+", libver="latest")
        for key, value in (meta or {}).items():
            self._f["meta"].attrs[key] = to_json(value, indent=None)
        ts = self._f["timeseries"]
        self._ds = {k: ts[k] for k in ts}
        self.columns = {k: str(ts[k].attrs["units"]) for k in ts}
        lengths = {d.shape[0] for d in self._ds.values()}
        self.n = min(lengths) if lengths else 0
        if len(lengths) > 1:  # a kill between two column writes: keep the common prefix
            for d in self._ds.values():
                d.resize((self.n,))
        self._status = self._f["status"]
        self._status[()] = "running"
        if "finished" not in self._f:  # a layout 1.0 record gets its end time too
            self._f.create_dataset("finished", shape=(), dtype=_STATUS_DTYPE)
        self._finished = self._f["finished"]
        self._finished[()] = ""
        self._f.swmr_mode = True
        self._f.flush()


def _hold_space(path: Path, nbytes: int) -> Path:
    """A hidden file of ``nbytes`` allocated on disk beside ``path`` (:attr:`RecordWriter.RESERVE_BYTES`)."""
    reserve = path.parent / f".{path.name}.reserve"
    try:
        fd = os.open(reserve, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        try:
            os.posix_fallocate(fd, 0, nbytes)
        finally:
            os.close(fd)
    except OSError as exc:
        remove_file(reserve)
        if is_disk_full(exc):
            raise DiskFullError(path) from None
        raise
    return reserve


def _rewrite_record(path: Path) -> None:
    """Copy a record (read in SWMR mode: flushed samples only) to a fresh file in its place."""
    with _swmr_reader(check_hdf5_file(path)) as src, atomic_path(path) as tmp:
        with h5py.File(tmp, "w", libver="latest") as dst:
            for k, v in src.attrs.items():
                dst.attrs[k] = v
            g = dst.create_group("meta")
            for k, v in src["meta"].attrs.items():
                g.attrs[k] = v
            src.copy(src["static"], dst, name="static")
            ts_src = src["timeseries"]
            for k in ts_src:
                _check_chunks(ts_src[k], path, path.stat().st_size)
            n = min((ts_src[k].shape[0] for k in ts_src), default=0)
            ts = dst.create_group("timeseries")
            for k in ts_src:
                d0 = ts_src[k]
                d = ts.create_dataset(k, data=d0[:n], maxshape=(None,), dtype="f8", chunks=d0.chunks,
                                      fletcher32=d0.fletcher32)
                for a, v in d0.attrs.items():
                    d.attrs[a] = v
            st = dst.create_dataset("status", shape=(), dtype=_STATUS_DTYPE)
            st[()] = src["status"][()]
            if "finished" in src:
                fin = dst.create_dataset("finished", shape=(), dtype=_STATUS_DTYPE)
                fin[()] = src["finished"][()]


@dataclass
class Record:
    """A record read back from HDF5: time series with units, metadata and status."""

    path: Path
    kind: str
    layout_version: str
    status: str
    meta: dict[str, Any]
    timeseries: dict[str, np.ndarray]
    units: dict[str, str]
    static: dict[str, np.ndarray] = field(default_factory=dict)
    created: str = ""
    finished: str = ""

    def __getitem__(self, name: str) -> np.ndarray:
        return self.timeseries[name]

    def __len__(self) -> int:
        return min((len(v) for v in self.timeseries.values()), default=0)

    @property
    def outcome(self) -> Outcome:
        """How the run ended, typed (:func:`vane_dem.status.outcome` of :attr:`status`)."""
        return outcome(self.status) or Outcome.FAILED


#: HDF5's file signature (format specification, section II.A)
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"

#: metadata read attempts of a SWMR reader.  HDF5 retries a read whose checksum fails (a concurrent writer
#: may be mid-write) with a back-off that doubles from 1 ns: its default of 100 attempts waits for ~2^100 ns,
#: i.e. forever, on a file whose metadata is damaged for good (a copy with its tail lost).  26 attempts wait
#: ~0.1 s in all, some thousand times longer than a writer's flush needs.
SWMR_READ_ATTEMPTS = 26


def _hdf5_library() -> Any:
    """The HDF5 C library h5py runs on (ctypes), or None where it cannot be found.

    Written by hand because h5py does not expose ``H5Pset_metadata_read_attempts``; the library is
    the one already mapped into this process (Linux: ``/proc/self/maps``), so its handles are h5py's.
    """
    import ctypes

    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as maps:
            paths = {line.split()[-1] for line in maps if "libhdf5" in line and "_hl" not in line.split("/")[-1]}
    except OSError:
        return None
    for lib_path in sorted(paths):
        try:
            lib = ctypes.CDLL(lib_path)
            fn = lib.H5Pset_metadata_read_attempts
        except (OSError, AttributeError):
            continue
        fn.argtypes, fn.restype = [ctypes.c_int64, ctypes.c_uint], ctypes.c_int
        return lib
    return None


_LIB: list[Any] = []


def _swmr_reader(path: Path) -> h5py.File:
    """Open ``path`` read-only in SWMR mode, with :data:`SWMR_READ_ATTEMPTS` metadata read attempts."""
    if not _LIB:
        _LIB.append(_hdf5_library())
    fapl = h5py.h5p.create(h5py.h5p.FILE_ACCESS)
    fapl.set_libver_bounds(h5py.h5f.LIBVER_LATEST, h5py.h5f.LIBVER_LATEST)
    if _LIB[0] is not None:
        _LIB[0].H5Pset_metadata_read_attempts(fapl.id, SWMR_READ_ATTEMPTS)
    fid = h5py.h5f.open(os.fsencode(path), h5py.h5f.ACC_RDONLY | h5py.h5f.ACC_SWMR_READ, fapl=fapl)
    return h5py.File(fid)


def check_hdf5_file(path: str | os.PathLike) -> Path:
    """Refuse, at once, a file that cannot be a whole HDF5 file; return its path.

    Reads only the superblock (48 bytes): the signature, and for superblock
    versions 2 and 3 (every record of vane_dem) the end-of-file address,
    which a file cut short (a copy whose tail was lost, a full disk) no
    longer reaches.  A record whose SWMR writer was killed keeps the address
    written when SWMR started and has grown past it, so it passes: its
    flushed samples are readable.

    Raises
    ------
    DamagedFileError
        Missing, empty, not HDF5, or shorter than its superblock says.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        with open(path, "rb") as fh:
            head = fh.read(48)
    except OSError as exc:
        raise DamagedFileError(path, f"cannot be read ({exc.strerror or exc})") from None
    if size == 0:
        raise DamagedFileError(path, "is empty")
    if head[:8] != _HDF5_SIGNATURE:
        raise DamagedFileError(path, "is not an HDF5 file (no HDF5 signature at its start)")
    if len(head) < 48:
        raise DamagedFileError(path, f"is cut short: {size} bytes, less than an HDF5 superblock")
    if head[8] in (2, 3):
        eof = int.from_bytes(head[28:36], "little")
        if size < eof:
            raise DamagedFileError(path, f"is cut short: {size} bytes of the {eof} its superblock says")
    return path


def read_record(path: str | os.PathLike) -> Record:
    """Read a record written by :class:`RecordWriter` (complete, failed or still running).

    The file is checked first (:func:`check_hdf5_file`) and read with a
    bounded number of metadata read attempts, so a damaged file is refused
    within a second, never waited on.

    Every dataset's fletcher32 checksum (layout 1.2 on) is verified as it
    is read; records of earlier layouts carry none and are read unverified.

    Raises
    ------
    DamagedFileError
        The file is cut short, not HDF5, its metadata or data cannot be
        read, or a dataset fails its checksum (a ``ValueError``: exit code 2
        at the command line; the message names the dataset).
    NewerLayoutError
        A newer vane_dem wrote it (a higher major layout version).
    ValueError
        If the file is not a vane_dem record or its major layout version is
        not the one this version reads.
    """
    path = check_hdf5_file(path)
    try:
        return _read_record(path)
    except (OSError, KeyError, TypeError, RuntimeError) as exc:  # HDF5's own complaints about a damaged file
        raise DamagedFileError(path, f"cannot be read: {' '.join(str(exc).split())}") from None


def _read_record(path: Path) -> Record:
    with _swmr_reader(path) as f:
        if f.attrs.get("layout") != LAYOUT_NAME:
            raise ValueError(f"{path} is not a vane_dem record")
        version = str(f.attrs["layout_version"])
        check_layout_version(path, version, LAYOUT_VERSION)
        ts = f["timeseries"]
        size = path.stat().st_size
        for k in ts:
            _check_chunks(ts[k], path, size)
        status, finished = (_text(f[k][()]) if k in f else "" for k in ("status", "finished"))
        series = {k: _verified(ts[k], path, live=status == "running") for k in ts}
        n = min((len(v) for v in series.values()), default=0)
        series = {k: v[:n] for k, v in series.items()}
        units = {k: str(ts[k].attrs["units"]) for k in ts}
        meta = {k: json.loads(v) for k, v in f["meta"].attrs.items()}
        static = {k: _verified(f["static"][k], path) for k in f["static"]}
        return Record(path, str(f.attrs["kind"]), version, status, meta, series, units, static,
                      created=str(f.attrs.get("created", "")), finished=finished)


def check_layout_version(path: Path, version: str, current: str) -> None:
    """Refuse a file whose layout ``version`` is not of ``current``'s major number: one line, never overwritten.

    Raises
    ------
    NewerLayoutError
        A higher major number (a newer vane_dem wrote it): the file is left as it is.
    ValueError
        Anything else that is not ``<major>.<minor>`` of ``current``'s major.
    """
    major = current.split(".")[0]
    m = re.fullmatch(r"(\d+)\.(\d+)", version)
    if m is not None and int(m.group(1)) > int(major):
        raise NewerLayoutError(path, version, f"{major}.x")
    if m is None or m.group(1) != major:
        raise ValueError(f"{path}: layout version {version!r}, this vane_dem reads {major}.x")


def refuse_newer(path: str | os.PathLike) -> None:
    """Raise :class:`NewerLayoutError` if ``path`` is a record or study file of a newer vane_dem; else nothing.

    For a writer about to replace ``path`` (a rerun, ``--overwrite``): a
    newer version's data is never overwritten.  A file that is absent,
    damaged or not vane_dem's is left to the caller's own checks.
    """
    path = Path(path)
    if not path.is_file():
        return
    try:
        check_hdf5_file(path)
        with _swmr_reader(path) as f:
            layout, version = f.attrs.get("layout"), str(f.attrs.get("layout_version", ""))
    except (OSError, ValueError, KeyError, RuntimeError):
        return
    current = {LAYOUT_NAME: LAYOUT_VERSION, STUDY_LAYOUT_NAME: STUDY_LAYOUT_VERSION}.get(layout)
    if current is not None:
        try:
            check_layout_version(path, version, current)
        except NewerLayoutError:
            raise
        except ValueError:  # only "newer" is refused here
            pass


def create_checked(group: h5py.Group, name: str, data: np.ndarray) -> h5py.Dataset:
    """A dataset of ``data`` that carries HDF5's fletcher32 checksum where HDF5 allows one.

    The checksum needs a chunked layout, hence an array of at least one
    element; a scalar or an empty array is stored plain (nothing to damage
    beyond its metadata, which the file format checksums itself).
    """
    checked = data.ndim > 0 and data.size > 0 and data.dtype.kind in "biuf"
    return group.create_dataset(name, data=data, fletcher32=checked)


#: reads of a live record's dataset before a failed checksum counts as damage: a reader can meet a chunk while
#: its writer rewrites it (SWMR), which the next read sees whole
_LIVE_READ_ATTEMPTS = 5


def _verified(d: h5py.Dataset, path: Path, *, live: bool = False) -> np.ndarray:
    """The whole of dataset ``d``; HDF5 verifies its fletcher32 checksum (where it has one) on the read.

    Raises
    ------
    DamagedFileError
        The checksum fails (a flipped bit, a hand edit): one line naming the file and the dataset.
    """
    for attempt in range(_LIVE_READ_ATTEMPTS if live else 1):
        try:
            return d[()]
        except OSError as exc:
            why = " ".join(str(exc).split())
            if live and attempt + 1 < _LIVE_READ_ATTEMPTS:
                time.sleep(0.02)
                d.refresh()
    checksum = "fails its checksum" if d.fletcher32 else "cannot be read"
    raise DamagedFileError(path, f"is damaged: its dataset {d.name} {checksum} ({why})")


def _check_chunks(d: h5py.Dataset, path: Path, size: int) -> None:
    """Refuse a dataset whose chunks lie past the end of the file: HDF5 would read them as zeros, silently.

    A killed writer's record cut short can keep its chunk index whole (it was
    written before SWMR's flushes moved the end of the file) while the data
    it points to is gone.  ``size`` (bytes) is the file's length when the
    read began; a live SWMR writer may have grown the file and flushed a
    chunk index that reaches past it since, so a chunk past ``size`` is
    checked against the file's length measured again, after the index was
    read: only a file that is still shorter is cut short.
    """
    if d.chunks is None:
        return
    end = 0

    def see(info) -> None:
        nonlocal end
        end = max(end, info.byte_offset + info.size)

    try:
        d.id.chunk_iter(see)
    except AttributeError:  # HDF5 < 1.12.3: one call per chunk
        for i in range(d.id.get_num_chunks()):
            see(d.id.get_chunk_info(i))
    if end > size and end > (now := path.stat().st_size):
        raise DamagedFileError(path, f"is cut short: its dataset {d.name} reaches byte {end}, the file ends at {now}")


def _text(v: Any) -> str:
    return v.decode() if isinstance(v, bytes) else str(v)
