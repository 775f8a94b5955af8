"""Cost of the DEM emulator against a bare LAMMPS run, where it goes, and its MPI speed-up.

Usage::

    python analysis/bench_dem.py [SCENE] [--steps N] [--repeats K] [--step-load | --modulated] [--json OUT.json]
    python analysis/bench_dem.py --mpi --grains 20000 [--ranks 2] [--steps N]

The first form times, in one process, the first ``N / steps_per_sample + 1``
samples of the scene's own run (:func:`baseline.emulator_cost`:
rigid vane, Atwood drive with the scene's torque formula, chunked runs, HDF5
record, checkpoints at the scene's cadence; the first sample is not timed)
and a bare LAMMPS instance of the same packing
(:class:`baseline.BareRun`: contacts, walls, gravity,
integration only) that runs one chunk of the same length after every sample
of the emulator: interleaved chunk by chunk, both see the same load on a
shared machine.  The bare cost is its LAMMPS loop time, what one long
``run`` costs.  K repeats, each a fresh pair of instances.  It prints every
repeat, then the breakdown (medians over the repeats): LAMMPS's timer
sections of both, and the emulator's time outside the LAMMPS loop (the run
commands' setup, the thermo read-back, the row, each observer), in ms per
step and, for the emulator, per sample.  Its last line is the median of the
per-repeat wall-time ratios.  Target <= 1.10.  ``--step-load`` replaces the
scene's protocol by a load at sigma0 held from t = 0, as the first version
of this benchmark did: the torque formula is then a constant.  The first
samples of the scene's own run are its ramp; ``--modulated`` loads at sigma0
and modulates from t = 0, the phase where a study's runs spend their steps
and the drive's longest formula.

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
from dataclasses import asdict
from pathlib import Path

import numpy as np

from baseline import SECTIONS, BareRun, emulator_cost
from vane_dem import scene, storage
from vane_dem import dem

#: the emulator's time outside the LAMMPS loop (keys of Cost.parts) and what each is
PARTS = {
    "setup": "run commands less loop: setup, first thermo, summary",
    "thermo": "thermo read-back (last_thermo)",
    "row": "row built (angle unwrapped, strain, immersion)",
    "Recorder": "HDF5 record (buffered append, flush, close)",
    "Guards": "guards (finite values, runaway, atom count)",
    "Progress": "progress bar (disabled here)",
    "StopWhen": "stop rules (the strain stop, a study's decided or rest rule), where set",
    "Checkpointer": "checkpoints (write_restart, body re-read, json)",
    "unaccounted": "the rest of the wall time",
}


def _repeat(sc, packing, samples, k, tmp):
    """One emulator run with a bare instance beside it, a bare chunk after each sample: (bare, emulator) Cost."""
    with BareRun(sc, packing, log=tmp / f"bare{k}.log") as bare:
        emu = emulator_cost(sc, packing, tmp / "bench.h5", samples=samples, log=tmp / f"emu{k}.log", beside=bare)
    return bare.cost(), emu


def _breakdown(bare, emu, nsample):
    """Print the median breakdown, ms per step (bare, emulator), emulator ms per sample, share of bare."""
    def med(costs, get):
        return float(np.median([1e3 * get(c) / c.steps for c in costs]))

    ref = med(bare, lambda c: c.seconds)
    print(f"{'':56s}{'bare':>9s}{'emulator':>10s}{'emulator':>10s}{'diff':>8s}")
    print(f"{'':56s}{'ms/step':>9s}{'ms/step':>10s}{'ms/sample':>10s}{'% bare':>8s}")

    def line(label, b, e):
        bt = f"{b:9.4f}" if b is not None else f"{'':9s}"
        print(f"{label:56s}{bt}{e:10.4f}{e * nsample:10.3f}{100 * (e - (b or 0.0)) / ref:+8.2f}")

    print("LAMMPS loop (timer sections)")
    for s in (*SECTIONS, "loop"):
        line(f"  {s if s != 'loop' else 'loop total'}", med(bare, lambda c: c.sections[s]),
             med(emu, lambda c: c.sections[s]))
    print("emulator outside the LAMMPS loop")
    for key, what in PARTS.items():
        line(f"  {what}", None, med(emu, lambda c: c.parts.get(key, 0.0)))
    print("total")
    line("  wall", ref, med(emu, lambda c: c.seconds))
    line("  CPU (this process)", med(bare, lambda c: c.cpu_seconds), med(emu, lambda c: c.cpu_seconds))
    nb = np.median([c.sections["neighbor_builds"] for c in bare])
    ne = np.median([c.sections["neighbor_builds"] for c in emu])
    print(f"neighbour-list builds in the loop: bare {nb:.0f}, emulator {ne:.0f}")
    restart = med(bare, lambda c: c.parts["setup"])
    print(f"bare's own price of a chunk (run N pre no post no, left out of its cost): {restart * nsample:.3f} ms, "
          f"{100 * restart / ref:.2f} % of bare")


def step_load(sc: scene.Scene) -> scene.Scene:
    """The scene loaded at sigma0 from t = 0 and held for its whole duration (a constant torque formula).

    What this benchmark ran before issue 12; it leaves out the cost of the
    scene's ramp-and-modulation formula (evaluated twice a step).  The
    duration, hence the checkpoint cadence, is the scene's.
    """
    return scene.with_overrides(sc, {"protocol.ramp_rate": float("inf"), "protocol.t_w": sc.duration,
                                     "protocol.modulation_time": 0.0})


def modulated_load(sc: scene.Scene) -> scene.Scene:
    """The scene loaded at sigma0 and modulated from t = 0 for its whole duration.

    The first samples of the scene's own run are its ramp; this times the
    phase a modulated study spends its runs in, with the drive's longest
    formula (:func:`vane_dem.dem.drive.torque_piece`).
    """
    return scene.with_overrides(sc, {"protocol.ramp_rate": float("inf"), "protocol.t_w": 0.0,
                                     "protocol.modulation_time": sc.duration})


def bench_serial(name: str, nsteps: int, repeats: int, json_out: str | None = None, constant: bool = False,
                 modulated: bool = False) -> None:
    sc = scene.load_scene(name)
    sc = step_load(sc) if constant else modulated_load(sc) if modulated else sc
    packing = dem.prepare(sc, progress=True)
    nsample = max(1, round(sc.sampling.interval / scene.timestep(sc)))
    # the first samples of the scene's own run: its drive formula, its checkpoint cadence
    samples = math.ceil(nsteps / nsample) + 1
    bare, emu = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(repeats):
            b, e = _repeat(sc, packing, samples, k, Path(tmp))
            bare.append(b)
            emu.append(e)
            print(f"repeat {k + 1}: bare {b.ns_per_atom_step:7.1f} ns/atom-step   emulator {e.ns_per_atom_step:7.1f} "
                  f"ns/atom-step   ratio {e.seconds / e.steps / (b.seconds / b.steps):.3f}   "
                  f"(CPU time: {e.cpu_seconds / e.steps / (b.cpu_seconds / b.steps):.3f})", flush=True)
    ratios = [e.seconds / e.steps / (b.seconds / b.steps) for b, e in zip(bare, emu)]
    cpu = [e.cpu_seconds / e.steps / (b.cpu_seconds / b.steps) for b, e in zip(bare, emu)]
    e0 = emu[0]
    print()
    print(f"scene {name}: {e0.atoms} atoms, {e0.steps} timed emulator steps and {bare[0].steps} bare steps per "
          f"repeat (chunks of {nsample}, a checkpoint every {sc.checkpoint_samples} samples)")
    _breakdown(bare, emu, nsample)
    print(f"ns/atom-step (median): bare {np.median([c.ns_per_atom_step for c in bare]):.1f}, "
          f"emulator {np.median([c.ns_per_atom_step for c in emu]):.1f}")
    print("wall-time ratios: " + ", ".join(f"{r:.3f}" for r in ratios))
    print("CPU-time ratios:  " + ", ".join(f"{r:.3f}" for r in cpu) + f" (median {np.median(cpu):.3f})")
    if json_out:
        storage.write_json(json_out, {
            "scene": name, "steps_per_sample": nsample, "checkpoint_samples": sc.checkpoint_samples,
            "repeats": [{"bare": asdict(b), "emulator": asdict(e)} for b, e in zip(bare, emu)],
            "wall_ratios": ratios, "cpu_ratios": cpu})
    print(f"median emulator/bare ratio: {np.median(ratios):.3f} over {len(ratios)} repeats")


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
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--mpi", action="store_true")
    p.add_argument("--grains", type=int, default=20000)
    p.add_argument("--ranks", type=int, default=2)
    p.add_argument("--json", help="also write every repeat's costs (seconds, sections, parts) to this JSON file")
    p.add_argument("--step-load", action="store_true",
                   help="load at sigma0 from t = 0 and hold (a constant torque formula) instead of the scene's protocol")
    p.add_argument("--modulated", action="store_true",
                   help="load at sigma0 and modulate from t = 0 instead of the scene's protocol (whose first samples "
                        "are its ramp)")
    p.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    a = p.parse_args()
    if a.child:
        _mpi_child(*a.child)
    elif a.mpi:
        bench_mpi(a.scene, a.grains, a.ranks, a.steps)
    else:
        bench_serial(a.scene, a.steps, a.repeats, a.json, a.step_load, a.modulated)


if __name__ == "__main__":
    main()
