"""Grain trajectories: the LAMMPS dump the engine writes and how it is read back.

The dump
--------
The engine writes one LAMMPS *custom* dump of the grain group, positions in
metres (``units si``), every ``N`` steps::

    dump grains_traj grains custom N grains.dump id type x y z
    dump_modify grains_traj sort id format float %.10g

:func:`dump_command` returns exactly these two lines.  Requirements the
reader relies on:

* columns ``id type x y z`` (extra columns are allowed after them, and
  ignored unless asked for); wrapped ``x y z`` are fine because the walls are
  fixed (``boundary f f f``) and no grain crosses a periodic face;
* an orthogonal box (``ITEM: BOX BOUNDS ff ff ff`` with 3 lines of 2
  numbers); shrink-wrapped faces (``fm``, ``s``) are allowed: the lower
  corner is read from every frame's header;
* a constant number of grains (MDAnalysis cannot read a changing count);
* **no** ``dump_modify units yes`` or ``time yes``: they add header items,
  and MDAnalysis's reader assumes exactly 9 header lines per frame;
* ``format float %.10g`` (10 significant digits); the LAMMPS default ``%g``
  keeps only 6 digits, about 0.05 d on a 5 cm cell of 200 um grains;
* ``sort id`` keeps the file readable by eye and diffable; MDAnalysis sorts by
  id anyway.

Reading
-------
:func:`open_dump` opens the file with MDAnalysis (``format="LAMMPSDUMP"``,
``dt`` = the LAMMPS timestep in s, so that ``ts.time`` = step x dt in s).
MDAnalysis's dump reader (checked on 2.11 against a real LAMMPS dump):

* subtracts the box lower corner ``(xlo, ylo, zlo)`` of each frame from the
  positions, and exposes only the box *lengths* (``ts.dimensions``);
* parses every coordinate into **float32 before** that shift.

:func:`index_dump` reads every frame's header (step, box bounds) itself, and
:func:`positions_si` adds the lower corner back in float64.  Where float32
is too coarse (below), :func:`iter_positions64` reads the coordinates from
the dump's text in float64, frame by frame; the rearrangement analysis does
so whenever it reads a dump.

Resolution limit
----------------
The float32 parse of the absolute coordinate ``x`` and the float32 result of
``x - xlo`` each round to half a unit in the last place, so a recovered
coordinate is off by at most ``2**-24 * (|x| + |x - xlo|)`` (relative
resolution 6e-8; :func:`position_resolution`).  The shift cannot win this
back: the absolute value was already rounded.  Keep the LAMMPS origin inside
the cell (the vane axis at x = y = 0, the floor at z = 0).  On the
experiment's cell (R = 5 cm, H = 10 cm) this is at most 7.5e-9 m per
component, 4e-5 of a 200 um grain, and a strictly affine motion then reads
as D2min <= 12 n delta^2 (:func:`d2min_noise_bound`), 3e-7 d^2 for n = 20
neighbours: orders of magnitude below any rearrangement threshold.
"""

from __future__ import annotations

import collections
import itertools
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, require_int, require_positive

#: Columns the engine must dump, in this order.
DUMP_COLUMNS = ("id", "type", "x", "y", "z")

#: Unit roundoff of float32: the largest relative error of one rounding.
FLOAT32_UNIT_ROUNDOFF = 2.0**-24

_HEADER_LINES = 9


def dump_command(group: str = "grains", every: int = 1000, path: str | os.PathLike = "grains.dump",
                 dump_id: str = "grains_traj") -> str:
    """LAMMPS commands that write the grain trajectory this module reads.

    Parameters
    ----------
    group : str
        LAMMPS group of the grains (the vane's spheres must not be in it).
    every : int
        Dump interval, in timesteps.
    path : path-like
        Dump file.  No spaces (LAMMPS splits words on them) and no ``.gz`` /
        ``*`` / ``%`` (one plain file, one process writing it).
    dump_id : str
        LAMMPS ID of the dump.

    Returns
    -------
    str
        Two lines, ``dump ...`` and ``dump_modify ...``, to pass to
        ``lammps.commands_string`` or write into an input script.  Positions
        are in the input's length unit: metres with ``units si``.
    """
    every = require_int("dump.every", every, lo=1)  # timesteps
    path = str(path)
    if not path or any(c in path for c in " \t*%") or path.endswith(".gz"):
        raise InputError("dump.path", path, "one plain file name without spaces, '*', '%' or '.gz'")
    for field, word in (("dump.group", group), ("dump.id", dump_id)):
        if not word or any(c.isspace() for c in word):
            raise InputError(field, word, "a LAMMPS ID without spaces")
    return (f"dump {dump_id} {group} custom {every} {path} {' '.join(DUMP_COLUMNS)}\n"
            f"dump_modify {dump_id} sort id format float %.10g")


