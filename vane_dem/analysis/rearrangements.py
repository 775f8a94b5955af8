"""Microscopic fluidity: rate of local rearrangements from grain trajectories.

In the creep experiments behind the letter the fluidity f(t) was identified
with the rate of local plastic rearrangements ("hot spots", Amon et al.,
PRL 2012).  This module measures that rate in the emulator's packing and
compares it with the fluidity fitted to the same run.

Non-affine displacement
-----------------------
For grain i, reference frame t - tau and current frame t, with neighbours j
within ``cutoff`` of i *in the reference frame*, relative vectors
d0_ij = x_j(t - tau) - x_i(t - tau) and d1_ij = x_j(t) - x_i(t), Falk and
Langer's (PRE 57, 7192, 1998) non-affine displacement is::

    D2min_i = min_J  sum_j |d1_ij - J d0_ij|^2,    J = X Y^-1,
    X = sum_j d1_ij d0_ij^T,   Y = sum_j d0_ij d0_ij^T.

It is in m^2 and, being a *sum* over neighbours, grows with the cutoff;
``per_neighbour=True`` divides by the neighbour count (mean squared
non-affine displacement, less biased at walls and the free surface, where
grains have fewer neighbours).  Thresholds are given in units of d^2.
The cell has fixed walls, so no minimum-image convention is applied.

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

Memory
------
Frames are streamed by MDAnalysis; :class:`Rearrangements` keeps a ring
buffer of the last ``lag / step + 1`` analysed frames (float64 positions,
24 bytes per grain each) and per-frame scalars and map rows; nothing grows
with grains x frames.
"""

from __future__ import annotations

import collections
import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from MDAnalysis.analysis.base import AnalysisBase
from scipy import stats
from scipy.integrate import cumulative_trapezoid
from scipy.spatial import cKDTree

from ..errors import InputError, require_finite, require_positive
from .trajectory import DumpIndex, index_dump, open_dump, positions_si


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
# D2min


def neighbour_pairs(positions: np.ndarray, cutoff: float) -> tuple[np.ndarray, np.ndarray]:
    """Directed neighbour pairs (i, j), i != j, closer than ``cutoff``.

    Parameters
    ----------
    positions : ndarray, shape (n, 3)
        Positions, m.
    cutoff : float
        Neighbour distance, m.

    Returns
    -------
    i, j : ndarray of intp
        Every unordered pair appears twice, as (i, j) and (j, i).
    """
    pairs = cKDTree(positions).query_pairs(cutoff, output_type="ndarray")
    return np.concatenate([pairs[:, 0], pairs[:, 1]]), np.concatenate([pairs[:, 1], pairs[:, 0]])


def _per_grain_sum(i: np.ndarray, weights: np.ndarray, n: int) -> np.ndarray:
    return np.bincount(i, weights=weights, minlength=n)


