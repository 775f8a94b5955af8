"""Microscopic fluidity: rate of local rearrangements from grain trajectories.

In the creep experiments behind the letter the fluidity f(t) was identified
with the rate of local plastic rearrangements ("hot spots", Amon et al.,
PRL 2012).  This module measures that rate in the emulator's packing and
compares it with the fluidity fitted to the same run.

The pieces: :mod:`~vane_dem.measure.d2min` (the non-affine displacement
D2min of each grain, Falk and Langer), this module (the sheared
:class:`Shell` and the streamed :class:`Rearrangements` analysis),
:mod:`~vane_dem.measure.event_maps` (drawing the event maps) and
:mod:`~vane_dem.measure.fluidity_correlation` (the rate against the fitted
fluidity).  :func:`plot_event_maps` and :func:`correlate_with_fluidity` are
importable from here too: the study reaches the whole rearrangement
measurement through this module.

Events and their rate
---------------------
A rearrangement *event* is a grain whose D2min over the window
(t - tau, t] exceeds ``threshold * d^2``, the grain being inside the sheared
shell (default the annulus R0 < r < R between two heights) at the start of
the window.  The event-rate density is::

    rate(t) = N_events(t - tau, t) / (V_shell * tau),     events m^-3 s^-1,

with V_shell = pi (r_out^2 - r_in^2)(z_hi - z_lo) in m^3.  A grain is an event
at most once per window; windows taken every frame overlap when the lag is
more than one frame, so successive rates are correlated (see
:func:`correlate_with_fluidity`).  Events are counted grain by grain, not as
clusters.

Where the threshold comes from
------------------------------
A fixed threshold (Amon et al.'s 0.05 d^2, in cells hundreds of grains
across) finds nothing in a cell a few grains wide, whose quiet grains sit
decades lower.  :func:`reference_threshold` takes it from a reference run
instead -- the same packing held at the same load without modulation --
as the D2min its grains exceed in a share p of their windows
(:func:`~vane_dem.measure.d2min.tail_threshold`); the analysis of that
reference with ``keep_values=True`` provides the values.

Memory
------
Frames are streamed: with a ``dump_index`` the positions are read in float64
from the dump's own text, frame by frame, alongside MDAnalysis's reader
(whose float32 parse is coarser than a nearly arrested packing's motion in
a modulation period; :mod:`~vane_dem.measure.trajectory`).
:class:`Rearrangements` keeps a ring buffer of the last ``lag / step + 1``
analysed frames (float64 positions, 24 bytes per grain each) and per-frame
scalars and map rows; nothing grows with grains x frames unless
``keep_values`` asks for every window's D2min values (8 bytes per grain in
the shell and window).
"""

from __future__ import annotations

import collections
import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from MDAnalysis.analysis.base import AnalysisBase

from ..errors import InputError, require_finite, require_int, require_positive
from .d2min import d2min, tail_threshold
from .event_maps import plot_event_maps
from .fluidity_correlation import FluidityCorrelation, correlate_with_fluidity
from .trajectory import DumpIndex, d2min_noise_bound, index_dump, iter_positions64, open_dump, text_resolution

__all__ = ["FluidityCorrelation", "Rearrangements", "Shell", "correlate_with_fluidity", "plot_event_maps",
           "reference_threshold"]


# --------------------------------------------------------------------------
# geometry