@dataclass(frozen=True)
class DumpIndex:
    """Per-frame header data of a LAMMPS dump.

    Attributes
    ----------
    path : Path
        The dump file.
    n_atoms : int
        Grains per frame.
    steps : ndarray of int64, shape (n_frames,)
        Timestep of each frame.
    box_lo, box_hi : ndarray of float64, shape (n_frames, 3)
        Box bounds of each frame, m.
    columns : tuple of str
        Per-atom columns of the first frame.
    """

    path: Path
    n_atoms: int
    steps: np.ndarray
    box_lo: np.ndarray
    box_hi: np.ndarray
    columns: tuple[str, ...]

    @property
    def n_frames(self) -> int:
        return len(self.steps)

    def interval(self, start: int = 0, stop: int | None = None) -> int:
        """The dump interval, in timesteps, over frames ``start:stop``.

        Raises
        ------
        InputError
            If the frames are not evenly spaced in steps (a lag in frames
            would then not be a fixed time).
        """
        gaps = np.diff(self.steps[start:stop])
        if gaps.size == 0:
            raise InputError("dump", str(self.path), "at least two frames to define an interval")
        if np.any(gaps != gaps[0]) or gaps[0] <= 0:
            raise InputError("dump", str(self.path), f"evenly spaced, increasing timesteps (gaps seen: {np.unique(gaps)[:5]})")
        return int(gaps[0])


def index_dump(path: str | os.PathLike) -> DumpIndex:
    """Read the header of every frame of a LAMMPS custom dump.

    Streams the file once; only the headers are kept (about 60 bytes a frame).

    Raises
    ------
    InputError
        If a frame's header is not the 9-line layout MDAnalysis expects
        (``ITEM: TIMESTEP``, ``NUMBER OF ATOMS``, an orthogonal ``BOX BOUNDS``,
        ``ATOMS`` with ``id x y z``), the atom count changes, or the last
        frame is cut short.
    """
    path = Path(path)
    steps, lo, hi = [], [], []
    n_atoms = columns = None
    with path.open("r", encoding="ascii") as f:
        while True:
            head = list(itertools.islice(f, _HEADER_LINES))
            if not head:
                break
            frame = len(steps)
            where = f"{path} frame {frame}"
            if len(head) < _HEADER_LINES:
                raise InputError("dump", where, "a complete 9-line frame header (file cut short?)")
            items = [head[0], head[2], head[4], head[8]]
            expected = ["ITEM: TIMESTEP", "ITEM: NUMBER OF ATOMS", "ITEM: BOX BOUNDS", "ITEM: ATOMS"]
            for line, item in zip(items, expected):
                if not line.startswith(item):
                    raise InputError("dump", where, f"header line {item!r}, found {line.strip()!r} "
                                     "(no 'dump_modify units/time yes': MDAnalysis needs 9 header lines)")
            bounds = [np.array(head[k].split(), dtype=np.float64) for k in (5, 6, 7)]
            if any(b.size != 2 for b in bounds):
                raise InputError("dump", where, "an orthogonal box (2 numbers per BOX BOUNDS line)")
            n = int(head[3])
            cols = tuple(head[8].split()[2:])
            if n_atoms is None:
                n_atoms, columns = n, cols
                if not {"id", "x", "y", "z"} <= set(cols):
                    raise InputError("dump", where, f"columns id x y z, found {' '.join(cols)}")
            elif n != n_atoms or cols != columns:
                raise InputError("dump", where, f"{n_atoms} atoms and columns {columns} in every frame")
            # consume the atom lines without keeping them; enumerate counts them in C
            last = collections.deque(enumerate(itertools.islice(f, n), 1), maxlen=1)
            if n and (not last or last[0][0] != n):
                raise InputError("dump", where, f"{n} atom lines (file cut short)")
            steps.append(int(head[1]))
            lo.append([b[0] for b in bounds])
            hi.append([b[1] for b in bounds])
    if not steps:
        raise InputError("dump", str(path), "at least one frame")
    return DumpIndex(path, int(n_atoms), np.asarray(steps, dtype=np.int64),
                     np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64), columns)


def open_dump(path: str | os.PathLike, timestep: float, **kwargs):
    """Open a LAMMPS dump with MDAnalysis.

    Parameters
    ----------
    path : path-like
        Dump written by the commands of :func:`dump_command`.
    timestep : float
        LAMMPS timestep, s.  MDAnalysis's dump reader sets ``ts.time`` to
        step x ``dt``, so with ``dt = timestep`` times are in seconds.
    **kwargs
        Passed to :class:`MDAnalysis.Universe` (``additional_columns=[...]``).

    Returns
    -------
    MDAnalysis.Universe
        Positions shifted by the box lower corner and in float32; use
        :func:`positions_si` to get metres in the LAMMPS frame.
    """
    import warnings

    import MDAnalysis as mda

    dt = require_positive("timestep", timestep)
    with warnings.catch_warnings():
        # a dump carries no masses; D2min does not need them
        warnings.filterwarnings("ignore", message=".*[Mm]asses.*")
        return mda.Universe(str(path), topology_format="LAMMPSDUMP", format="LAMMPSDUMP", dt=dt, **kwargs)


