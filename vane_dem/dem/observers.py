"""What a driven run does after a sample, each with its own trigger.

A :class:`~vane_dem.dem.driven.VaneRun` advances LAMMPS one sampling interval
at a time; after each sample it asks its observers, in order, whether their
trigger fires and lets those act (HOOMD's operations and triggers).  The
standard set (:func:`standard`), in this order:

* :class:`Recorder`: one row of :data:`COLUMNS` for the HDF5 record (rank 0),
  every sample; the rows are appended and flushed at least every
  :attr:`Recorder.FLUSH_SECONDS` of wall time, at every checkpoint and when
  the run ends, normally or by an error (so a failed record keeps the sample
  that failed; a killed process loses at most the last second);
* :class:`Guards`: non-finite values, a runaway vane, a changed atom count:
  :class:`RunError` with advice (a runaway vane :class:`RunawayError`), every sample;
* :class:`Progress`: the tqdm bar (simulated time, steps/s), every sample;
* :class:`StopWhen` of :class:`StrainReached`: ``protocol.stop_strain``
  reached ends the run as complete, every sample, when set;
* :class:`StopWhen`: a caller's stop rule (a study's modulated run that is
  decided, :mod:`vane_dem.study.running.early_stop`; a hold at rest,
  :mod:`vane_dem.study.running.rest`) ends the run as complete, where the
  rule's trigger fires, when given;
* :class:`Checkpointer`: every ``Scene.checkpoint_samples`` samples but not
  after the last (see :mod:`vane_dem.dem.checkpoint`);
* :class:`ContactObserver`: within
  ``sampling.contacts_from/to`` only, every sample (positions) and at each
  checkpoint (the contacts' forces, read from its restart).

Every "when" is a trigger of one kind (:mod:`vane_dem.dem.triggers`):
an observer's :attr:`~Observer.trigger` and a stop rule's own.  Adding an
observer never touches the loop.  An observer's :meth:`~Observer.act`
returns a status string to end the run as complete with that status, or None.
When the run ends, each observer's :meth:`~Observer.finish` (with the status)
or :meth:`~Observer.fail` (with the exception) is called, in order.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Mapping, Protocol, Sequence

import numpy as np

from .. import provenance, storage
from ..errors import RunawayError, RunError
from .. import status as record_status
from ..status import stopped
from ..scene import derive
from ..progress import progress
from .checkpoint import checkpoint_dir, write_checkpoint
from .contact_forces import scene_contact_forces
from .fork import keep_branch
from .triggers import Periodic, Tick, Trigger

if TYPE_CHECKING:
    from .driven import Sample, VaneRun

#: columns of the record and their units
COLUMNS = {
    "time": "s",
    "step": "1",
    "torque_applied": "N m",
    "torque_contact": "N m",
    "alpha": "rad",
    "omega": "rad/s",
    "sigma": "Pa",
    "gamma": "1",
    "gamma_dot": "1/s",
    "immersion": "m",
    "kinetic_energy": "J",
    "coordination": "1",
    "wall_time": "s",
}
COLUMN_DOC = {
    "torque_applied": "r_p (m g - B(t)) at the sample instant",
    "torque_contact": "torque of the grains on the vane, mean over the preceding sampling interval",
    "alpha": "vane angle, unwrapped, from one blade-tip sphere",
    "omega": "vane angular velocity at the sample instant",
    "sigma": "torque_applied / (2 pi R0^2 H0)",
    "gamma": "alpha R0 / (R - R0)",
    "gamma_dot": "omega R0 / (R - R0)",
    "immersion": "immersion depth of the hanging mass",
    "kinetic_energy": "translational + rotational kinetic energy of the grains",
    "coordination": "mean number of contacts per grain (pair contacts, walls excluded)",
    "wall_time": "wall-clock time since the first chunk started (cost measurements)",
    "sliding_fraction": "fraction of loaded pair contacts at the Coulomb limit at the sample instant "
                        "(sampling.sliding only)",
}


def columns(sc) -> dict[str, str]:
    """The record's columns and units for this scene: :data:`COLUMNS`, and ``sliding_fraction`` where asked."""
    return {**COLUMNS, "sliding_fraction": "1"} if sc.sampling.sliding else dict(COLUMNS)


class Observer:
    """Base of the observers: acts when :attr:`trigger` fires; hooks at the end of the run."""

    trigger: Trigger = Periodic()

    def act(self, run: VaneRun, sample: Sample) -> str | None:
        """Act on the sample just taken; a string ends the run as complete with that status."""
        return None

    def finish(self, status: str) -> None:
        """The run ended normally with ``status``."""

    def fail(self, exc: BaseException) -> None:
        """The run is ending with ``exc``."""