@dataclass(frozen=True)
class Shell:
    """A cylindrical shell r_in < r < r_out, z_lo < z < z_hi about a vertical axis.

    Parameters
    ----------
    r_in, r_out : float
        Inner and outer radii, m (the sheared annulus is r_in = R0, r_out = R).
    z_lo, z_hi : float
        Heights of its bottom and top, m.
    axis : tuple of float
        (x, y) of the axis, m; the cell's axis is at the origin.
    """

    r_in: float
    r_out: float
    z_lo: float
    z_hi: float
    axis: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self):
        require_positive("shell.r_in", self.r_in, allow_zero=True)
        if not require_finite("shell.r_out", self.r_out) > self.r_in:
            raise InputError("shell.r_out", self.r_out, f"finite and > r_in = {self.r_in}")
        if not require_finite("shell.z_hi", self.z_hi) > require_finite("shell.z_lo", self.z_lo):
            raise InputError("shell.z_hi", self.z_hi, f"finite and > z_lo = {self.z_lo}")

    @property
    def volume(self) -> float:
        """Volume of the shell, m^3."""
        return math.pi * (self.r_out**2 - self.r_in**2) * (self.z_hi - self.z_lo)

    def radius(self, positions: np.ndarray) -> np.ndarray:
        """Distance of each position from the axis, m."""
        p = np.asarray(positions, dtype=np.float64)
        return np.hypot(p[:, 0] - self.axis[0], p[:, 1] - self.axis[1])

    def contains(self, positions: np.ndarray) -> np.ndarray:
        """Boolean mask of the positions (n, 3), m, strictly inside the shell."""
        r = self.radius(positions)
        z = np.asarray(positions, dtype=np.float64)[:, 2]
        return (r > self.r_in) & (r < self.r_out) & (z > self.z_lo) & (z < self.z_hi)


# --------------------------------------------------------------------------
# the analysis


