"""A study runner without LAMMPS: records of the simple fluidity model, with answers known in advance.

:class:`SyntheticRunner` is a :class:`vane_dem.study.Runner`.  For each run
of a study it writes a complete ``dem_run`` record with the columns and
metadata the study reads (``time``, ``sigma``, ``gamma``, ``gamma_dot``,
``torque_applied``, ``alpha``, ``omega``; ``meta["scene"]``, ``meta["run"]["dt"]``):

* the threshold ramp (``protocol.stop_strain > 0``): the drive law's stress,
  an elastic strain sigma / G below :attr:`SyntheticRunner.sigma_Y` and a
  strain of twice the stop strain from the first sample at or above it, so
  the study must find sigma_Y to one sample's stress step;
* a flow-threshold probe (a hold with ``protocol.stop_strain > 0``): the
  simple model under the constant load, stopped where its strain passes
  the stop strain -- which it does when the load is above sigma_D (the
  fluidity diverges) and not below (log creep): the study's bisection must
  find sigma_D; a drop probe (waveform ``drop``) alike, its load lowered
  once at the modulation's start, where the two thresholds are one;
* every other run: the simple model (G, a, r = a (G / sigma_D)^2) integrated
  exactly (:func:`vane_dem.fluidity.riccati.integrate_simple`) under the
  letter's protocol with the scene's load, hold and modulation
  (:func:`vane_dem.fluidity.stress.letter_protocol`), from fluidity
  :attr:`SyntheticRunner.f_init` just after the load, plus white strain
  noise of standard deviation :attr:`SyntheticRunner.noise` (seeded by the
  run's scene).  The stress column is the drive law
  (:func:`vane_dem.dem.drive.applied_torque`), checked equal to the history
  that drove the model.

It lives in its own module, at the top of ``tests/``, so that spawned and
Dask worker processes can unpickle it.  SI units throughout.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from vane_dem import dem, storage
from vane_dem.errors import RunError
from vane_dem.fluidity import riccati, stress
from vane_dem.fluidity.models import SimpleModel
from vane_dem.dem.observers import stopped
from vane_dem.scene import Scene
from vane_dem.study.running.early_stop import first_stop

#: the ``demo`` scene's [study] without its run-length, sigma_D and fit-target settings (segments of 16 periods,
#: judged every 2, 2 probes in [1, 4] sigma_Y, period means fitted): the synthetic studies of the tests are designed on the demo's table as it was before
#: it set them (segments of ``modulation_time`` judged at their ends, no lengthening, no probes); a test
#: that wants one of them sets it after these
DEMO_PLAIN = {"study.segment_periods": 0.0, "study.max_periods": 0.0, "study.decide_every": 0,
              "study.sigma_D_probes": 0, "study.sigma_D_bracket": [0.25, 4.0], "study.fit_target": "samples"}
#: the same as ``--set`` arguments of the command line
DEMO_PLAIN_SET = [a for k, v in DEMO_PLAIN.items() for a in ("--set", f"{k}={v!r}")]

COLUMNS = {"time": "s", "torque_applied": "N m", "alpha": "rad", "omega": "rad/s", "sigma": "Pa", "gamma": "1",
           "gamma_dot": "1/s"}


@dataclass(frozen=True)
class SyntheticRunner:
    """Writes records of a known fluidity model and a known static threshold.

    Attributes
    ----------
    G : float
        Modulus, Pa.
    a : float
        Ageing coefficient.
    sigma_D : float
        Dynamical threshold, Pa (r = a (G / sigma_D)^2).
    sigma_Y : float
        Static threshold of the ramp, Pa.
    f_init : float
        Fluidity just after the load, 1/s.
    noise : float
        Standard deviation of the strain noise.
    fail_freq : float or None
        Modulated runs at this frequency (Hz) raise instead of writing a record.
    """

    # records of a formula: no LAMMPS to initialise, nothing to pour
    fresh_process = False
    costly_prepare = False
    stops_early = True  # a stop rule cuts the record where the DEM's observer would have stopped

    G: float = 2.0e4
    a: float = 10.0
    sigma_D: float = 10.0
    sigma_Y: float = 12.2
    f_init: float = 100.0
    noise: float = 2.0e-6
    fail_freq: float | None = None

    @property
    def model(self) -> SimpleModel:
        return SimpleModel.from_threshold(self.G, self.a, self.sigma_D)

    def prepare(self, scene: Scene, *, progress: bool = False) -> None:
        return None

    def run(self, scene: Scene, out_path: str | os.PathLike, packing, *, stop=None) -> None:
        self._write(scene, out_path, packing)
        apply_stop(out_path, stop)

    def _write(self, scene: Scene, out_path: str | os.PathLike, packing=None) -> None:
        modulated = scene.protocol.modulation_time > 0 and scene.delta_torque > 0
        if self.fail_freq is not None and modulated and scene.atwood.frequency == self.fail_freq:
            raise RunError(f"synthetic failure at {self.fail_freq:g} Hz")
        dt = scene.sampling.interval
        t = dt * np.arange(1, int(math.ceil(scene.duration / dt - 1e-9)) + 1)
        sigma = dem.drive.applied_torque(scene, t) * scene.stress_per_torque
        if scene.protocol.stop_strain > 0 and scene.protocol.t_w > 0:
            rows, status = self._probe(scene, t, sigma, modulated)
        elif scene.protocol.stop_strain > 0:
            rows, status = self._ramp(scene, t, sigma)
        else:
            rows, status = self._model(scene, t, sigma, modulated), "complete"
        gpa = scene.strain_per_angle
        rows.update(torque_applied=rows["sigma"] / scene.stress_per_torque, alpha=rows["gamma"] / gpa,
                    omega=rows["gamma_dot"] / gpa)
        meta = {"scene": scene.to_dict(), "run": {"dt": dt, "n_samples": len(rows["time"])},
                "synthetic": {"G": self.G, "a": self.a, "sigma_D": self.sigma_D, "sigma_Y": self.sigma_Y,
                              "f_init": self.f_init, "noise": self.noise}}
        if getattr(packing, "stats", None) is not None:  # a runner that names its grains, as the DEM's records do
            meta["packing"] = dict(packing.stats)
        with storage.RecordWriter(out_path, kind="dem_run", columns=COLUMNS, meta=meta, overwrite=True) as w:
            w.append(rows)
            w.set_status(status)

    def _ramp(self, scene: Scene, t: np.ndarray, sigma: np.ndarray) -> tuple[dict, str]:
        """Elastic below sigma_Y, yielded (2x the stop strain) from the first sample at or above it."""
        stop = scene.protocol.stop_strain
        gamma = np.where(sigma >= self.sigma_Y, 2.0 * stop, sigma / self.G)
        above = np.flatnonzero(np.abs(gamma) > stop)
        n = int(above[0]) + 1 if above.size else len(t)
        rows = {"time": t[:n], "sigma": sigma[:n], "gamma": gamma[:n], "gamma_dot": np.gradient(gamma[:n], t[:n])}
        status = (f"complete (stopped: gamma > protocol.stop_strain = {stop} at t = {t[n - 1]:.6g} s)"
                  if above.size else "complete")
        return rows, status

    def _probe(self, scene: Scene, t: np.ndarray, sigma: np.ndarray, dropped: bool = False) -> tuple[dict, str]:
        """The model under a constant load (``dropped``: lowered once) until its strain passes the stop strain
        (or diverges: it flows)."""
        tr = self._integrate(scene, t, dropped)
        stop = scene.protocol.stop_strain
        n = len(tr.t)
        gamma = tr.gamma + self._noise(scene, len(t))[:n]
        above = np.flatnonzero(np.abs(gamma) > stop)
        if not above.size and tr.blowup_time is not None and n < len(t):
            # diverged between two samples: the next sample is past any strain
            gamma, n, above = np.append(gamma, 2.0 * stop), n + 1, np.array([n])
        if above.size:
            n = int(above[0]) + 1
        rows = {"time": t[:n], "sigma": sigma[:n], "gamma": gamma[:n], "gamma_dot": np.gradient(gamma[:n], t[:n])}
        status = (f"complete (stopped: gamma > protocol.stop_strain = {stop} at t = {t[n - 1]:.6g} s)"
                  if above.size else "complete")
        return rows, status

    def _integrate(self, scene: Scene, t: np.ndarray, modulated: bool):
        hist = self.history(scene, modulated)
        # steps of 1/16 sample: Magnus steps of a whole sample would err by ~1e-3 at 8 samples per period
        return riccati.integrate_simple(self.model, hist, t, self.f_init, t_start=0.0, max_step=t[0] / 16,
                                        gamma0=float(hist.sigma(np.array([0.0]))[0]) / self.G)

    def _noise(self, scene: Scene, n: int) -> np.ndarray:
        rng = np.random.default_rng([scene.seed, round(scene.protocol.sigma0 * 1e3), round(scene.delta * 1e6),
                                     round(scene.atwood.frequency * 1e3)])
        return rng.normal(0.0, self.noise, n)

    def history(self, scene: Scene, modulated: bool):
        """The stress the model is driven by: the scene's load, hold and modulation (Pa)."""
        s0, p = scene.protocol.sigma0, scene.protocol
        if not modulated:
            mod = stress.Constant(s0)
        elif scene.atwood.waveform == "triangle":
            mod = stress.Triangle(s0, scene.delta, scene.atwood.frequency)
        elif scene.atwood.waveform == "sine":
            mod = stress.Sine(s0, scene.delta, scene.atwood.frequency)
        elif scene.atwood.waveform == "drop":  # a drop probe: the flow's load, lowered once by delta
            mod = stress.Constant(s0 - scene.delta)
        else:
            raise RunError(f"the synthetic runner has no {scene.atwood.waveform!r} waveform")
        return stress.letter_protocol(p.ramp_rate, s0, p.t_w, mod)

    def _model(self, scene: Scene, t: np.ndarray, sigma: np.ndarray, modulated: bool) -> dict:
        if not np.allclose(self.history(scene, modulated).sigma(t), sigma, rtol=1e-9, atol=1e-12):
            raise RunError("the synthetic history differs from the drive law")
        tr = self._integrate(scene, t, modulated)
        if tr.blowup_time is not None:
            raise RunError(f"the synthetic model flows (blow-up at t = {tr.blowup_time:.4g} s)")
        return {"time": t, "sigma": sigma, "gamma": tr.gamma + self._noise(scene, len(t)), "gamma_dot": tr.gamma_dot}