class Recorder(Observer):
    """The HDF5 record (rank 0): created, or reopened and truncated at a resume; one row per sample.

    Rows wait in memory and go to the file together (appended, then flushed):
    once :attr:`FLUSH_SECONDS` of wall time have passed since the last write,
    after every ``flush_every``-th sample, and when the run ends (:meth:`finish`,
    :meth:`fail`).  Why: one append costs about 3 ms whatever its length (13
    datasets resized, written and flushed), 4 % of a 500-grain scene's sample
    of 70 ms; batched, it costs that once a second.

    Parameters
    ----------
    run : VaneRun
    overwrite : bool
        Replace an existing record.
    flush_every : int
        Also write after every ``flush_every``-th sample (0: only by time).
        :func:`standard` passes the checkpoint period, so that a checkpoint
        never counts more samples than the record holds.
    """

    #: longest wall time (s) between two writes; what a killed process may lose
    FLUSH_SECONDS = 1.0

    def __init__(self, run: VaneRun, *, overwrite: bool, flush_every: int = 0):
        self.writer = None
        self.pending: list[dict[str, float]] = []
        self.flush_on = Periodic(flush_every)
        self.flushed_at = time.perf_counter()
        if not run.lmp.root:
            return
        start = run.start
        if start.resumed:
            old = storage.read_record(run.out).meta.get("resumes", [])
            resumes = [*old, {"from_sample": start.samples, "time": start.time, "at": storage.now(),
                              "duration": run.sc.duration}]
            # an extension (a longer run of the scene) changes the scene and the run's length: rewrite them
            meta = self.meta(run)
            self.writer = storage.RecordWriter.reopen(run.out, meta={
                "resumes": resumes, "scene": meta["scene"], "derived": meta["derived"], "run": meta["run"]})
            self.writer.truncate(start.samples)
        else:
            self.writer = storage.RecordWriter(run.out, kind="dem_run", columns=columns(run.sc), meta=self.meta(run),
                                               overwrite=overwrite)

    @staticmethod
    def meta(run: VaneRun) -> dict:
        """The record's metadata: scene, derived quantities, provenance, packing, drive, run layout."""
        sc = run.sc
        return {
            "scene": sc.to_dict(),
            "derived": derive(sc).as_dict(),
            "provenance": provenance.collect(scene=run.sc, lammps_version=run.lmp.version(), mpi_ranks=run.lmp.nprocs),
            "seed": sc.seed,
            "packing": run.packing.stats,
            "columns": {k: v for k, v in COLUMN_DOC.items() if k in columns(sc)},
            "torque_formula": run.formula,
            "run": {"dt": run.dt, "steps_per_sample": run.nsample, "n_samples": run.n_samples,
                    "tip_atom": run.start.tip, "checkpoint_every_samples": sc.checkpoint_samples},
        }

    def act(self, run: VaneRun, sample: Sample) -> None:
        if self.writer is None:
            return
        self.pending.append(sample.row)
        if self.flush_on(sample) or time.perf_counter() - self.flushed_at >= self.FLUSH_SECONDS:
            self.flush()

    def flush(self) -> None:
        """Append the rows waiting in memory to the record and flush them to disk."""
        if self.writer is not None and self.pending:
            self.writer.append({k: [row[k] for row in self.pending] for k in self.writer.columns})
            self.pending.clear()
        self.flushed_at = time.perf_counter()

    def finish(self, status: str) -> None:
        if self.writer is not None:
            self.flush()
            self.writer.set_status(status)
            self.writer.close()

    def fail(self, exc: BaseException) -> None:
        if self.writer is None:
            return
        # each step on its own: after a full disk one may fail where the next still succeeds
        for step in (self.flush, lambda: self.writer.set_status(storage.failure_status(exc)), self.writer.close):
            try:
                step()
            except (OSError, RuntimeError):
                pass


class Guards(Observer):
    """Stop a run gone wrong: non-finite values, a runaway vane, atoms lost or gained."""

    def act(self, run: VaneRun, sample: Sample) -> None:
        row, tnow = sample.row, sample.time
        if not all(math.isfinite(x) for x in row.values()):
            raise RunError(f"non-finite values at t = {tnow:.6g} s: the dynamics diverged; lower numerics.dt_fraction")
        omega, limit = row["omega"], run.sc.max_omega
        if abs(omega) > limit:
            raise RunawayError(f"{record_status.RUNAWAY} at t = {tnow:.6g} s: |omega| = {abs(omega):.4g} rad/s exceeds the limit "
                           f"{limit:.4g} rad/s (numerics.max_omega); lower protocol.sigma0 (the packing "
                           f"flows) or raise numerics.max_omega / shorten sampling.interval")
        if sample.atoms != run.n_atoms:
            raise RunError(f"atom count changed to {sample.atoms} at t = {tnow:.6g} s; lower numerics.dt_fraction")