class Rearrangements(AnalysisBase):
    """Rearrangement events and their rate, streamed over a trajectory.

    Parameters
    ----------
    atomgroup : MDAnalysis.AtomGroup
        The grains (all of them: neighbours are taken within this group).
    diameter : float
        Mean grain diameter d, m.  Sets the units of ``cutoff`` and
        ``threshold``.
    shell : Shell
        Region whose events are counted and whose volume normalises the
        rate (the sheared annulus R0 < r < R).
    lag : int, optional
        Window tau in trajectory frames.  Give ``lag`` or ``lag_time``.
    lag_time : float, optional
        Window tau in s; must be a whole number of dump intervals.
    cutoff : float
        Neighbour distance, in units of d (1.5 reaches the first shell of a
        dense packing, 12-18 neighbours).
    threshold : float
        Event threshold on D2min, in units of d^2.
    dump_index : DumpIndex, optional
        Headers of the dump the universe reads (:func:`~vane_dem.measure.trajectory.index_dump`):
        positions are then read in float64 from the dump's text, in the
        LAMMPS frame (m), and times are step x ``timestep``.  Without it
        positions are taken as they are and times from ``ts.time``
        (in-memory test trajectories).
    timestep : float, optional
        LAMMPS timestep, s; required with ``dump_index``.
    r_bins, z_bins : int
        Bins of the event maps across the shell.
    min_neighbours, per_neighbour
        As in :func:`d2min`.
    keep_values : bool
        Keep every window's D2min values of the shell's grains (for
        :func:`reference_threshold`).
    verbose : bool
        Progress bar.

    Notes
    -----
    Results (on ``self.results`` after :meth:`run`); per analysed frame, NaN
    for the first frames that have no reference yet:

    ``times`` (s), end of each window; ``window`` tau (s);
    ``n_events``; ``n_grains`` grains in the shell with a defined D2min;
    ``rate`` (events m^-3 s^-1); ``fraction`` = n_events / n_grains;
    ``d2min_mean`` (m^2) over the shell; ``map_rt`` (frames, r_bins) and
    ``map_zt`` (frames, z_bins), rate density per bin (events m^-3 s^-1);
    ``map_rz`` (r_bins, z_bins), its average over valid frames; ``r_edges``,
    ``z_edges`` (m); ``d2min_hist`` counts of D2min / d^2 over the shell on
    ``d2min_hist_edges`` (log bins, all windows); ``last_d2min`` (m^2, per
    grain, last window); ``shell_volume`` (m^3); ``threshold_m2`` (m^2);
    ``max_buffered`` (frames held at once); ``noise_floor_m2``, the largest
    D2min that the positions' rounding alone can give (0 without a
    ``dump_index``); with ``keep_values``, ``d2min_values``: per frame the
    shell's D2min values, m^2 (empty before the first window).
    """

    def __init__(self, atomgroup, *, diameter: float, shell: Shell, lag: int | None = None,
                 lag_time: float | None = None, cutoff: float = 1.5, threshold: float = 0.05,
                 dump_index: DumpIndex | None = None, timestep: float | None = None,
                 r_bins: int = 12, z_bins: int = 12, min_neighbours: int = 6,
                 per_neighbour: bool = False, keep_values: bool = False, verbose: bool = False):
        super().__init__(atomgroup.universe.trajectory, verbose=verbose)
        self.atomgroup = atomgroup
        self.diameter = require_positive("diameter", diameter)
        self.cutoff = require_positive("cutoff", cutoff) * self.diameter
        self.threshold = require_positive("threshold", threshold)
        if not isinstance(shell, Shell):
            raise InputError("shell", shell, "a vane_dem.measure.rearrangements.Shell")
        self.shell = shell
        if (lag is None) == (lag_time is None):
            raise InputError("lag", (lag, lag_time), "exactly one of lag (frames) and lag_time (s)")
        self.lag = None if lag is None else require_int("lag", lag, lo=1)  # frames
        self.lag_time = None if lag_time is None else require_positive("lag_time", lag_time)
        self.dump_index = dump_index
        if dump_index is not None:
            if dump_index.n_atoms != atomgroup.universe.atoms.n_atoms or dump_index.n_frames != len(self._trajectory):
                raise InputError("dump_index", str(dump_index.path), "the headers of the dump this universe reads")
            self.timestep = require_positive("timestep", timestep)
        else:
            from MDAnalysis.coordinates.LAMMPS import DumpReader

            if isinstance(self._trajectory, DumpReader):
                # its positions are shifted to the box corner and its dt is per MD step, not per frame
                raise InputError("dump_index", None, "the dump's headers (index_dump) when reading a LAMMPS dump")
            self.timestep = None
        self.r_edges = np.linspace(shell.r_in, shell.r_out, require_int("r_bins", r_bins, lo=1) + 1)
        self.z_edges = np.linspace(shell.z_lo, shell.z_hi, require_int("z_bins", z_bins, lo=1) + 1)
        self.min_neighbours = require_int("min_neighbours", min_neighbours, lo=1)
        self.per_neighbour = bool(per_neighbour)
        self.keep_values = bool(keep_values)

    @classmethod
    def from_dump(cls, path, *, timestep: float, selection: str = "all", **kwargs) -> "Rearrangements":
        """Open a dump (:func:`~vane_dem.measure.trajectory.open_dump`), index its headers and build the analysis.

        Parameters
        ----------
        path : path-like
            LAMMPS dump written with :func:`~vane_dem.measure.trajectory.dump_command`.
        timestep : float
            LAMMPS timestep, s.
        selection : str
            MDAnalysis selection of the grains (``"type 1"``).
        **kwargs
            The other parameters of :class:`Rearrangements`.
        """
        u = open_dump(path, timestep)
        return cls(u.select_atoms(selection), dump_index=index_dump(path), timestep=timestep, **kwargs)

    # ---- helpers

    def _frame_time(self, frame: int) -> float:
        if self.dump_index is not None:
            return float(self.dump_index.steps[frame]) * self.timestep
        return float(self._ts.time)

    def _positions(self) -> np.ndarray:
        if self.dump_index is None:
            return np.asarray(self.atomgroup.positions, dtype=np.float64)
        # frames come in increasing order: advance the text reader to the trajectory's frame
        frame = self._ts.frame
        while self._text_frame < frame:
            self._text_ids, self._text_pos = next(self._text)
            self._text_frame += 1
        ids = self._text_ids
        if self._rows is None:
            self._rows = np.searchsorted(ids, self.atomgroup.ids)
            if not np.array_equal(ids[np.minimum(self._rows, len(ids) - 1)], self.atomgroup.ids):
                raise InputError("dump_index", str(self.dump_index.path), "the dump whose atoms the universe holds")
        return self._text_pos[self._rows]

    def _frame_interval(self) -> float:
        """Time between successive trajectory frames, s."""
        if self.dump_index is not None:
            return self.dump_index.interval(self.start, self.stop) * self.timestep
        dt = float(self._trajectory.dt)
        if not dt > 0:
            raise InputError("trajectory.dt", dt, "a positive time between frames")
        return dt

    # ---- AnalysisBase protocol

    def _prepare(self):
        if self.step is None:
            raise InputError("frames", "explicit frame list", "start/stop/step (the lag needs evenly spaced frames)")
        frame_dt = self._frame_interval()
        if self.lag is None:
            lag = round(self.lag_time / frame_dt)
            if lag < 1 or abs(lag * frame_dt - self.lag_time) > 1e-6 * self.lag_time:
                raise InputError("lag_time", self.lag_time, f"a whole number of frame intervals of {frame_dt:g} s")
            self.lag = lag
        if self.lag % self.step:
            raise InputError("lag", self.lag, f"a multiple of the frame step {self.step}")
        self.window = self.lag * frame_dt
        self._buffer: collections.deque = collections.deque(maxlen=self.lag // self.step + 1)
        self._max_buffered = 0
        self._threshold_m2 = self.threshold * self.diameter**2
        nf, nr, nz = self.n_frames, len(self.r_edges) - 1, len(self.z_edges) - 1
        self._time = np.full(nf, np.nan)
        self._n_events = np.full(nf, np.nan)
        self._n_grains = np.full(nf, np.nan)
        self._d2_mean = np.full(nf, np.nan)
        self._counts_rt = np.full((nf, nr), np.nan)
        self._counts_zt = np.full((nf, nz), np.nan)
        self._counts_rz = np.zeros((nr, nz))
        self._hist_edges = np.logspace(-8, 2, 101)
        self._hist = np.zeros(len(self._hist_edges) - 1)
        self._last_d2 = np.full(self.atomgroup.n_atoms, np.nan)
        self._values: list[np.ndarray] = []
        self._max_count = 0
        if self.dump_index is not None:
            self._text, self._text_frame, self._rows = iter_positions64(self.dump_index), -1, None

    def _single_frame(self):
        k = self._frame_index
        frame = self._ts.frame
        if self.dump_index is not None and "step" in self._ts.data and self._ts.data["step"] != self.dump_index.steps[frame]:
            raise InputError("dump_index", str(self.dump_index.path), "the headers of the dump being read")
        self._time[k] = self._frame_time(frame)
        self._buffer.append((frame, self._positions()))
        self._max_buffered = max(self._max_buffered, len(self._buffer))
        if len(self._buffer) < self._buffer.maxlen:
            if self.keep_values:
                self._values.append(np.empty(0))
            return
        ref_frame, ref = self._buffer[0]
        if ref_frame != frame - self.lag:  # only possible if the reader skipped frames
            raise RuntimeError(f"reference frame {ref_frame} is not frame {frame} - lag {self.lag}")
        cur = self._buffer[-1][1]
        d2, count = d2min(ref, cur, self.cutoff, min_neighbours=self.min_neighbours, per_neighbour=self.per_neighbour)
        self._last_d2 = d2
        inside = self.shell.contains(ref) & np.isfinite(d2)
        if inside.any():
            self._max_count = max(self._max_count, int(count[inside].max()))
        if self.keep_values:
            self._values.append(d2[inside])
        event = inside & (d2 > self._threshold_m2)
        self._n_grains[k] = np.count_nonzero(inside)
        self._n_events[k] = np.count_nonzero(event)
        self._d2_mean[k] = d2[inside].mean() if inside.any() else np.nan
        # events are placed where the grain was at the start of the window
        h, _, _ = np.histogram2d(self.shell.radius(ref[event]), ref[event, 2], bins=(self.r_edges, self.z_edges))
        self._counts_rz += h
        self._counts_rt[k] = h.sum(axis=1)
        self._counts_zt[k] = h.sum(axis=0)
        self._hist += np.histogram(d2[inside] / self.diameter**2, bins=self._hist_edges)[0]

    def _conclude(self):
        s, tau = self.shell, self.window
        valid = np.isfinite(self._n_events)
        r_vol = math.pi * np.diff(self.r_edges**2) * (s.z_hi - s.z_lo)
        z_vol = math.pi * (s.r_out**2 - s.r_in**2) * np.diff(self.z_edges)
        rz_vol = math.pi * np.diff(self.r_edges**2)[:, None] * np.diff(self.z_edges)[None, :]
        res = self.results
        res.times = self._time
        res.window = tau
        res.lag = self.lag
        res.n_events = self._n_events
        res.n_grains = self._n_grains
        res.rate = self._n_events / (s.volume * tau)
        with np.errstate(invalid="ignore", divide="ignore"):
            res.fraction = self._n_events / self._n_grains
        res.d2min_mean = self._d2_mean
        res.map_rt = self._counts_rt / (r_vol[None, :] * tau)
        res.map_zt = self._counts_zt / (z_vol[None, :] * tau)
        res.map_rz = self._counts_rz / (rz_vol * tau * max(int(valid.sum()), 1))
        res.r_edges = self.r_edges
        res.z_edges = self.z_edges
        res.d2min_hist = self._hist
        res.d2min_hist_edges = self._hist_edges
        res.last_d2min = self._last_d2
        res.shell_volume = s.volume
        res.threshold_m2 = self._threshold_m2
        res.max_buffered = self._max_buffered
        res.noise_floor_m2 = 0.0
        if self.dump_index is not None:
            lo, hi = self.dump_index.box_lo, self.dump_index.box_hi
            n = 1 if self.per_neighbour else self._max_count
            res.noise_floor_m2 = float(d2min_noise_bound(text_resolution(lo, hi), n))
            self._text.close()
            del self._text
        if self.keep_values:
            res.d2min_values = self._values
        del self._buffer  # the frames are not results

    def summary(self) -> dict[str, Any]:
        """JSON-able summary of the settings and the time-averaged rate (for :func:`vane_dem.storage.write_json`)."""
        res = self.results
        ok = np.isfinite(res.rate)
        mean_rate = float(np.mean(res.rate[ok])) if ok.any() else None
        return {
            "diameter_m": self.diameter, "cutoff_m": self.cutoff, "threshold_d2": self.threshold,
            "threshold_m2": res.threshold_m2, "per_neighbour": self.per_neighbour,
            "lag_frames": res.lag, "window_s": res.window, "shell": asdict(self.shell),
            "shell_volume_m3": res.shell_volume, "n_windows": int(ok.sum()),
            "events_total": float(np.nansum(res.n_events)), "mean_rate_per_m3_s": mean_rate,
        }


def reference_threshold(results, *, diameter: float, t_from: float = -math.inf, p: float = 1e-3) -> dict[str, Any]:
    """An event threshold from a reference run: the D2min its shell's grains exceed in a share ``p`` of their windows.

    Parameters
    ----------
    results
        :attr:`Rearrangements.results` of the reference run (the same packing
        held at the same load, unmodulated), analysed with ``keep_values=True``.
    diameter : float
        Mean grain diameter d, m.
    t_from : float
        Only windows that start at or after this time are pooled, s: the
        load's transient before it is not the background.
    p : float
        Share of the reference's values above the threshold, 0 < p < 1.

    Returns
    -------
    dict
        :func:`~vane_dem.measure.d2min.tail_threshold`'s entries, with
        ``threshold`` and ``median`` in d^2 (``threshold_m2`` in m^2),
        ``floor_d2`` (the rounding floor), ``t_from`` (s) and ``n_windows``.

    Raises
    ------
    InputError
        Without kept values, or with fewer than 5 / p of them after ``t_from``.
    """
    values = getattr(results, "d2min_values", None)
    if values is None:
        raise InputError("results", "no d2min_values", "the analysis of a reference run with keep_values=True")
    d2 = require_positive("diameter", diameter) ** 2
    starts = np.asarray(results.times) - results.window
    pooled = [v for t0, v in zip(starts, values) if v.size and t0 >= t_from - 1e-12 * abs(results.window)]
    thr = tail_threshold(np.concatenate(pooled) if pooled else np.empty(0), p=p, floor=results.noise_floor_m2)
    return thr | {"threshold": thr["threshold"] / d2, "threshold_m2": thr["threshold"], "median": thr["median"] / d2,
                  "floor_d2": results.noise_floor_m2 / d2, "t_from": float(t_from), "n_windows": len(pooled)}
