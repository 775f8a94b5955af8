"""The one place that writes files: HDF5 records, JSON, text and figures.

Every writer here obeys two rules:

* **Final products appear whole or not at all.**  Text, JSON, CSV and
  figures are written to a temporary file in the same folder and moved into
  place with :func:`os.replace`, which is atomic on POSIX.
* **Records survive a kill.**  A time-series record is an HDF5 file in SWMR
  (single writer, multiple readers) mode: all metadata is written before SWMR
  starts, afterwards only resizable datasets grow and every
  :meth:`RecordWriter.append` flushes them.  HDF5 orders SWMR metadata writes
  so that the file on disk is consistent after each flush; a writer killed at
  any moment leaves a readable file holding every flushed sample.

HDF5 layout (version :data:`LAYOUT_VERSION`), in the spirit of HOOMD-blue's
versioned GSD/HDF5 schemas::

    /                      attrs: layout="vane_dem", layout_version, kind,
                                  units_system="SI", created
    /meta                  attrs: JSON strings (scene, provenance, ...)
    /timeseries/<name>     1-D float64, resizable, attr ``units``
    /static/<name>         any array written once, attr ``units``
    /status                scalar string: "running", "complete", "complete (stopped: ...)",
                           "failed: <why>" ("failed: interrupted" after Ctrl-C)
    /finished              scalar string: ISO 8601 time the status left "running" ("" until then;
                           since layout 1.1); the start time is the root attribute ``created``

Readers should check ``layout_version``: a change of the major number means
an incompatible layout.

Study files (:func:`write_tree`, layout :data:`STUDY_LAYOUT_VERSION`)
--------------------------------------------------------------------
A study (``vane-dem study``) writes one HDF5 file at the top of its folder,
whole to a temporary file and moved into place::

    /                        attrs: layout="vane_dem_study", layout_version,
                                    kind="study", units_system="SI", created
    /spec                    attrs: scene, study (JSON)
    /summary                 attrs: json (= summary.json)
    /points/<col>            one entry per point over replicas, attr ``units``
                             (NaN where summary.json says null); attr ``names``
    /replicas/rNN            external link to replicas/rNN/study.h5 (below)

and one per replica (packing) in ``replicas/rNN/``, that gathers its runs
and fits::

    /                        attrs: layout="vane_dem_study", layout_version,
                                    kind="study", units_system="SI", created
    /spec                    attrs: scene, study (JSON)
    /summary                 attrs: json (= summary.json)
    /runs/<name>             attrs: role, sigma0, delta, freq (SI), status
    /runs/<name>/timeseries/<col>   copy of the run record, attr ``units``
    /runs/<name>/meta        attrs: JSON strings of the run record
    /analysis/points/<col>   one entry per modulated point, attr ``units``;
                             NaN only where summary.json says null, with the
                             reason in attr ``null_reason`` of /analysis/points
    /fit                     attrs: G, a, r, sigma_D and ``<p>_stderr`` (SI)
    /fit/cov_log             covariance of (ln G, ln a, ln r)
    /fit/curves/<run>/{time, gamma_model}   the fitted model over each record
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping

import h5py
import numpy as np

from .errors import DamagedFileError, DiskFullError, LockedError, is_disk_full

LAYOUT_NAME = "vane_dem"
LAYOUT_VERSION = "1.1"
STUDY_LAYOUT_NAME = "vane_dem_study"
STUDY_LAYOUT_VERSION = "1.0"
_STATUS_DTYPE = h5py.string_dtype("utf-8", 512)


# --------------------------------------------------------------------------
# whole-or-nothing files


def _umask() -> int:
    """The process's umask (read by setting it and setting it back: there is no other portable way)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; move it onto ``path`` on success.

    On any exception the temporary file is removed and ``path`` is left as it
    was (absent, or its previous complete content).  The published file has
    the mode the user's umask gives a new file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    try:
        # mkstemp makes the file 0600 whatever the umask; the published file gets the mode any new file of
        # the user's would (0644 under umask 022), so that other users and workers can read the results
        os.fchmod(fd, 0o666 & ~_umask())
    finally:
        os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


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
# HDF5 records