class Progress(Observer):
    """Progress on stderr (rank 0): simulated time and steps per second; a bar on a terminal, a line in a log."""

    def __init__(self, run: VaneRun, *, enabled: bool):
        span = run.nsample * run.dt
        self.bar = progress(total=run.n_samples * span, initial=run.start.samples * span, desc="run", unit="s sim",
                            enabled=enabled and run.lmp.root,
                            bar_format="{l_bar}{bar}| {n:.4g}/{total:.4g} s sim [{elapsed}<{remaining}{postfix}]")
        self.wall_start = time.perf_counter()

    def act(self, run: VaneRun, sample: Sample) -> None:
        wall = time.perf_counter() - self.wall_start
        self.bar.update(run.nsample * run.dt)
        self.bar.set_postfix_str(f"{(sample.done - run.start.samples) * run.nsample / max(wall, 1e-9):.0f} steps/s")

    def finish(self, status: str) -> None:
        self.bar.close()

    def fail(self, exc: BaseException) -> None:
        self.bar.close()


@dataclass(frozen=True)
class StrainReached:
    """Stop rule: the run ends, complete, once |gamma| exceeds ``stop_strain`` (``protocol.stop_strain``: a threshold search).

    Asked at every sample; it reads the sample's own strain only.
    """

    stop_strain: float

    #: the record's columns the rule reads
    columns = ("gamma",)
    trigger = Periodic(1)

    def __call__(self, cols: Mapping[str, np.ndarray]) -> str | None:
        if abs(cols["gamma"][-1]) > self.stop_strain:
            return f"{record_status.STOP_STRAIN} = {self.stop_strain}"
        return None


class StopRule(Protocol):
    """What :class:`StopWhen` asks: the columns it reads, when to ask (a trigger), and whether the record so far may stop."""

    columns: Sequence[str]  # the record's columns it reads
    trigger: Trigger  # when it is asked (vane_dem.dem.triggers): at each tick it fires

    def __call__(self, cols: Mapping[str, np.ndarray]) -> str | None:
        """Why the run may stop now, given its record so far (``columns`` as arrays), or None."""


class _Columns:
    """A rule's columns so far, grown in place (amortised O(1) a row), read as array views without a copy."""

    def __init__(self, names: Sequence[str], before: Mapping[str, np.ndarray] | None):
        first = {k: np.asarray((before or {}).get(k, ()), dtype=float) for k in names}
        self.n = min((len(v) for v in first.values()), default=0)
        self.data = {k: np.empty(max(64, 2 * self.n)) for k in names}
        for k, v in first.items():
            self.data[k][:self.n] = v[:self.n]

    def append(self, row: Mapping[str, float]) -> None:
        if self.n == len(next(iter(self.data.values()))):
            self.data = {k: np.concatenate([v, np.empty(len(v))]) for k, v in self.data.items()}
        for k, v in self.data.items():
            v[self.n] = row[k]
        self.n += 1

    def view(self) -> dict[str, np.ndarray]:
        return {k: v[:self.n] for k, v in self.data.items()}


class StopWhen(Observer):
    """End the run, complete, once ``rule`` says why; asked at each sample its trigger fires at.

    It takes the rule's columns at every sample; every rank keeps them and
    asks it alike (the rows are global thermo values), so all ranks stop at
    the same sample.

    Parameters
    ----------
    rule : StopRule
    before : mapping, optional
        At a resume: the rule's columns as the record holds them up to the
        checkpoint (read before LAMMPS starts, :func:`vane_dem.dem.driven.run`);
        the check of the checkpoint's sample was made before it was written.
    """

    def __init__(self, rule: StopRule, before: Mapping[str, np.ndarray] | None = None):
        self.rule = rule
        self.cols = _Columns(rule.columns, before)

    def act(self, run: VaneRun, sample: Sample) -> str | None:
        why = self.offer(sample, sample.row)
        return stopped(why, sample.time) if why else None

    def offer(self, tick: Tick, row: Mapping[str, float]) -> str | None:
        """Take one more sample (its tick, its row); why the run stops there, where the rule is asked and says so."""
        self.cols.append(row)
        return self.rule(self.cols.view()) if self.rule.trigger(tick) else None


