"""The DEM vane rheometer: the one layer that talks to LAMMPS.

Public entry points (SI units throughout):

* :func:`prepare` -- pour, settle and place the vane; cached by content and seed;
* :func:`run` -- the Atwood-driven run, recorded to HDF5, resumable;
* :func:`resume_plan`, :func:`checkpoint_dir` -- what a resume will do;
* :func:`bare_cost` -- a bare LAMMPS run of the same packing (benchmark baseline);
* :mod:`~vane_dem.dem.drive` -- the Atwood drive law (torque from mass and buoyancy).
"""

from . import drive
from .engine import (
    COLUMNS,
    Packing,
    bare_cost,
    cache_dir,
    cached_packing,
    checkpoint_dir,
    mpi_rank,
    prepare,
    provenance,
    read_checkpoint,
    resume_plan,
    run,
)

__all__ = ["COLUMNS", "Packing", "bare_cost", "cache_dir", "cached_packing", "checkpoint_dir", "drive", "mpi_rank",
           "prepare", "provenance", "read_checkpoint", "resume_plan", "run"]
