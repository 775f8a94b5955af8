"""The benchmark baseline: bare LAMMPS on the same packing (:func:`bare_cost`).

What the emulator adds to LAMMPS (the rigid vane, the drive, chunked runs,
the record) is measured against this: ``analysis/bench_dem.py`` prints both.
"""

from __future__ import annotations

import time

from ..errors import require_int
from ..scene import Scene
from .contact import contact_variables
from .packing import Packing
from .profile import Lammps
from .templates import BARE


def bare_cost(sc: Scene, packing: Packing, nsteps: int) -> dict[str, float]:
    """Wall time of a bare LAMMPS run of the same packing (benchmark reference).

    Same atoms, contact model, walls, gravity and timestep; no rigid vane
    (its spheres sit still), no drive, no recording, one ``run``.

    Parameters
    ----------
    sc : Scene
    packing : Packing
    nsteps : int
        Steps timed (>= 1), after a ``run 0`` that sets the fixes up.

    Returns
    -------
    dict
        ``seconds`` (wall), ``steps``, ``atoms``, ``ns_per_atom_step``.
    """
    nsteps = require_int("nsteps", nsteps, lo=1)
    with Lammps(sc) as lmp:
        BARE.run(lmp, {**contact_variables(sc, sc.cell.H), "datafile": str(packing.data_file)})
        lmp.run(0, post=False)
        t0 = time.perf_counter()
        lmp.run(nsteps, pre=False, post=False)
        wall = time.perf_counter() - t0
        natoms = lmp.natoms()
    return {"seconds": wall, "steps": nsteps, "atoms": natoms, "ns_per_atom_step": 1e9 * wall / (nsteps * natoms)}