def positions_si(positions: np.ndarray, box_lo: np.ndarray) -> np.ndarray:
    """Positions in the LAMMPS frame, m, float64.

    Parameters
    ----------
    positions : ndarray, shape (n, 3)
        ``ts.positions`` from MDAnalysis's dump reader (float32, relative to
        the box lower corner).
    box_lo : ndarray, shape (3,)
        That frame's box lower corner, m (``DumpIndex.box_lo[frame]``).
    """
    return np.asarray(positions, dtype=np.float64) + np.asarray(box_lo, dtype=np.float64)


def position_resolution(box_lo: np.ndarray, box_hi: np.ndarray) -> np.ndarray:
    """Largest error of a recovered coordinate, per axis, m.

    Half a float32 ulp of the largest absolute coordinate plus half an ulp of
    the largest shifted coordinate (the box length); see the module notes.
    The 10-digit text format adds at most 5e-10 relative, below either.
    """
    lo = np.asarray(box_lo, dtype=np.float64)
    hi = np.asarray(box_hi, dtype=np.float64)
    absolute = np.maximum(np.abs(lo), np.abs(hi)).astype(np.float32)
    shifted = (hi - lo).astype(np.float32)
    return 0.5 * (np.spacing(absolute) + np.spacing(shifted)).astype(np.float64) + 5e-10 * np.abs(absolute)


def d2min_noise_bound(resolution: float | np.ndarray, n_neighbours: int | np.ndarray) -> np.ndarray:
    """Largest D2min a strictly affine motion can show from position errors, m^2.

    The fit minimises the residual, so it is at most the residual of the true
    affine map: each neighbour vector difference of two frames is off by at
    most 2 delta per component, hence D2min <= n * 3 (2 delta)^2.

    Parameters
    ----------
    resolution : float or ndarray
        Largest per-component position error delta, m (the max over axes of
        :func:`position_resolution`).
    n_neighbours : int or ndarray
        Neighbours in the fit.
    """
    return 12.0 * np.asarray(n_neighbours, dtype=float) * np.max(resolution) ** 2


# --------------------------------------------------------------------------
# the dump's own digits, for displacements below float32's resolution

#: Largest relative error of a coordinate printed with ``%.10g`` (half a unit in the 10th digit of 1.0...).
TEXT_RELATIVE_RESOLUTION = 5e-10


def text_resolution(box_lo: np.ndarray, box_hi: np.ndarray) -> float:
    """Largest error of a coordinate read from the dump's text in float64, m (the 10-digit format alone)."""
    return TEXT_RELATIVE_RESOLUTION * float(np.max(np.abs(np.concatenate([np.ravel(box_lo), np.ravel(box_hi)]))))


def iter_positions64(index: DumpIndex):
    """Each frame's positions in float64, m, straight from the dump's text, sorted by atom id, one frame at a time.

    Written by hand because MDAnalysis's dump reader parses coordinates into
    float32 (module notes): 1.2e-10 m on a 1 mm cell, more than a nearly
    arrested packing moves in a modulation period; the 10-digit text keeps
    5e-13 m (:func:`text_resolution`).  Streams the file: one frame in memory.

    Parameters
    ----------
    index : DumpIndex
        :func:`index_dump` of the file (it has checked the layout).

    Yields
    ------
    ids : ndarray of int64, shape (n_atoms,)
        The same array for every frame.
    positions : ndarray of float64, shape (n_atoms, 3)

    Raises
    ------
    InputError
        If a frame's atom ids differ from the first frame's.
    """
    cols = index.columns
    use = [cols.index(c) for c in ("id", "x", "y", "z")]
    block = _HEADER_LINES + index.n_atoms
    ids = None
    with Path(index.path).open("r", encoding="ascii") as f:
        for k in range(index.n_frames):
            lines = list(itertools.islice(f, block))[_HEADER_LINES:]
            a = np.loadtxt(lines, usecols=use, ndmin=2)
            order = np.argsort(a[:, 0], kind="stable")
            if ids is None:
                ids = a[order, 0].astype(np.int64)
            elif not np.array_equal(ids, a[order, 0]):
                raise InputError("dump", f"{index.path} frame {k}", "the same atom ids in every frame")
            yield ids, a[order, 1:]


def read_positions64(index: DumpIndex):
    """Every frame's positions at once, float64, m (:func:`iter_positions64`): for the small cells that need it.

    Returns
    -------
    ids : ndarray of int64, shape (n_atoms,)
    positions : ndarray of float64, shape (n_frames, n_atoms, 3)
        24 bytes per grain and frame.
    """
    pos = np.empty((index.n_frames, index.n_atoms, 3))
    ids = np.empty(0, dtype=np.int64)
    for k, (ids, x) in enumerate(iter_positions64(index)):
        pos[k] = x
    return ids, pos
