"""The DEM vane rheometer: the one layer that talks to LAMMPS.

Python API (SI units throughout)::

    >>> from vane_dem import scene, dem
    >>> sc = scene.load_scene("default", overrides={"protocol.sigma0": 5.0})
    >>> packing = dem.prepare(sc)          # cached by content and seed
    >>> dem.run(sc, "run.h5", progress=True)

* creep hold: ``protocol.modulation_time = 0`` (ramp, then hold ``t_w``);
* threshold search: ``protocol.ramp_rate`` finite, ``sigma0`` above the
  expected threshold, ``t_w = 0``, ``modulation_time = 0`` and
  ``protocol.stop_strain`` e.g. 0.05; then
  :func:`vane_dem.measure.threshold.threshold_stress` on the record.

Public entry points:

* :func:`prepare` -- pour, settle and place the vane; cached by content and seed;
* :func:`run` -- the Atwood-driven run, recorded to HDF5, resumable;
* :func:`resume_plan`, :func:`checkpoint_dir`, :func:`read_checkpoint` -- what a resume will do;
  :func:`extends` -- whether a record can be extended to a longer run;
* :class:`Fork`, :func:`fork_record` -- start a run from another record's kept
  branch (a study's modulated runs from their hold, :mod:`~vane_dem.dem.fork`);
* :func:`contact_variables` -- the scene's contact model as LAMMPS variables;
* :mod:`~vane_dem.dem.drive` -- the Atwood drive law (torque from mass and buoyancy).

Layout, one job per module:

* :mod:`~vane_dem.dem.profile` -- how LAMMPS is launched here (libmpi, ranks,
  versions) and the instance wrapper that turns its errors into advice;
* :mod:`~vane_dem.dem.templates` -- what each input file needs and yields
  (one checked :class:`~vane_dem.dem.templates.Stage` per file);
* :mod:`~vane_dem.dem.contact` -- the contact-model variables;
* :mod:`~vane_dem.dem.packing` -- preparation and the packing cache;
* :mod:`~vane_dem.dem.checkpoint` -- checkpoints, resume, where a run starts;
* :mod:`~vane_dem.dem.fork` -- a run started from another run's kept checkpoint;
* :mod:`~vane_dem.dem.driven` and :mod:`~vane_dem.dem.observers` -- the driven
  run and what acts after each sample (record, guards, progress, stop,
  checkpoints).
"""

from . import drive
from .checkpoint import checkpoint_dir, extends, read_checkpoint, resume_plan
from .contact import contact_variables
from .fork import Fork, fork_record
from .observers import COLUMNS
from .packing import Packing, cache_dir, cached_packing, prepare
from .profile import mpi_rank
from .driven import run

__all__ = ["COLUMNS", "Fork", "Packing", "cache_dir", "cached_packing", "checkpoint_dir", "contact_variables", "drive",
           "extends", "fork_record", "mpi_rank", "prepare", "read_checkpoint", "resume_plan", "run"]