def apply_stop(out_path: str | os.PathLike, stop) -> None:
    """Cut a complete record where a run under the stop rule ``stop`` would have stopped (the first decided check)."""
    if stop is None:
        return
    rec = storage.read_record(out_path)
    if rec.status != "complete":
        return
    at = first_stop(stop, rec.timeseries)
    if at is None:
        return
    n, why = at
    with storage.RecordWriter(out_path, kind="dem_run", columns=rec.units, meta=rec.meta, overwrite=True) as w:
        w.append({k: rec[k][:n] for k in rec.units})
        w.set_status(stopped(why, float(rec["time"][n - 1])))


@dataclass(frozen=True)
class ScatteredRunner(SyntheticRunner):
    """A :class:`SyntheticRunner` whose packings differ: each seed scales G, sigma_D and sigma_Y alike.

    The factor is ``exp(scatter z)``, ``z`` a standard normal drawn from the
    scene's seed: replicas at the same sigma0 / sigma_Y then sit at the same
    sigma0 / sigma_D, so relative stresses cancel the packing's strength
    (as they should in a DEM), while absolute ones would not.  The replicas
    whose seed is in ``arrested_seeds`` are arrested: their modulated runs
    answer like their hold (no secular drift).
    """

    scatter: float = 0.2
    arrested_seeds: tuple[int, ...] = ()

    def factor(self, seed: int) -> float:
        return math.exp(self.scatter * np.random.default_rng([seed, 17]).standard_normal())

    def for_seed(self, seed: int) -> SyntheticRunner:
        k = self.factor(seed)
        return SyntheticRunner(G=self.G * k, a=self.a, sigma_D=self.sigma_D * k, sigma_Y=self.sigma_Y * k,
                               f_init=self.f_init, noise=self.noise, fail_freq=self.fail_freq)

    def run(self, scene: Scene, out_path: str | os.PathLike, packing, *, stop=None) -> None:
        self._scattered(scene, out_path, packing)
        apply_stop(out_path, stop)

    def _scattered(self, scene: Scene, out_path: str | os.PathLike, packing) -> None:
        if scene.seed in self.arrested_seeds and scene.protocol.modulation_time > 0:
            # an arrested packing: the tank moves, the strain is the hold's (the modulation does nothing)
            from vane_dem import scene as scene_mod

            hold = scene_mod.with_overrides(scene, {"protocol.t_w": scene.protocol.t_w + scene.protocol.modulation_time,
                                                    "protocol.modulation_time": 0.0, "atwood.amplitude": 0.0})
            self.for_seed(scene.seed).run(hold, out_path, packing)
            rec = storage.read_record(out_path)
            t = rec["time"]
            sigma = dem.drive.applied_torque(scene, t) * scene.stress_per_torque
            meta = {**rec.meta, "scene": scene.to_dict()}
            cols = dict(rec.timeseries, sigma=sigma, torque_applied=sigma / scene.stress_per_torque)
            with storage.RecordWriter(out_path, kind="dem_run", columns=COLUMNS, meta=meta, overwrite=True) as w:
                w.append({k: cols[k] for k in COLUMNS})
                w.set_status("complete")
            return
        self.for_seed(scene.seed).run(scene, out_path, packing)


