"""What a run costs, and where it goes: bare LAMMPS (:class:`BareRun`) against the emulator (:func:`emulator_cost`).

Both run the same packing, contact model, walls, gravity and timestep in the
calling process; ``analysis/bench_dem.py`` prints them side by side.

* :class:`BareRun` / :func:`bare_cost`: the grains alone: no rigid vane (its
  spheres sit still, their contacts with the grains are computed), no drive,
  no thermo output between the first and the last step, no record.
* :func:`emulator_cost`: the loop of :func:`vane_dem.dem.run` itself (a
  :class:`~vane_dem.dem.driven.VaneRun` with the standard observers), timed
  from the end of the first sample (its setup excluded, as the bare run's
  ``run 0`` is) to the end of the run (the last write and close of the record
  included).  Given a :class:`BareRun`, it runs one bare chunk of the same
  length after every sample and keeps that time apart: both then see the same
  load on a shared machine, to within a chunk (``analysis/bench_dem.py``).

Given a ``log`` path, LAMMPS writes its run summaries there (``post yes``)
and :attr:`Cost.sections` holds their timer sections (:data:`SECTIONS`); the
summary is part of a bare chunk's whole overhead, which is 0.1 % of a
680-step chunk of the default scene.  The bare cost is then its loop
time, what one long ``run`` costs; LAMMPS's own price of running in chunks
(``run N pre no post no``) is its ``setup`` part, and the emulator pays it in
full.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, field
from pathlib import Path

from vane_dem.dem import observers
from vane_dem.dem.checkpoint import Start
from vane_dem.dem.contact import contact_variables
from vane_dem.dem.driven import Sample, VaneRun
from vane_dem.dem.packing import Packing
from vane_dem.dem.profile import Lammps
from vane_dem.dem.templates import COMMON_READS, CONTACT_READS, File, Stage
from vane_dem.errors import require_int
from vane_dem.scene import Scene

#: the benchmark baseline: run.in and stage.in without the reset, the drive and the rigid vane
BARE = Stage("bare LAMMPS", (
    File("common.in"),
    "read_data ${datafile}",
    "group grains type 1",
    "group vane type 2",
    File("contact.in"),
    "thermo_style custom step atoms",
    "thermo 0",
), reads=frozenset(f"{COMMON_READS} {CONTACT_READS} datafile".split()), yields=("Step", "Atoms"))

#: the sections of LAMMPS's timer breakdown, in the order of its run summary
SECTIONS = ("Pair", "Neigh", "Comm", "Output", "Modify", "Other")

_LOOP = re.compile(r"^Loop time of (\S+) on .* for (\d+) steps")
_BUILDS = re.compile(r"^Neighbor list builds = (\d+)")


@dataclass(frozen=True)
class Cost:
    """The measured cost of one run (wall and CPU time of the calling process).

    Attributes
    ----------
    seconds : float
        Wall time of the timed steps, s.
    cpu_seconds : float
        CPU time of this process (user + system) over the same span, s;
        below :attr:`seconds` where the process waited (for the disk, or for
        a core another job held).
    steps : int
        Timesteps in the span.
    atoms : int
        Atoms in the box (grains and vane spheres).
    sections : dict of str to float
        LAMMPS's timer over the span, s: :data:`SECTIONS`, ``loop`` (their
        sum, the loop time) and ``neighbor_builds`` (a count); empty without
        a log.
    parts : dict of str to float
        Wall time outside LAMMPS's loop, s (the emulator only): ``setup``
        (the ``run`` commands less their loop time: setup after a checkpoint,
        the chunk's first thermo output, the summary), ``thermo`` (reading the
        thermo output back), ``row`` (building the row) and one entry per
        observer (:mod:`vane_dem.dem.observers`), its hooks at the end
        included; ``unaccounted`` is the rest of :attr:`seconds`.  Without a
        log, ``setup`` holds the whole ``run`` commands.
    """

    seconds: float
    cpu_seconds: float
    steps: int
    atoms: int
    sections: dict[str, float] = field(default_factory=dict)
    parts: dict[str, float] = field(default_factory=dict)

    @property
    def ms_per_step(self) -> float:
        """Wall time per timestep, ms."""
        return 1e3 * self.seconds / self.steps

    @property
    def ns_per_atom_step(self) -> float:
        """Wall time per atom and timestep, ns."""
        return 1e9 * self.seconds / (self.steps * self.atoms)

    @property
    def cpu_ns_per_atom_step(self) -> float:
        """CPU time per atom and timestep, ns."""
        return 1e9 * self.cpu_seconds / (self.steps * self.atoms)


def timer_sections(text: str) -> dict[str, float]:
    """Sum the run summaries of a LAMMPS log: timer sections (s), loop time (s), steps, neighbour-list builds.

    Parameters
    ----------
    text : str
        A LAMMPS log holding one or more run summaries (runs with ``post yes``).

    Returns
    -------
    dict
        :data:`SECTIONS` (the ``avg time`` column, summed over the runs),
        ``loop`` (s), ``steps`` and ``neighbor_builds`` (counts), ``runs``.
    """
    out = dict.fromkeys(SECTIONS, 0.0) | {"loop": 0.0, "steps": 0.0, "neighbor_builds": 0.0, "runs": 0.0}
    for line in text.splitlines():
        cells = [c.strip() for c in line.split("|")]
        if len(cells) >= 3 and cells[0] in SECTIONS:
            out[cells[0]] += float(cells[2])
        elif m := _LOOP.match(line):
            out["loop"] += float(m.group(1))
            out["steps"] += int(m.group(2))
            out["runs"] += 1
        elif m := _BUILDS.match(line):
            out["neighbor_builds"] += int(m.group(1))
    return out


class BareRun:
    """A bare LAMMPS instance of the packing, set up (``run 0``), that runs and times chunks on demand.

    Same atoms, contact model, walls, gravity and timestep as the emulator;
    no rigid vane (its spheres sit still), no drive, no recording.  Use as a
    context manager; :meth:`cost` after leaving it.

    Parameters
    ----------
    sc : Scene
    packing : Packing
    log : Path, optional
        LAMMPS log of the timed chunks: each then ends with its run summary.
    """

    def __init__(self, sc: Scene, packing: Packing, *, log: Path | None = None):
        self.lmp = Lammps(sc)
        self.log = log
        self.wall = self.cpu = 0.0
        self.steps = 0
        try:
            BARE.run(self.lmp, {**contact_variables(sc, sc.cell.H, run=True), "datafile": str(packing.data_file)})
            self.lmp.run(0, post=False)
            self.atoms = self.lmp.natoms()
            if log is not None:
                self.lmp.command(f'log "{log}"')
        except BaseException:
            self.lmp.close()
            raise

    def __enter__(self) -> BareRun:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def chunk(self, nsteps: int) -> None:
        """Run ``nsteps`` more steps (no setup: nothing changed since the last run) and time them."""
        t0, c0 = time.perf_counter(), time.process_time()
        self.lmp.run(nsteps, pre=False, post=self.log is not None)
        self.wall += time.perf_counter() - t0
        self.cpu += time.process_time() - c0
        self.steps += nsteps

    def close(self) -> None:
        """Close the log and the instance."""
        if self.log is not None:
            self.lmp.command("log none")
        self.lmp.close()

    def cost(self) -> Cost:
        """What the chunks cost: with a log, their loop time (``setup``: the rest of the run commands)."""
        if self.log is None or not self.lmp.root:
            return Cost(self.wall, self.cpu, self.steps, self.atoms)
        sections = timer_sections(Path(self.log).read_text())
        loop = sections["loop"]
        # the loop's share of the CPU time, in proportion to wall time
        return Cost(loop, self.cpu * loop / self.wall, self.steps, self.atoms, sections, {"setup": self.wall - loop})


def bare_cost(sc: Scene, packing: Packing, nsteps: int, *, log: Path | None = None) -> Cost:
    """Time a bare LAMMPS run of the same packing, one ``run`` (benchmark reference; see :class:`BareRun`).

    Parameters
    ----------
    sc : Scene
    packing : Packing
    nsteps : int
        Steps timed (>= 1), after a ``run 0`` that sets the fixes up.
    log : Path, optional
        LAMMPS log of the timed run; given, the run ends with its summary and
        :attr:`Cost.sections` is filled.

    Returns
    -------
    Cost
    """
    nsteps = require_int("nsteps", nsteps, lo=1)
    with BareRun(sc, packing, log=log) as bare:
        bare.chunk(nsteps)
    return bare.cost()


class Timed(observers.Observer):
    """An observer whose hooks are timed: same trigger, same actions; ``seconds`` accumulates their wall time."""

    def __init__(self, inner: observers.Observer):
        self.inner = inner
        self.trigger = inner.trigger
        self.seconds = 0.0

    def act(self, run: VaneRun, sample: Sample) -> str | None:
        t0 = time.perf_counter()
        try:
            return self.inner.act(run, sample)
        finally:
            self.seconds += time.perf_counter() - t0

    def finish(self, status: str) -> None:
        t0 = time.perf_counter()
        self.inner.finish(status)
        self.seconds += time.perf_counter() - t0

    def fail(self, exc: BaseException) -> None:
        self.inner.fail(exc)


class Stopwatch(observers.Observer):
    """The last timed observer: starts the clocks after the first sample, stops them when the run has ended.

    At the first sample (every observer before it has acted) it zeroes the
    other clocks (:attr:`VaneRun.seconds`, the :class:`Timed` observers),
    opens the LAMMPS log if one is given and asks for run summaries.
    """

    def __init__(self, timed: list[Timed], log: Path | None):
        self.timed, self.log = timed, log
        self.start: tuple[float, float, int] | None = None
        self.stop: tuple[float, float, int] | None = None
        self.step = 0

    def act(self, run: VaneRun, sample: Sample) -> None:
        self.step = sample.step
        if self.start is not None:
            return
        for obs in self.timed:
            obs.seconds = 0.0
        run.seconds = dict.fromkeys(run.seconds, 0.0)
        if self.log is not None:
            run.lmp.command(f'log "{self.log}"')
            run.summaries = True
        self.start = (time.perf_counter(), time.process_time(), sample.step)

    def finish(self, status: str) -> None:
        self.stop = (time.perf_counter(), time.process_time(), self.step)


class Beside(observers.Observer):
    """After every sample, one chunk of the same length on a :class:`BareRun` (whose clocks keep its time apart)."""

    def __init__(self, bare: BareRun):
        self.bare = bare

    def act(self, run: VaneRun, sample: Sample) -> None:
        self.bare.chunk(run.nsample)


def emulator_cost(sc: Scene, packing: Packing, out: Path, *, samples: int | None = None, log: Path | None = None,
                  beside: BareRun | None = None, start: Start | None = None) -> Cost:
    """Time the emulator's loop (:func:`vane_dem.dem.run`) on the packing, split by where the time goes.

    Parameters
    ----------
    sc : Scene
    packing : Packing
    out : Path
        The HDF5 record, overwritten.
    samples : int, optional
        Stop after this many samples (>= 2; the first is not timed): the
        record is then the first ``samples`` samples of the scene's full run,
        bit for bit (same drive formula, same checkpoint cadence).
    log : Path, optional
        LAMMPS log of the timed chunks; given, every chunk ends with its
        summary and :attr:`Cost.sections` is filled.
    beside : BareRun, optional
        Runs one chunk after every timed sample, interleaved with the
        emulator's; its time is subtracted from the emulator's span.
    start : Start, optional
        Where the run starts: a checkpoint of the record at ``out`` (a
        modulated run forked from its hold, as a study runs it); by default t = 0.

    Returns
    -------
    Cost
        With :attr:`Cost.parts` filled.
    """
    with Lammps(sc) as lmp:
        run = VaneRun(lmp, sc, Path(out), packing, start or Start())
        run.n_samples = min(run.n_samples, samples or run.n_samples)
        if run.n_samples < 2:
            raise ValueError(f"emulator_cost needs at least two samples; it was given {run.n_samples}")
        timed = [Timed(obs) for obs in observers.standard(run, overwrite=True, progress=False)]
        watch = Stopwatch(timed, log)
        run.observers = [*timed, watch, *([Beside(beside)] if beside is not None else [])]
        bare0 = (beside.wall, beside.cpu) if beside is not None else (0.0, 0.0)
        run.execute()
        if log is not None:
            lmp.command("log none")
        natoms, root = run.n_atoms, lmp.root
    (w0, c0, s0), (w1, c1, s1) = watch.start, watch.stop
    # every bare chunk ran inside the span, after the first sample
    wall = w1 - w0 - (beside.wall - bare0[0] if beside is not None else 0.0)
    cpu = c1 - c0 - (beside.cpu - bare0[1] if beside is not None else 0.0)
    sections = timer_sections(Path(log).read_text()) if log is not None and root else {}
    parts = {"setup": run.seconds["lammps"] - sections.get("loop", 0.0), "thermo": run.seconds["thermo"],
             "row": run.seconds["row"], **{type(obs.inner).__name__: obs.seconds for obs in timed}}
    parts["unaccounted"] = wall - sections.get("loop", 0.0) - sum(parts.values())
    return Cost(wall, cpu, s1 - s0, natoms, sections, parts)
