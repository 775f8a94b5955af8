"""Cost of the DEM emulator against a bare LAMMPS run, and its MPI speed-up.

Usage::

    python analysis/bench_dem.py [SCENE] [--steps N] [--repeats K]
    python analysis/bench_dem.py --mpi --grains 20000 [--ranks 2] [--steps N]

The first form prints, side by side in one process, the cost per atom-step
of ``dem.run`` (rigid vane, Atwood drive, chunked runs, HDF5 recording)
and of a bare LAMMPS run of the same packing (contacts, walls, gravity,
integration only), K interleaved repeats; target ratio <= 1.25.

The second form prepares (once, cached) a scene with the given number of
grains, then times the emulator under ``mpiexec -n 1`` and ``-n R`` (the
venv's mpiexec) and prints the speed-up; target >= 1.7 for 2 ranks on
>= 20,000 grains.  Preparing 20,000 grains takes a long time on one core.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from vane_dem import scene, storage
from vane_dem import dem


def _emulator_cost(sc, packing, out):
    dem.run(sc, out, packing=packing, overwrite=True)
    rec = storage.read_record(out)
    steps = rec["step"]
    natoms = packing.stats["n_grains"] + packing.stats["vane_spheres"]
    # from the end of the first chunk (setup excluded) to the last
    ns = 1e9 * (rec["wall_time"][-1] - rec["wall_time"][0]) / ((steps[-1] - steps[0]) * natoms)
    return ns, int(steps[-1] - steps[0]), natoms


def bench_serial(name: str, nsteps: int, repeats: int) -> None:
    sc = scene.load_scene(name)
    dt = scene.timestep(sc)
    nsample = max(1, round(sc.sampling.interval / dt))
    dur = (math.ceil(nsteps / nsample) + 1) * nsample * dt
    sc = scene.with_overrides(sc, {"protocol.ramp_rate": float("inf"), "protocol.t_w": dur,
                                   "protocol.modulation_time": 0.0})
    packing = dem.prepare(sc, progress=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(repeats):
            bare = dem.bare_cost(sc, packing, nsteps)
            emu, steps, natoms = _emulator_cost(sc, packing, Path(tmp) / "bench.h5")
            rows.append((bare["ns_per_atom_step"], emu))
            print(f"repeat {k + 1}: bare {bare['ns_per_atom_step']:7.1f} ns/atom-step   "
                  f"emulator {emu:7.1f} ns/atom-step   ratio {emu / bare['ns_per_atom_step']:.3f}", flush=True)
    b, e = np.median(np.array(rows), axis=0)
    print()
    print(f"scene {name}: {natoms} atoms, {nsteps} steps per bare run, {steps} timed emulator steps "
          f"(chunks of {nsample})")
    print(f"{'':24s}{'ns/atom-step':>14s}")
    print(f"{'bare LAMMPS':24s}{b:14.1f}")
    print(f"{'emulator (dem.run)':24s}{e:14.1f}")
    print(f"{'ratio (target <= 1.25)':24s}{e / b:14.3f}")


def _mpi_child(name_json: str, out: str) -> None:
    over = json.loads(name_json)
    sc = scene.load_scene(over.pop("_scene"), over)
    dem.run(sc, out, overwrite=True)


def bench_mpi(name: str, grains: int, ranks: int, nsteps: int) -> None:
    sc = scene.load_scene(name)
    # a wider cell keeps the shape: R scales with sqrt(N) at fixed fill height
    scale = math.sqrt(grains / sc.n_grains)
    # a taller box leaves the random insertion room for exactly `grains` grains
    over = {"_scene": name, "grains.count": grains, "cell.R": sc.cell.R * scale, "cell.H": sc.cell.H * 1.3,
            "protocol.ramp_rate": float("inf"), "protocol.modulation_time": 0.0}
    dt = scene.timestep(sc)
    over["protocol.t_w"] = nsteps * dt
    big = scene.load_scene(name, {k: v for k, v in over.items() if k != "_scene"})
    dem.prepare(big, progress=True)
    mpiexec = Path(sys.executable).parent / "mpiexec"
    times = {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in (1, ranks):
            out = Path(tmp) / f"mpi{n}.h5"
            cmd = [str(mpiexec), "-n", str(n), sys.executable, __file__, "--child", json.dumps(over), str(out)]
            subprocess.run(cmd, check=True, env=os.environ.copy())
            rec = storage.read_record(out)
            times[n] = (rec["wall_time"][-1] - rec["wall_time"][0]) / (rec["step"][-1] - rec["step"][0])
            print(f"{n} rank(s): {1e3 * times[n]:.2f} ms/step, final gamma {rec['gamma'][-1]:.4g}", flush=True)
    print(f"\n{big.n_grains} grains: speed-up of {ranks} ranks = {times[1] / times[ranks]:.2f} (target >= 1.7)")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scene", nargs="?", default="default")
    p.add_argument("--steps", type=int, default=5000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--mpi", action="store_true")
    p.add_argument("--grains", type=int, default=20000)
    p.add_argument("--ranks", type=int, default=2)
    p.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    a = p.parse_args()
    if a.child:
        _mpi_child(*a.child)
    elif a.mpi:
        bench_mpi(a.scene, a.grains, a.ranks, a.steps)
    else:
        bench_serial(a.scene, a.steps, a.repeats)


if __name__ == "__main__":
    main()