def now() -> str:
    """The current UTC time, ISO 8601, to the second."""
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


_now = now


def failure_status(exc: BaseException) -> str:
    """The status a record keeps when its run stopped on ``exc``: ``failed: <why>`` (500 characters at most).

    A Ctrl-C (KeyboardInterrupt) or a termination signal has no message of
    its own: the status says ``failed: interrupted``.
    """
    if isinstance(exc, (KeyboardInterrupt, SystemExit)):
        return "failed: interrupted"
    if is_disk_full(exc):
        return "failed: no space left on device"
    text = str(exc).strip() or type(exc).__name__
    return f"failed: {text}"[:500]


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
        f.attrs["created"] = _now()
        g = f.create_group("meta")
        for key, value in (meta or {}).items():
            g.attrs[key] = to_json(value, indent=None)
        s = f.create_group("static")
        for key, (arr, unit) in (static or {}).items():
            d = s.create_dataset(key, data=np.asarray(arr))
            d.attrs["units"] = unit
        ts = f.create_group("timeseries")
        self._ds = {}
        for name, unit in self.columns.items():
            d = ts.create_dataset(name, shape=(0,), maxshape=(None,), dtype="f8", chunks=(chunk,))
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
                d = ts.create_dataset(k, data=d0[:n], maxshape=(None,), dtype="f8", chunks=d0.chunks)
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

    Raises
    ------
    DamagedFileError
        The file is cut short, not HDF5, or its metadata or data cannot be
        read (a ``ValueError``: exit code 2 at the command line).
    ValueError
        If the file is not a vane_dem record or its major layout version is
        not the one this version reads.
    """
    path = check_hdf5_file(path)
    try:
        return _read_record(path)
    except (OSError, KeyError, TypeError) as exc:  # HDF5's own complaints about a damaged file
        raise DamagedFileError(path, f"cannot be read: {' '.join(str(exc).split())}") from None


def _read_record(path: Path) -> Record:
    with _swmr_reader(path) as f:
        if f.attrs.get("layout") != LAYOUT_NAME:
            raise ValueError(f"{path} is not a vane_dem record")
        version = str(f.attrs["layout_version"])
        if version.split(".")[0] != LAYOUT_VERSION.split(".")[0]:
            raise ValueError(f"{path}: layout version {version}, this vane_dem reads {LAYOUT_VERSION}")
        ts = f["timeseries"]
        size = path.stat().st_size
        for k in ts:
            _check_chunks(ts[k], path, size)
        series = {k: ts[k][()] for k in ts}
        n = min((len(v) for v in series.values()), default=0)
        series = {k: v[:n] for k, v in series.items()}
        units = {k: str(ts[k].attrs["units"]) for k in ts}
        meta = {k: json.loads(v) for k, v in f["meta"].attrs.items()}
        static = {k: f["static"][k][()] for k in f["static"]}
        status, finished = (_text(f[k][()]) if k in f else "" for k in ("status", "finished"))
        return Record(path, str(f.attrs["kind"]), version, status, meta, series, units, static,
                      created=str(f.attrs.get("created", "")), finished=finished)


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
    tmp = path.parent / f".{path.name}.{os.getpid()}.part"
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


# --------------------------------------------------------------------------
# one writer at a time


def lock_path(target: str | os.PathLike) -> Path:
    """The lock file of a writer of ``target``: ``DIR/.vane-dem.lock`` in a folder, ``<target>.lock`` beside a file."""
    target = Path(target)
    return target / ".vane-dem.lock" if target.is_dir() else target.parent / f"{target.name}.lock"


def _holder(fd: int) -> str:
    """Who holds a lock, as its file says (pid, host, since when, command)."""
    try:
        info = json.loads(os.pread(fd, 4096, 0).decode("utf-8", "replace") or "{}")
    except ValueError:
        info = {}
    if not isinstance(info, dict) or "pid" not in info:
        return "another process"
    return (f"pid {info['pid']} on {info.get('host', '?')} since {info.get('since', '?')}"
            + (f" ({info['command']})" if info.get("command") else ""))


@contextlib.contextmanager
def writer_lock(target: str | os.PathLike) -> Iterator[Path]:
    """Be the one writer of ``target`` (a record, a study folder) for the block, or refuse at once.

    An OS lock (``flock``) on :func:`lock_path`, held for the block; the
    file names the holder (pid, host, start, command) and is removed at the
    end.  The OS releases the lock of a process that dies, so a lock file
    left by a killed writer is taken over (said in one line on stderr).

    Raises
    ------
    LockedError
        Another process holds the lock (exit code 2); the message names it.
    """
    import fcntl
    import socket
    import sys

    lock = lock_path(target)
    lock.parent.mkdir(parents=True, exist_ok=True)
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666 & ~_umask())
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            who = _holder(fd)
            os.close(fd)
            raise LockedError(Path(target), who, lock) from None
        try:  # the previous holder may have removed the file between our open and our lock: lock the new one
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    stale = _holder(fd)
    if stale != "another process":
        sys.stderr.write(f"vane-dem: {lock}: taking over the lock left by {stale}, which is no longer running\n")
    info = {"pid": os.getpid(), "host": socket.gethostname(), "since": now(), "command": " ".join(sys.argv)[:500]}
    os.ftruncate(fd, 0)
    os.pwrite(fd, json.dumps(info).encode(), 0)
    try:
        yield lock
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(lock)  # before the lock goes: a process waiting on this file then sees it gone
        os.close(fd)


# --------------------------------------------------------------------------
# whole HDF5 trees (study files)


@dataclass(frozen=True)
class ExternalLink:
    """A node of a study tree that links to a group of another HDF5 file.

    ``file`` is relative to the folder of the file that holds the link (HDF5
    looks there after the working directory), so a study folder can be moved
    whole.
    """

    file: str
    path: str = "/"


def _write_node(g: "h5py.Group", node: Mapping[str, Any]) -> None:
    for key, value in node.items():
        if isinstance(value, ExternalLink):
            g[key] = h5py.ExternalLink(value.file, value.path)
            continue
        if key == "@attrs":
            for ak, av in value.items():
                if isinstance(av, (str, int, float, np.integer, np.floating)) and not isinstance(av, bool):
                    g.attrs[ak] = av
                else:
                    g.attrs[ak] = to_json(av, indent=None)
        elif isinstance(value, Mapping):
            _write_node(g.create_group(key), value)
        elif isinstance(value, tuple) and len(value) == 2 and isinstance(value[1], str):
            d = g.create_dataset(key, data=np.asarray(value[0]))
            d.attrs["units"] = value[1]
        elif isinstance(value, str):
            g.create_dataset(key, data=value, dtype=h5py.string_dtype("utf-8"))
        else:
            raise TypeError(f"{key}: a tree node must be a mapping, (array, units) or str, not {type(value).__name__}")


def write_tree(path: str | os.PathLike, tree: Mapping[str, Any], *, kind: str = "study") -> Path:
    """Write a nested mapping to an HDF5 file atomically (the study layout above).

    Parameters
    ----------
    path : path-like
    tree : mapping
        ``{"@attrs": {...}}`` sets attributes (non-scalars as JSON strings);
        a mapping value is a group; ``(array, units)`` a dataset with a
        ``units`` attribute; a ``str`` a string dataset; an
        :class:`ExternalLink` a link to another file's group.
    kind : str
        Root attribute ``kind``.
    """
    path = Path(path)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["layout"] = STUDY_LAYOUT_NAME
            f.attrs["layout_version"] = STUDY_LAYOUT_VERSION
            f.attrs["kind"] = kind
            f.attrs["units_system"] = "SI"
            f.attrs["created"] = _now()
            _write_node(f, tree)
    return path
