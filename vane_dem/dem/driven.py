"""The Atwood-driven run (:func:`run`): a :class:`VaneRun` and its observers.

``lammps_inputs/run.in`` reads the packing (``resume.in`` a checkpoint, see
:mod:`vane_dem.dem.checkpoint`), ``stage.in`` defines the contact model and
the vane: one rigid body (``fix rigid single``, rotation about z only) whose
I_zz in the body file is the vane's plus ``m r_p^2``, so ``I_eff alpha'' =
T_applied(t) + T_contact``.  The drive is a force on the blade-tip sphere,
perpendicular to its lever arm, of moment T_applied: an equal-style formula
of ``time`` from :mod:`vane_dem.dem.drive`, in the shortest spelling valid
over the next chunk (:func:`~vane_dem.dem.drive.torque_piece`; LAMMPS parses
the text at every step).  LAMMPS runs in chunks of one sampling interval
(``run N pre no post no``); after each chunk the observers of
:mod:`vane_dem.dem.observers` act: one row goes to the HDF5 record (flushed
at least every second and at every checkpoint), the guards look at it, a
checkpoint is written now and then.  The contact torque of a row is fix
rigid's torque averaged over the chunk's steps less the applied torque
averaged over the same steps (:func:`~vane_dem.dem.drive.applied_torque`).

The angle is tracked on one blade-tip sphere of blade 0 (along +x): its raw
angle ``atan2(y, x)`` is unwrapped sample by sample, so a sampling interval
must be shorter than half a turn (``numerics.max_omega`` guards it).
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .. import storage
from ..errors import DiskFullError, InputError, LockedError, RunError, is_disk_full
from ..scene import DEFAULT_MAX_CORE_HOURS, Scene, check_run_cost, sample_count, sample_steps, timestep, vane_mass_inertia
from . import drive, observers
from .checkpoint import Start, checkpoint_dir, resume_plan
from .fork import branch_dir
from .contact import SLIDING_COMPUTE, contact_variables, run_friction, sliding_fraction
from .packing import Packing, cached_packing, prepare
from .profile import Lammps, check_log_path, lammps_path, mpi_rank, mpi_size
from .templates import RECORD, RESUME, RUN, STAGE, Formula
from .triggers import Tick


@dataclass(frozen=True)
class Sample(Tick):
    """One sample just taken: the :class:`~vane_dem.dem.triggers.Tick` every trigger is asked with, and its data.

    Attributes
    ----------
    done, total, time, before
        As in :class:`~vane_dem.dem.triggers.Tick` (``time`` and ``before`` in s).
    step : int
        LAMMPS step.
    atoms : int
        Atoms in the box.
    row : dict
        The record's row (:data:`vane_dem.dem.observers.COLUMNS`).
    """

    step: int = 0
    atoms: int = 0
    row: dict[str, float] = field(default_factory=dict)


class VaneRun:
    """A LAMMPS instance set up for the driven run, the scene, and the observers that act after each sample.

    Constructing it runs the input stages (``run.in`` or ``resume.in``, then
    ``record.in`` and the dump); :meth:`execute` runs the samples left.

    Parameters
    ----------
    lmp : Lammps
    sc : Scene
    out : Path
        The HDF5 record (the dump and the checkpoint folder sit beside it).
    packing : Packing
    start : Start
        Where to start: ``Start()`` for t = 0, or
        :meth:`vane_dem.dem.checkpoint.Start.from_checkpoint`.

    Attributes
    ----------
    start : Start
        The start, completed with the tip sphere and its angle at t = 0.
    observers : list of Observer
        Act after each sample, in order (empty until set).
    done : int
        Samples in the record.
    alpha, prev_raw : float
        Unwrapped vane angle and raw tip angle of the last sample, rad.
    setup_next : bool
        The next chunk must set the fixes up (the first, and the first after a checkpoint).
    step : int
        LAMMPS step of the last sample.
    piece : str
        The drive's formula text now defined in LAMMPS (``fx``, ``fy``).
    n_grains, n_atoms : int
        Grains, and all atoms (grains and vane spheres), at the start.
    dump_path : Path or None
        The grain trajectory dump, if ``sampling.dump_interval`` > 0.
    summaries : bool
        Let LAMMPS end every chunk with its run summary (``post yes``: loop
        time, timer sections, neighbour statistics) in its log; False in a
        production run, True while ``emulator_cost`` of ``analysis/baseline.py``
        measures.
    seconds : dict of str to float
        Wall time spent in :meth:`advance`, s: ``lammps`` (the ``run``
        commands, setup included), ``thermo`` (reading the thermo output back)
        and ``row`` (building the record's row).
    """

    def __init__(self, lmp: Lammps, sc: Scene, out: Path, packing: Packing, start: Start):
        self.lmp, self.sc, self.out, self.packing = lmp, sc, out, packing
        self.dt = timestep(sc, run=True)
        self.nsample = sample_steps(sc)
        self.n_samples = sample_count(sc)
        self.formula = drive.torque_formula(sc)
        self.start = self._load(start)
        RECORD.run(lmp, {"T": Formula(self.formula), "nsample": self.nsample, "tip": self.start.tip})
        self.friction = run_friction(sc)
        if sc.sampling.sliding:  # only where asked: LAMMPS then visits every pair once more per sample
            lmp.command(SLIDING_COMPUTE)
        self.dump_path = self._open_dump()
        self.done, self.step = self.start.samples, self.start.step
        self.t_last = self.start.time  # s, the time of the sample before the next: a trigger's Tick.before
        self.alpha, self.prev_raw = self.start.alpha, self.start.prev_raw
        self.setup_next = True
        self.summaries = False
        self.seconds = {"lammps": 0.0, "thermo": 0.0, "row": 0.0}
        self.observers: list[observers.Observer] = []
        self.wall0 = time.perf_counter() - self.start.wall_time  # restarted by execute()

    def _load(self, start: Start) -> Start:
        """Read the packing or the checkpoint into LAMMPS, find the blade tip, define the vane; the start completed."""
        sc, lmp = self.sc, self.lmp
        contact = contact_variables(sc, sc.cell.H, run=True)
        omp = {"omp": contact.pop("omp")}
        if start.resumed:
            RESUME.run(lmp, {**omp, "restartfile": lammps_path(start.restart)})
            body = start.rigid
        else:
            RUN.run(lmp, {**omp, "datafile": lammps_path(self.packing.data_file)})
            body = body_file(sc, self.packing, self.out, lmp.root)
        x, _, t = lmp.gather()
        vane = np.flatnonzero(t == 2)
        self.n_grains = int(np.sum(t == 1))
        self.n_atoms = self.n_grains + len(vane)
        if start.resumed:
            if lmp.step() != start.step:
                raise RunError(f"checkpoint {checkpoint_dir(self.out)} is inconsistent (step {lmp.step()} in the "
                               f"restart, {start.step} in state.json); run again with --overwrite")
            if not start.lever2 > 0:  # a checkpoint of an older version: the tip's lever arm now
                start = replace(start, lever2=float(x[start.tip - 1, 0] ** 2 + x[start.tip - 1, 1] ** 2))
        else:
            # the outermost sphere of blade 0 (along +x), nearest the vane's mid-height
            score = x[vane, 0] - 1e-3 * np.abs(x[vane, 2] - self.packing.stats["vane_center_z"])
            tip = int(vane[np.argmax(score)]) + 1  # gather orders by atom ID 1..N
            xt, yt = (float(v) for v in x[tip - 1, :2])
            start = replace(start, tip=tip, prev_raw=math.atan2(yt, xt), lever2=xt * xt + yt * yt)
        self.piece = self._piece(start.step)
        STAGE.run(lmp, {**contact, **self._drive_force(self.piece, start), "tip": start.tip, "bodyfile": lammps_path(body)})
        return start

    def _piece(self, step: int) -> str:
        """The drive's formula text for the chunk after ``step`` (:func:`vane_dem.dem.drive.torque_piece`)."""
        # evaluated at the chunk's setup (its first step) and at each of its steps
        return drive.torque_piece(self.sc, step * self.dt, (step + self.nsample) * self.dt, margin=self.dt)

    @staticmethod
    def _drive_force(piece: str, start: Start) -> dict[str, Formula]:
        """The drive force on the tip sphere, N: T perpendicular to its lever arm, over the arm (x^2 + y^2 = lever2)."""
        tip, r2 = start.tip, repr(start.lever2)
        return {"fx": Formula(f"-({piece})*y[{tip}]/{r2}"), "fy": Formula(f"({piece})*x[{tip}]/{r2}")}

    def _open_dump(self) -> Path | None:
        """Define the grain trajectory dump (``sampling.dump_interval`` > 0); at a resume, cut it back to the checkpoint."""
        sc, lmp, start = self.sc, self.lmp, self.start
        if sc.sampling.dump_interval <= 0:
            return None
        # only the grains (group "grains" = type 1; the vane's spheres are type 2) and only the columns the
        # rearrangement analysis reads (vane_dem.measure.trajectory.DUMP_COLUMNS), in its format
        from ..measure.trajectory import dump_command

        path = self.out.with_suffix(".dump")
        every = max(1, int(round(sc.sampling.dump_interval / self.dt)))
        # LAMMPS commands are collective: every rank defines the dump, LAMMPS writes it from rank 0
        for line in dump_command(group="grains", every=every, path=lammps_path(path), dump_id="traj").splitlines():
            lmp.command(line)
        if start.resumed:
            # drop frames written after the checkpoint; the checkpoint's own frame is already there
            if lmp.root and path.exists():
                os.truncate(path, min(start.dump_bytes or 0, path.stat().st_size))
            lmp.command(f"dump_modify traj append yes delay {start.step + 1}")
        return path

    def advance(self) -> Sample:
        """Run one sampling interval and read the sample."""
        sc, lmp = self.sc, self.lmp
        t0 = time.perf_counter()
        step0 = self.step
        piece = self._piece(step0)
        if piece != self.piece:  # a new phase of the drive: redefined in place (fix addforce keeps its variables)
            for name, formula in self._drive_force(piece, self.start).items():
                lmp.command(f'variable {name} equal "{formula.text}"')
            self.piece = piece
        lmp.run(self.nsample, pre=self.setup_next, post=self.summaries)
        t1 = time.perf_counter()
        self.setup_next = False
        th = lmp.thermo()
        t2 = time.perf_counter()
        ax, ay, vx, vy = th["v_ax"], th["v_ay"], th["v_avx"], th["v_avy"]
        raw = math.atan2(ay, ax)
        self.alpha += (raw - self.prev_raw + math.pi) % (2 * math.pi) - math.pi
        self.prev_raw = raw
        omega = (ax * vy - ay * vx) / (ax * ax + ay * ay)
        tnow = float(th["Time"])
        T = float(th["v_T"])
        self.step = int(th["Step"])
        # fix ave/time averaged the body's whole torque over the chunk's steps; the drive's share is known
        applied = drive.applied_torque(sc, self.dt * np.arange(step0 + 1, self.step + 1, dtype=float))
        contact = float(th["f_avt"]) - float(np.mean(applied))
        # a reduce over no grains gives NaN: the bare vane has no contacts
        zm = float(th["c_zm"]) if self.n_grains and math.isfinite(th["c_zm"]) else 0.0
        spt, gpa = sc.stress_per_torque, sc.strain_per_angle
        row = {
            "time": tnow, "step": float(th["Step"]), "torque_applied": T, "torque_contact": contact,
            "alpha": self.alpha, "omega": omega, "sigma": T * spt, "gamma": self.alpha * gpa,
            "gamma_dot": omega * gpa, "immersion": float(drive.immersion(sc, np.array([tnow]))[0]),
            "kinetic_energy": float(th["c_kg"] + th["c_rg"]) if self.n_grains else 0.0, "coordination": zm,
            "wall_time": time.perf_counter() - self.wall0,
        }
        if sc.sampling.sliding:
            row["sliding_fraction"] = sliding_fraction(lmp.local_array("slide", 2), self.friction)
        self.done += 1
        # a few hundred nanoseconds per sample: cheap enough to keep in production
        t3 = time.perf_counter()
        self.seconds["lammps"] += t1 - t0
        self.seconds["thermo"] += t2 - t1
        self.seconds["row"] += t3 - t2
        before, self.t_last = self.t_last, tnow
        return Sample(done=self.done, total=self.n_samples, time=tnow, before=before, step=self.step,
                      atoms=int(th["Atoms"]), row=row)

    def execute(self) -> str:
        """Run the samples left, letting the observers act; the final status (``complete ...``)."""
        # wall_time counts from the first chunk, the time before a resume included
        self.wall0 = time.perf_counter() - self.start.wall_time
        try:
            status = self._loop()
        except BaseException as exc:
            if _disk_full(exc, self.out):  # a checkpoint's files, LAMMPS's dump or restart: one line, not a traceback
                exc = DiskFullError(getattr(exc, "filename", None) or self.out.parent)
            for obs in self.observers:
                obs.fail(exc)
            if isinstance(exc, DiskFullError):
                raise exc from None
            raise
        for obs in self.observers:
            obs.finish(status)
        return status

    def _loop(self) -> str:
        for _ in range(self.start.samples, self.n_samples):
            sample = self.advance()
            for obs in self.observers:
                if obs.trigger(sample) and (status := obs.act(self, sample)):
                    return status
        return "complete"


def body_path(out: Path) -> Path:
    """Where the run of record ``out`` keeps its fix rigid body file while it runs (hidden, beside the record)."""
    return out.parent / f".{out.name}.body.txt"


def body_file(sc: Scene, packing: Packing, out: Path, root: bool) -> Path:
    """The fix rigid body file of the vane in this packing, written (by rank 0) beside the run's record ``out``.

    Mass and centre of the vane, its inertia tensor with ``m r_p^2`` added to
    I_zz (the hanging mass on the pulley), at rest.  Beside the record, not
    in the packing cache: a cache shared read-only (a cluster's packing
    store) must serve every run, and the record's folder is writable by
    the run.  LAMMPS reads it at each run command's set-up; :func:`run`
    removes it when the run ends.
    """
    mv, ixx, iyy, izz = vane_mass_inertia(sc)
    izz_eff = izz + sc.mass * sc.atwood.pulley_radius**2
    zc = packing.stats["vane_center_z"]
    line = " ".join(repr(float(x)) for x in (mv, 0.0, 0.0, zc, ixx, iyy, izz_eff, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    text = ("# vane_dem rigid body: vane mass, centre, inertia (I_zz includes m r_p^2)\n"
            "1\n" f"1 {line} 0 0 0\n")
    path = body_path(out)
    if root:
        storage.write_text(path, text)
    return path


def run(sc: Scene, out_path: str | os.PathLike, *, progress: bool = False, overwrite: bool = False,
        packing: Packing | None = None, resume: bool = False, lammps_log: str | os.PathLike | None = None,
        keep_checkpoint: bool = False, max_core_hours: float = DEFAULT_MAX_CORE_HOURS,
        stop: observers.StopRule | None = None, branch_at: int = 0) -> Path:
    """Run the Atwood-driven vane in the prepared packing; record to HDF5.

    Parameters
    ----------
    sc : Scene
    out_path : path-like
        HDF5 record to write (layout in :mod:`vane_dem.storage`).
    progress : bool
        tqdm bar (stderr, rank 0) with simulated time, steps/s and ETA.
    overwrite : bool
        Replace an existing record (and drop its checkpoint).
    packing : Packing, optional
        Defaults to :func:`vane_dem.dem.prepare` (cached).
    resume : bool
        Continue an interrupted run of the same scene from its checkpoint
        (see :mod:`vane_dem.dem.checkpoint`); a complete record is left as
        it is, a record without checkpoint is started again from t = 0.  A
        complete record of a shorter run of ``sc`` (only
        ``protocol.modulation_time``, or a hold's ``t_w``, longer now) is
        extended from its kept final checkpoint.
    lammps_log : path-like, optional
        Keep the LAMMPS log there: replaced by a fresh run, appended to by a
        resumed one; a packing prepared on the way logs first into the same
        file.  The run computes the same with and without it.
    keep_checkpoint : bool
        Also checkpoint after the last sample and keep it, so that the
        record can later be extended (a few restart files beside it).
    max_core_hours : float
        Refuse, before LAMMPS starts, a run estimated to cost more, core-hours
        (:func:`vane_dem.scene.check_run_cost`; ``inf``: no bound).
    stop : StopRule, optional
        Ends the run early, complete (``complete (stopped: <why> ...)``), at
        the first check at which it gives a reason
        (:class:`vane_dem.dem.observers.StopWhen`; a study's modulated run
        that is decided, :class:`vane_dem.study.running.early_stop.DecidedRule`).  A
        run stopped so keeps no final checkpoint: it cannot be extended.
    branch_at : int
        Also checkpoint after this sample (> 0) and keep that checkpoint as
        the record's branch, ``<out>.branch/``, for other runs to start from
        (:mod:`vane_dem.dem.fork`; a study's hold, at the modulation's start).

    Returns
    -------
    Path
        ``out_path``.

    Raises
    ------
    InputError
        Unwritable or existing output, or a run beyond ``max_core_hours``, before LAMMPS starts.
    RunError
        LAMMPS failure or runaway vane; the record keeps every sample so far
        and its status says ``failed: ...``.
    """
    check_run_cost(sc, max_core_hours)
    out = Path(out_path)
    if sc.sampling.sliding and mpi_size() > 1:
        raise InputError("sampling.sliding", "true", f"needs one MPI rank (each rank holds its own contacts; "
                                                     f"{mpi_size()} here): run it without mpiexec, or set it false")
    if sc.sampling.contacts_to > 0 and mpi_size() > 1:
        raise InputError("sampling.contacts_to", sc.sampling.contacts_to,
                         f"a contact observation needs one MPI rank ({mpi_size()} here: each rank holds its own "
                         f"contacts); run it without mpiexec, or set sampling.contacts_from/to 0")
    try:
        storage.check_writable(out)
    except OSError as exc:
        raise InputError("--out", str(out), f"cannot write the record there ({exc})") from None
    with contextlib.ExitStack() as held:
        if mpi_rank() == 0:  # the one writer of the record, for the whole run (preparation and resume included)
            _lock_record(held, out)
        start = Start()
        storage.refuse_newer(out)  # a newer vane_dem's record is neither resumed nor overwritten
        if resume:
            action, state = resume_plan(sc, out, packing or cached_packing(sc))
            if action == "complete":
                return out
            overwrite = True  # "fresh" rewrites an unfinished record of the same scene
            if state is not None:
                start = Start.from_checkpoint(out, state)
        elif out.exists() and not overwrite:  # every rank refuses, or the others would wait forever
            raise InputError("--out", str(out), "exists; choose another path, pass overwrite, or resume it")
        log = None if lammps_log is None else check_log_path(lammps_log)
        prepared_here = packing is None and cached_packing(sc) is None
        packing = packing or prepare(sc, progress=progress, lammps_log=log)
        if not start.resumed and mpi_rank() == 0:
            storage.remove_tree(checkpoint_dir(out))
            storage.remove_tree(branch_dir(out))  # a branch of the record being replaced
        # every rank reads the rows before the checkpoint now: once LAMMPS runs, rank 0 holds the record open
        stopper = None if stop is None else observers.StopWhen(stop, _rows_before(out, start, stop.columns))
        with Lammps(sc, log=log, append=start.resumed or prepared_here) as lmp:
            vr = VaneRun(lmp, sc, out, packing, start)
            vr.observers = observers.standard(vr, overwrite=overwrite, progress=progress, keep_checkpoint=keep_checkpoint,
                                              stop=stopper, branch_at=branch_at)
            try:
                vr.execute()
            finally:
                if mpi_rank() == 0:
                    storage.remove_file(body_path(out))
        return out


def _rows_before(out: Path, start: Start, names) -> dict[str, np.ndarray] | None:
    """The record's columns ``names`` up to the checkpoint a resumed run starts from (None for a fresh run)."""
    if not start.resumed:
        return None
    rec = storage.read_record(out)
    return {k: np.asarray(rec[k][:start.samples]) for k in names}


def _disk_full(exc: BaseException, out: Path) -> bool:
    """Whether a run's failure is a full disk: said so (ENOSPC), or a LAMMPS write error with the disk (nearly) full."""
    if isinstance(exc, DiskFullError) or (isinstance(exc, OSError) and is_disk_full(exc)):
        return True
    if isinstance(exc, RunError) and ("No space left on device" in str(exc) or "I/O error" in str(exc)):
        # LAMMPS's write_restart says only "I/O error"
        try:
            return shutil.disk_usage(out.parent).free < 2 * storage.RecordWriter.RESERVE_BYTES
        except OSError:
            return False
    return False


def _lock_record(held: contextlib.ExitStack, out: Path) -> None:
    """Hold :func:`vane_dem.storage.writer_lock` of the record in ``held``; under MPI a refusal ends every rank."""
    try:
        held.enter_context(storage.writer_lock(out))
    except LockedError as exc:
        if mpi_size() > 1:  # the other ranks would wait in LAMMPS for rank 0, and cannot be told: the launcher ends them
            sys.stderr.write(f"vane-dem: error: {exc}\n")
            sys.stderr.flush()
            os._exit(exc.exit_code)
        raise