@dataclass(frozen=True)
class TimedRunner(ScatteredRunner):
    """A :class:`ScatteredRunner` whose records carry known wall times, as the DEM's records do.

    Each record gets a ``wall_time`` column (s) that grows by the role's
    ``wall_per_sample`` a sample (roles ``ramp``, ``creep``, ``modulated``,
    ``probe``; cumulative from the first sample, as the DEM's is over its
    segments), so its last value -- what the study reads as the record's
    cost -- is known in advance from its length; ``meta["provenance"]["mpi_ranks"]``
    is :attr:`mpi_ranks` and ``meta["packing"]["wall_s"]["total"]`` is
    :attr:`packing_wall_s` (s).
    """

    wall_per_sample: tuple[tuple[str, float], ...] = (("ramp", 1e-3), ("creep", 2e-3), ("modulated", 5e-3),
                                                      ("probe", 3e-3))
    mpi_ranks: int = 1
    packing_wall_s: float = 0.0

    @staticmethod
    def role(scene: Scene) -> str:
        """The study's role of the run ``scene`` describes (as :mod:`vane_dem.study.specify.plan` builds them)."""
        p = scene.protocol
        if p.stop_strain > 0:
            return "probe" if p.t_w > 0 else "ramp"
        return "modulated" if p.modulation_time > 0 and scene.delta_torque > 0 else "creep"

    def run(self, scene: Scene, out_path: str | os.PathLike, packing, *, stop=None) -> None:
        super().run(scene, out_path, packing, stop=stop)
        rec = storage.read_record(out_path)
        step = dict(self.wall_per_sample)[self.role(scene)]
        n = len(rec["time"])
        meta = {**rec.meta, "provenance": {"mpi_ranks": self.mpi_ranks},
                "packing": {"wall_s": {"total": self.packing_wall_s}}}
        cols = dict(rec.timeseries, wall_time=step * np.arange(1, n + 1))
        units = {**COLUMNS, "wall_time": "s"}
        with storage.RecordWriter(out_path, kind="dem_run", columns=units, meta=meta, overwrite=True) as w:
            w.append({k: cols[k] for k in units})
            w.set_status(rec.status)