class Checkpointer(Observer):
    """A checkpoint every ``every`` samples (0: never), not after the last; removed once the run is complete.

    With ``keep``, also one after the last sample, kept when the run
    completes (not when it stopped early): a later, longer run of the scene
    extends the record from it (:func:`vane_dem.dem.checkpoint.extends`).
    With ``branch_at`` > 0, also one after that sample, whose copy is kept
    as the record's branch (:func:`vane_dem.dem.fork.keep_branch`): other
    runs may start from it.
    """

    def __init__(self, run: VaneRun, every: int, *, keep: bool = False, branch_at: int = 0):
        self.trigger = Periodic(every, last=False, end=keep, also=branch_at)
        self.keep = keep
        self.branch_at = branch_at
        self.root = run.lmp.root
        self.ckdir = checkpoint_dir(run.out)
        self.last: tuple[int, Mapping] | None = None  # (sample, state) of the checkpoint written last

    def act(self, run: VaneRun, sample: Sample) -> None:
        state = write_checkpoint(run.lmp, self.ckdir, run.dump_path, {
            "n_samples": sample.done, "step": sample.step, "time": sample.time, "alpha": run.alpha,
            "prev_raw": run.prev_raw, "wall_time": sample.row["wall_time"], "tip": run.start.tip,
            "lever2": run.start.lever2})
        self.last = (sample.done, state)
        if self.root and sample.done == self.branch_at:
            keep_branch(self.ckdir, state, run.out)
        run.setup_next = True  # as after a resume: the redefined fix rigid must be set up

    def finish(self, status: str) -> None:
        if self.root and not (self.keep and status == "complete"):
            storage.remove_tree(self.ckdir)  # the record is complete: the checkpoint has served


class ContactObserver(Observer):
    """The contact log (:mod:`vane_dem.storage.contacts`) within ``sampling.contacts_from/to`` (rank 0, one rank).

    Every sample in the window: every atom's position (``gather_atoms``,
    which only reads).  At every checkpoint in it: the pair contacts' elastic
    forces, read from that checkpoint's restart in a copy of the state
    (:mod:`vane_dem.dem.contact_forces`).  The run itself is never touched,
    so an observed run is its unobserved twin bit for bit
    (``tests/test_contact_observer.py``); the forces come as often as the
    scene checkpoints (``numerics.checkpoint_interval``: one modulation
    period, say).  The log is flushed at every checkpoint, so a resumed run
    keeps what was observed up to it.
    """

    def __init__(self, run: VaneRun, checkpoints: Checkpointer):
        sc, self.checkpoints = run.sc, checkpoints
        half = 0.5 * sc.sampling.interval  # a sample time within half a sample of the window's ends is in it
        self.window = (sc.sampling.contacts_from - half, sc.sampling.contacts_to + half)
        self.writer = None
        if run.lmp.root:
            _, radius, types = run.lmp.gather()
            meta = {"scene": sc.to_dict(), "record": run.out.name,
                    "window": {"from": sc.sampling.contacts_from, "to": sc.sampling.contacts_to, "units": "s"},
                    "forces": "elastic forces of a copy of each checkpoint's state, velocities zeroed"}
            self.writer = storage.ContactLogWriter(run.out, radius, types, meta,
                                                   resumed_at=run.start.samples if run.start.resumed else None)

    def act(self, run: VaneRun, sample: Sample) -> None:
        if self.writer is None:
            return
        checkpoint = self.checkpoints.last if self.checkpoints.last and self.checkpoints.last[0] == sample.done else None
        if self.window[0] <= sample.time <= self.window[1]:
            self.writer.add_positions(sample.done, sample.time, run.lmp.positions())
            if checkpoint is not None:
                restart = self.checkpoints.ckdir / checkpoint[1]["restart"]
                self.writer.add_forces(sample.done, sample.time, scene_contact_forces(run.sc, restart))
        if checkpoint is not None:  # what a resume from this checkpoint keeps
            self.writer.flush()

    def finish(self, status: str) -> None:
        if self.writer is not None:
            self.writer.close()

    def fail(self, exc: BaseException) -> None:
        # the samples since the last checkpoint: kept for a reader, dropped by a resume from that checkpoint
        if self.writer is not None:
            try:
                self.writer.flush()
            except (OSError, RuntimeError):
                pass


def standard(run: VaneRun, *, overwrite: bool, progress: bool, keep_checkpoint: bool = False,
             stop: StopWhen | None = None, branch_at: int = 0) -> list[Observer]:
    """The observers of a recorded run, in the order they act (see the module docstring); ``stop`` where given."""
    every = run.sc.checkpoint_samples
    checkpoints = Checkpointer(run, every, keep=keep_checkpoint, branch_at=branch_at)
    # the contact observer comes after the checkpoints: it reads the forces from the one just written
    contacts = [ContactObserver(run, checkpoints)] if run.sc.sampling.contacts_to > 0 else []
    strain = [StopWhen(StrainReached(run.sc.protocol.stop_strain))] if run.sc.protocol.stop_strain > 0 else []
    return [Recorder(run, overwrite=overwrite, flush_every=every), Guards(), Progress(run, enabled=progress),
            *strain, *([stop] if stop is not None else []), checkpoints, *contacts]
