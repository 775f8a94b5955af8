"""What turns a run's scene into a record: the study's runner hook.

A runner has two methods:

* ``prepare(scene, *, progress=False)`` -- called once, in the study's own
  process, before any run: returns what every run starts from (the
  :class:`vane_dem.dem.Packing` for LAMMPS) or None;
* ``run(scene, out_path, packing)`` -- writes a *complete* record of
  ``scene`` to ``out_path`` (layout of :class:`vane_dem.storage.RecordWriter`,
  kind ``dem_run``, ``meta["scene"] = scene.to_dict()``) or raises.  A
  runner whose ``stops_early`` is True also takes ``stop=``: a stop rule
  (:class:`vane_dem.study.running.early_stop.DecidedRule`) that ends a modulated run
  once it is decided, its status then ``complete (stopped: ...)``; the
  study gives one where ``[study] decide_every`` > 0 (a runner without it
  runs every segment to its end).  A runner whose ``forks`` is True also
  takes ``fork=`` and ``branch_at=`` (:mod:`vane_dem.dem.fork`): where
  ``[study] fork`` is true a hold keeps its state at the modulation's start
  and the level's modulated runs start from it.

Runs execute in other processes (spawned workers, Dask workers), so a runner
must be picklable: an instance of a module-level class whose fields pickle.
Two optional attributes say what the runner costs: ``fresh_process`` (a run
needs a process of its own, for a runner whose state cannot be set up twice
in one process; default True, :class:`LammpsRunner` does not need it) and ``costly_prepare`` (preparing is worth farming out
to the workers, as pouring a packing is; default True).
:class:`LammpsRunner` is the default; tests drive the whole study with a
synthetic runner that writes records of the fluidity model instead.

What the study reads from a record: the columns ``time`` (s), ``sigma``
(Pa, the applied stress, equal to the drive law at the sample times),
``gamma`` (1); for the CSVs also ``torque_applied`` (N m), ``alpha`` (rad)
and ``gamma_dot`` (1/s); ``meta["scene"]`` (whether the record can be
reused) and, where the run dumped grains (``<out_path stem>.dump``),
``meta["run"]["dt"]`` (s).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from ... import dem
from ... import scene as scene_mod
from ...errors import InputError


@runtime_checkable
class Runner(Protocol):
    """The runner hook of :func:`vane_dem.study.run_study`."""

    def prepare(self, scene: scene_mod.Scene, *, progress: bool = False) -> Any:
        """What every run of ``scene``'s study starts from (or None)."""

    def run(self, scene: scene_mod.Scene, out_path: str | os.PathLike, packing: Any) -> None:
        """Write a complete record of ``scene`` to ``out_path``, or raise."""


def fresh_process(runner: Runner) -> bool:
    """Whether each run needs a fresh worker process (the default: yes)."""
    return bool(getattr(runner, "fresh_process", True))


def stops_early(runner: Runner) -> bool:
    """Whether the runner's ``run`` takes ``stop=`` (a run ended once decided; default: no)."""
    return bool(getattr(runner, "stops_early", False))


def forks(runner: Runner) -> bool:
    """Whether the runner's ``run`` takes ``fork=`` and ``branch_at=`` (runs started from a hold; default: no)."""
    return bool(getattr(runner, "forks", False))


def costly_prepare(runner: Runner) -> bool:
    """Whether preparing goes to the workers, in parallel (the default: yes)."""
    return bool(getattr(runner, "costly_prepare", True))


@dataclass(frozen=True)
class LammpsRunner:
    """The DEM: :func:`vane_dem.dem.prepare` once, :func:`vane_dem.dem.run` per run (one rank per process)."""

    # one worker runs many instances in turn, as a Dask worker does (MPI is initialised once
    # per process; each run opens and closes its own LAMMPS): a fresh process per run cost
    # 2-4 s of start-up each (analysis/bench_throughput/letter.txt, pool against Dask at 1 worker)
    fresh_process = False
    costly_prepare = True  # pouring and settling a packing takes as long as a run
    stops_early = True
    forks = True

    def prepare(self, scene: scene_mod.Scene, *, progress: bool = False):
        """Pour, settle and place the vane (cached by content and seed); the :class:`vane_dem.dem.Packing`."""
        return dem.prepare(scene, progress=progress)

    def run(self, scene: scene_mod.Scene, out_path: str | os.PathLike, packing, *, stop=None,
            fork: dem.Fork | None = None, branch_at: int = 0) -> None:
        """One LAMMPS run recorded to ``out_path``; raises on failure.

        What is there is continued where it can be -- an interrupted run of
        ``scene`` from its checkpoint, a complete shorter run of it (a study
        lengthening an undecided run) from its final checkpoint -- and
        replaced otherwise.  The final checkpoint is kept, so that the study
        can lengthen the run later.  ``stop`` (a
        :class:`vane_dem.dem.observers.StopRule`) ends it once decided; such a
        record keeps no final checkpoint (it is not lengthened: it is decided).
        A run that would start from t = 0 starts from ``fork`` instead where
        it can (:func:`vane_dem.dem.fork_record`: a modulated run from its
        hold's branch); ``branch_at`` > 0 keeps the checkpoint after that
        sample as the record's branch (a hold, for its modulated runs).
        """
        try:
            resume = dem.resume_plan(scene, out_path, packing)[0] == "resume"
        except InputError:  # another scene or packing, or a shorter run that cannot be extended: start again
            resume = False
        if not resume and fork is not None:
            resume = dem.fork_record(scene, out_path, fork, packing) is None
        dem.run(scene, out_path, overwrite=not resume, resume=resume, packing=packing, keep_checkpoint=True, stop=stop,
                branch_at=branch_at)