def d2min(reference: np.ndarray, current: np.ndarray, cutoff: float | None = None, *,
          pairs: tuple[np.ndarray, np.ndarray] | None = None, min_neighbours: int = 6,
          max_condition: float = 1e6, per_neighbour: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Falk–Langer non-affine displacement of every grain between two frames.

    Parameters
    ----------
    reference, current : ndarray, shape (n, 3)
        Positions at the start and end of the window, m (float64 advised).
    cutoff : float, optional
        Neighbour distance in the reference frame, m.  Needed unless
        ``pairs`` is given.
    pairs : (ndarray, ndarray), optional
        Directed neighbour pairs from :func:`neighbour_pairs`.
    min_neighbours : int
        Grains with fewer neighbours get NaN: with 3 the fit is exact and
        D2min is trivially 0.
    max_condition : float
        Grains whose neighbour matrix Y has a condition number above this
        (neighbours nearly coplanar) get NaN.
    per_neighbour : bool
        Divide by the neighbour count (m^2 per neighbour).

    Returns
    -------
    d2 : ndarray of float64, shape (n,)
        D2min, m^2 (NaN where undefined).
    n_neighbours : ndarray of int, shape (n,)
        Neighbours of each grain in the reference frame.
    """
    x0 = np.asarray(reference, dtype=np.float64)
    x1 = np.asarray(current, dtype=np.float64)
    if x0.shape != x1.shape or x0.ndim != 2 or x0.shape[1] != 3:
        raise InputError("positions", f"{x0.shape} and {x1.shape}", "two arrays of the same shape (n, 3)")
    n = len(x0)
    if pairs is None:
        if cutoff is None:
            raise InputError("cutoff", cutoff, "a neighbour distance in m, or explicit pairs")
        pairs = neighbour_pairs(x0, require_positive("cutoff", cutoff))
    i, j = pairs
    d0 = x0[j] - x0[i]
    d1 = x1[j] - x1[i]
    count = np.bincount(i, minlength=n)

    # 3x3 sums per grain with bincount: vectorised, no Python loop over grains
    X = np.empty((n, 3, 3))
    Y = np.empty((n, 3, 3))
    for a in range(3):
        for b in range(3):
            X[:, a, b] = _per_grain_sum(i, d1[:, a] * d0[:, b], n)
            Y[:, a, b] = _per_grain_sum(i, d0[:, a] * d0[:, b], n) if b >= a else Y[:, b, a]

    ok = count >= min_neighbours
    eig = np.linalg.eigvalsh(Y[ok])
    good = eig[:, 0] > eig[:, 2] / max_condition
    ok[np.flatnonzero(ok)[~good]] = False

    J = np.full((n, 3, 3), np.nan)
    # Y is symmetric, so J^T = Y^-1 X^T
    J[ok] = np.swapaxes(np.linalg.solve(Y[ok], np.swapaxes(X[ok], 1, 2)), 1, 2)
    # explicit residuals rather than sum|d1|^2 - tr(J X^T): no cancellation, never negative
    resid = d1 - np.einsum("pab,pb->pa", J[i], d0)
    d2 = _per_grain_sum(i, np.einsum("pa,pa->p", resid, resid), n)
    d2[~ok] = np.nan
    if per_neighbour:
        d2[ok] /= count[ok]
    return d2, count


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
        Headers of the dump the universe reads (:func:`~vane_dem.analysis.trajectory.index_dump`):
        positions are then shifted back by each frame's box lower corner and
        times are step x ``timestep``.  Without it positions are taken as
        they are and times from ``ts.time`` (in-memory test trajectories).
    timestep : float, optional
        LAMMPS timestep, s; required with ``dump_index``.
    r_bins, z_bins : int
        Bins of the event maps across the shell.
    min_neighbours, per_neighbour
        As in :func:`d2min`.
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
    ``max_buffered`` (frames held at once).
    """

    def __init__(self, atomgroup, *, diameter: float, shell: Shell, lag: int | None = None,
                 lag_time: float | None = None, cutoff: float = 1.5, threshold: float = 0.05,
                 dump_index: DumpIndex | None = None, timestep: float | None = None,
                 r_bins: int = 12, z_bins: int = 12, min_neighbours: int = 6,
                 per_neighbour: bool = False, verbose: bool = False):
        super().__init__(atomgroup.universe.trajectory, verbose=verbose)
        self.atomgroup = atomgroup
        self.diameter = require_positive("diameter", diameter)
        self.cutoff = require_positive("cutoff", cutoff) * self.diameter
        self.threshold = require_positive("threshold", threshold)
        if not isinstance(shell, Shell):
            raise InputError("shell", shell, "a vane_dem.analysis.rearrangements.Shell")
        self.shell = shell
        if (lag is None) == (lag_time is None):
            raise InputError("lag", (lag, lag_time), "exactly one of lag (frames) and lag_time (s)")
        if lag is not None and (isinstance(lag, bool) or not isinstance(lag, (int, np.integer)) or lag < 1):
            raise InputError("lag", lag, "a whole number of frames >= 1")
        self.lag = None if lag is None else int(lag)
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
        for name, value in (("r_bins", r_bins), ("z_bins", z_bins), ("min_neighbours", min_neighbours)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise InputError(name, value, "a whole number >= 1")
        self.r_edges = np.linspace(shell.r_in, shell.r_out, int(r_bins) + 1)
        self.z_edges = np.linspace(shell.z_lo, shell.z_hi, int(z_bins) + 1)
        self.min_neighbours = int(min_neighbours)
        self.per_neighbour = bool(per_neighbour)

    @classmethod
    def from_dump(cls, path, *, timestep: float, selection: str = "all", **kwargs) -> "Rearrangements":
        """Open a dump (:func:`~vane_dem.analysis.trajectory.open_dump`), index its headers and build the analysis.

        Parameters
        ----------
        path : path-like
            LAMMPS dump written with :func:`~vane_dem.analysis.trajectory.dump_command`.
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
        pos = self.atomgroup.positions
        if self.dump_index is None:
            return np.asarray(pos, dtype=np.float64)
        return positions_si(pos, self.dump_index.box_lo[self._ts.frame])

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

    def _single_frame(self):
        k = self._frame_index
        frame = self._ts.frame
        if self.dump_index is not None and "step" in self._ts.data and self._ts.data["step"] != self.dump_index.steps[frame]:
            raise InputError("dump_index", str(self.dump_index.path), "the headers of the dump being read")
        self._time[k] = self._frame_time(frame)
        self._buffer.append((frame, self._positions()))
        self._max_buffered = max(self._max_buffered, len(self._buffer))
        if len(self._buffer) < self._buffer.maxlen:
            return
        ref_frame, ref = self._buffer[0]
        if ref_frame != frame - self.lag:  # only possible if the reader skipped frames
            raise RuntimeError(f"reference frame {ref_frame} is not frame {frame} - lag {self.lag}")
        cur = self._buffer[-1][1]
        d2, _ = d2min(ref, cur, self.cutoff, min_neighbours=self.min_neighbours, per_neighbour=self.per_neighbour)
        self._last_d2 = d2
        inside = self.shell.contains(ref) & np.isfinite(d2)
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


# --------------------------------------------------------------------------
# maps


def plot_event_maps(results, path, *, title: str | None = None):
    """Space-time maps of the events, saved as a figure (PNG from the suffix).

    Panels: the rate density in the shell against time; its radial profile
    against time (r, t); its vertical profile against time (z, t); its
    time-averaged (r, z) map.  Colours are events m^-3 s^-1.

    Parameters
    ----------
    results : MDAnalysis.analysis.results.Results
        ``Rearrangements(...).run().results``.
    path : path-like
        Figure file, written through :func:`vane_dem.storage.save_figure`.
    title : str, optional
        Figure title.

    Returns
    -------
    Path
        The written file.
    """
    from matplotlib.figure import Figure

    from ..storage import save_figure

    t = results.times
    half = 0.5 * np.nanmedian(np.diff(t)) if len(t) > 1 else 0.5
    t_edges = np.concatenate([t - half, [t[-1] + half]]) if len(t) else np.array([0.0, 1.0])
    mm_r, mm_z = 1e3 * results.r_edges, 1e3 * results.z_edges

    fig = Figure(figsize=(10, 7), layout="constrained")
    ax = fig.subplots(2, 2)
    ax[0, 0].plot(t, results.rate, ".-")
    ax[0, 0].set(xlabel="t [s]", ylabel="event rate [m$^{-3}$ s$^{-1}$]", title="events in the shell")
    panels = [
        (ax[0, 1], t_edges, mm_r, np.ma.masked_invalid(results.map_rt).T, "t [s]", "r [mm]", "(r, t)"),
        (ax[1, 0], t_edges, mm_z, np.ma.masked_invalid(results.map_zt).T, "t [s]", "z [mm]", "(z, t)"),
        (ax[1, 1], mm_r, mm_z, np.asarray(results.map_rz).T, "r [mm]", "z [mm]", "(r, z), time average"),
    ]
    for a, xe, ye, c, xl, yl, tl in panels:
        m = a.pcolormesh(xe, ye, c, shading="flat", vmin=0.0)
        a.set(xlabel=xl, ylabel=yl, title=tl)
        fig.colorbar(m, ax=a, label="m$^{-3}$ s$^{-1}$")
    if title:
        fig.suptitle(title)
    return save_figure(fig, path, dpi=100)


# --------------------------------------------------------------------------
# against the fitted fluidity


@dataclass(frozen=True)
class FluidityCorrelation:
    """How well a fluidity series follows the event rate, f = k * rate.

    Attributes
    ----------
    pearson_r : float
        Pearson correlation of f and rate on the common times.
    p_value : float
        Its two-sided p-value *assuming independent samples* (too small when
        windows overlap; compare ``n_effective`` with ``n``).
    k : float
        Least-squares constant of f = k * rate through the origin, m^3
        (f in s^-1, rate in m^-3 s^-1).
    k_stderr : float
        Standard error of k, m^3, with AR(1)-correlated residuals.
    k_stderr_iid : float
        Standard error of k if residuals were independent, m^3.
    residual_autocorrelation : float
        Lag-1 autocorrelation of the residuals used for ``k_stderr``.
    n : int
        Samples used.
    n_effective : float
        n (1 - rho) / (1 + rho): independent samples the series is worth.
    """

    pearson_r: float
    p_value: float
    k: float
    k_stderr: float
    k_stderr_iid: float
    residual_autocorrelation: float
    n: int
    n_effective: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def correlate_with_fluidity(t_rate: np.ndarray, rate: np.ndarray, t_f: np.ndarray, f: np.ndarray, *,
                            window: float | None = None) -> FluidityCorrelation:
    """Correlate the event rate with a fluidity time series.

    Parameters
    ----------
    t_rate, rate : ndarray
        Times (s) and event-rate density (events m^-3 s^-1), e.g.
        ``results.times`` and ``results.rate``; NaN entries are dropped.
    t_f, f : ndarray
        Times (s, increasing) and fluidity (s^-1) fitted to the same run.
    window : float, optional
        Window tau of the rate, s (``results.window``).  Given, f is averaged
        over each window (t - tau, t], as the rate is; otherwise f is
        interpolated at ``t_rate``.

    Returns
    -------
    FluidityCorrelation

    Notes
    -----
    k minimises sum (f_i - k r_i)^2.  Its variance with residuals of
    variance s^2 and lag-1 autocorrelation rho (AR(1)) is
    s^2 [sum r_i^2 + 2 sum_l rho^l sum_i r_i r_{i+l}] / (sum r_i^2)^2,
    which reduces to the textbook s^2 / sum r_i^2 for rho = 0.
    """
    tr = np.asarray(t_rate, dtype=float)
    r = np.asarray(rate, dtype=float)
    tf = np.asarray(t_f, dtype=float)
    fv = np.asarray(f, dtype=float)
    if tr.shape != r.shape or tf.shape != fv.shape or tr.ndim != 1 or tf.ndim != 1:
        raise InputError("series", f"{tr.shape}, {r.shape}, {tf.shape}, {fv.shape}", "1-D pairs (t_rate, rate) and (t_f, f) of equal lengths")
    keep_f = np.isfinite(tf) & np.isfinite(fv)
    tf, fv = tf[keep_f], fv[keep_f]
    if tf.size < 2 or np.any(np.diff(tf) <= 0):
        raise InputError("t_f", "...", "at least two finite, strictly increasing times")
    if window is None:
        inside = (tr >= tf[0]) & (tr <= tf[-1])
        fw = np.interp(tr, tf, fv)
    else:
        tau = require_positive("window", window)
        inside = (tr - tau >= tf[0]) & (tr <= tf[-1])
        F = cumulative_trapezoid(fv, tf, initial=0.0)
        fw = (np.interp(tr, tf, F) - np.interp(tr - tau, tf, F)) / tau
    keep = inside & np.isfinite(r) & np.isfinite(tr)
    x, y = r[keep], fw[keep]
    n = int(x.size)
    if n < 3 or not np.any(x != 0):
        raise InputError("rate", f"{n} usable samples", "at least 3 common samples with a non-zero rate")

    sxx = float(x @ x)
    k = float(x @ y) / sxx
    e = y - k * x
    s2 = float(e @ e) / (n - 1)
    rho = float(np.clip((e[:-1] @ e[1:]) / (e @ e), 0.0, 0.95)) if e @ e > 0 else 0.0
    lags = np.arange(1, n)
    weights = rho ** lags
    used = lags[weights > 1e-6]
    cross = np.array([x[:-l] @ x[l:] for l in used]) if used.size else np.zeros(0)
    var_k = s2 * (sxx + 2.0 * float(weights[: used.size] @ cross)) / sxx**2
    var_iid = s2 / sxx
    if np.ptp(x) > 0 and np.ptp(y) > 0:
        pr, pv = stats.pearsonr(x, y)
    else:
        pr, pv = np.nan, np.nan
    return FluidityCorrelation(
        pearson_r=float(pr), p_value=float(pv), k=k, k_stderr=math.sqrt(max(var_k, 0.0)),
        k_stderr_iid=math.sqrt(var_iid), residual_autocorrelation=rho, n=n,
        n_effective=n * (1 - rho) / (1 + rho),
    )
