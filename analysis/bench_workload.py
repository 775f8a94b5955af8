"""The studies' own workload: a whole modulated run as a study makes it, against bare LAMMPS of the same physics.

Usage::

    python analysis/bench_workload.py [SCENE] [--repeats 3] [--periods 8] [--freq 40] [--sigma-Y 11.1]

The run is the study's own (:func:`vane_dem.study.plan_runs` of the scene's
``[study]`` table, its first level resolved at ``--sigma-Y`` Pa, the point at
``--freq`` Hz with the smallest delta), ``--periods`` periods of modulation
long: its scene (run skin, checkpoint cadence, sampling) is the study's. Its
hold runs once first, keeping its branch at the modulation's start, as in a
study with ``fork = true``. Each repeat then times, interleaved:

* **emulator**: what a study's worker does for that run
  (:class:`vane_dem.study.running.runner.LammpsRunner`: the fork from the hold's
  branch, then :func:`vane_dem.dem.run` -- LAMMPS in chunks of one sample,
  the thermo read back and the row built every sample, the HDF5 record,
  checkpoints at the study's cadence, guards), from the call to its return;
* **bare**: one LAMMPS instance of the same physics from the same branch:
  the same restart and rigid-body file, contact model, walls, gravity, the
  rigid vane driven by the same Atwood torque formula (the modulation's
  piece, :func:`vane_dem.dem.drive.torque_piece`), the same thermo output
  every sample (``record.in``), in ONE ``run`` command; no Python between
  samples, no record, no checkpoint; from the instance's creation to the
  end of the run.

Both start LAMMPS, read the branch and define the vane; the difference is
the emulator's layer. It prints each repeat's times and both final vane
angles (the same to round-off: each checkpoint's re-setup moves it), the
median of the per-repeat emulator/bare wall-time ratios (target <= 1.10)
and where the time goes. Medians and ratios only: the machine is shared.
"""

from __future__ import annotations

import argparse
import math
import statistics
import tempfile
import time
from dataclasses import asdict
from pathlib import Path

import outputs
from baseline import SECTIONS, Cost, emulator_cost, timer_sections
from bench_dem import PARTS
from vane_dem import dem, scene, storage, study
from vane_dem.dem import drive
from vane_dem.dem.checkpoint import Start, read_checkpoint
from vane_dem.dem.driven import VaneRun
from vane_dem.dem.fork import Fork
from vane_dem.dem.profile import Lammps
from vane_dem.study.specify.plan import CREEP, MODULATED, fork_sample, lengthen
from vane_dem.study.running.runner import LammpsRunner
from vane_dem.study.specify.spec import resolve


def workload(name: str, sigma_Y: float, freq: float, periods: float):
    """The study's hold and modulated run at its first level, ``periods`` periods at ``freq`` Hz; the spec."""
    sc, spec = study.load_study(name)
    spec = resolve(spec, sigma_Y)
    runs = study.plan_runs(sc, spec)
    s0 = min(r.sigma0 for r in runs if r.role == CREEP)
    hold = next(r for r in runs if r.role == CREEP and r.sigma0 == s0)
    mods = [r for r in runs if r.role == MODULATED and r.sigma0 == s0 and r.freq == freq]
    if not mods:
        raise SystemExit(f"no point at {freq:g} Hz in scene {name!r}")
    mod = lengthen(min(mods, key=lambda r: r.delta), spec, periods / freq)
    return hold, mod, spec


def emulator(runner: LammpsRunner, mod, packing, fork: Fork, out: Path) -> float:
    """Wall time of the study's worker running ``mod`` forked from its hold, s (the record at ``out``)."""
    for p in (out, *out.parent.glob(f"{out.name}.*")):
        storage.remove_tree(p) if p.is_dir() else storage.remove_file(p)
    t0 = time.perf_counter()
    runner.run(mod.scene, out, packing, fork=fork)
    return time.perf_counter() - t0


def bare(sc: scene.Scene, packing, start: Start, out: Path, log: Path | None = None) -> tuple[float, float, dict]:
    """One LAMMPS run of ``sc`` from ``start`` in a single ``run`` command: wall time (s), final angle (rad), timer.

    Given a ``log``, the run ends with its summary there and the timer
    sections (:func:`baseline.timer_sections`) are returned; else ``{}``.
    """
    t0 = time.perf_counter()
    with Lammps(sc) as lmp:
        vr = VaneRun(lmp, sc, out, packing, start)
        steps = (vr.n_samples - vr.done) * vr.nsample
        # the drive's formula over the whole modulation, as the emulator's chunks use it piece by piece
        t_lo, t_hi = start.time, start.time + steps * vr.dt
        piece = drive.torque_piece(sc, t_lo, t_hi)
        for name, formula in VaneRun._drive_force(piece, vr.start).items():
            lmp.command(f'variable {name} equal "{formula.text}"')
        if log is not None:
            lmp.command(f'log "{log}"')
        lmp.run(steps, pre=True, post=log is not None)
        if log is not None:
            lmp.command("log none")
        th = lmp.thermo()
        # one unwrap over the whole run: a creeping vane turns far less than pi in it
        raw = math.atan2(th["v_ay"], th["v_ax"])
        alpha = vr.alpha + (raw - vr.prev_raw + math.pi) % (2 * math.pi) - math.pi
    return time.perf_counter() - t0, alpha, timer_sections(log.read_text()) if log is not None else {}


def breakdown(sc: scene.Scene, packing, fork: Fork, tmp: Path) -> tuple[dict, Cost]:
    """Where the time goes: the bare run's timer, and the emulator's loop split by part (one forked run each)."""
    out = tmp / "parts.h5"
    if dem.fork_record(sc, out, fork, packing) is not None:
        raise SystemExit("the modulated run cannot fork from its hold")
    start = Start.from_checkpoint(out, read_checkpoint(out))
    _, _, sections = bare(sc, packing, start, tmp / "bare_parts.h5", log=tmp / "bare.log")
    emu = emulator_cost(sc, packing, out, log=tmp / "emu.log", start=start)
    return sections, emu


def breakdown_table(sections: dict, emu: Cost, nsample: int) -> list[str]:
    """The breakdown as markdown rows: ms per step of each part, and its share of the bare run's loop time."""
    ref = sections["loop"] / sections["steps"]
    rows = ["| part | bare, ms/step | emulator, ms/step | emulator - bare, % of bare |", "|---|---|---|---|"]

    def row(label, b, e):
        rows.append(f"| {label} | {'' if b is None else f'{1e3 * b:.4f}'} | {1e3 * e:.4f} | "
                    f"{100 * (e - (b or 0.0)) / ref:+.2f} |")

    for sec in (*SECTIONS, "loop"):
        row(f"LAMMPS {sec if sec != 'loop' else 'loop total'}", sections[sec] / sections["steps"],
            emu.sections[sec] / emu.steps)
    for key, what in PARTS.items():
        row(what, None, emu.parts.get(key, 0.0) / emu.steps)
    row("wall (emulator from its second sample)", ref, emu.seconds / emu.steps)
    rows.append(f"\nneighbour-list builds: bare {sections['neighbor_builds']:.0f} over {sections['steps']:.0f} steps, "
                f"emulator {emu.sections['neighbor_builds']:.0f} over {emu.steps} ({nsample} steps a sample)")
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", nargs="?", default="letter")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--periods", type=float, default=8.0)
    ap.add_argument("--freq", type=float, default=40.0)
    ap.add_argument("--sigma-Y", type=float, default=11.1, help="the replica's sigma_Y the levels are set from, Pa")
    ap.add_argument("--out", default=None, help="folder for results.json and table.md (default: print only)")
    args = ap.parse_args(argv)

    hold, mod, spec = workload(args.scene, args.sigma_Y, args.freq, args.periods)
    packing = dem.prepare(hold.scene, progress=True)
    runner = LammpsRunner()
    emu_s, bare_s, ratios = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        hold_path = tmp / f"{hold.name}.h5"
        n = fork_sample(mod, spec)
        t0 = time.perf_counter()
        runner.run(hold.scene, hold_path, packing, branch_at=n)
        print(f"hold {hold.name}: {time.perf_counter() - t0:.1f} s (once; its branch at sample {n})", flush=True)
        fork = Fork(str(hold_path), n)
        # the bare run starts where the emulator's does: the branch, as fork_record lays it out for a record
        seed = tmp / "bare_start.h5"
        if dem.fork_record(mod.scene, seed, fork, packing) is not None:
            raise SystemExit("the modulated run cannot fork from its hold")
        start = Start.from_checkpoint(seed, read_checkpoint(seed))
        out = tmp / f"{mod.name}.h5"
        for k in range(args.repeats):  # interleaved, alternating which goes first
            order = ("emulator", "bare") if k % 2 == 0 else ("bare", "emulator")
            got = {}
            for which in order:
                if which == "emulator":
                    got[which] = emulator(runner, mod, packing, fork, out)
                else:
                    got[which], alpha_bare, _ = bare(mod.scene, packing, start, tmp / "bare.h5")
            rec = storage.read_record(out)
            alpha_emu = float(rec["alpha"][-1])
            emu_s.append(got["emulator"])
            bare_s.append(got["bare"])
            ratios.append(got["emulator"] / got["bare"])
            print(f"repeat {k + 1}: emulator {got['emulator']:.2f} s, bare {got['bare']:.2f} s, ratio "
                  f"{ratios[-1]:.3f}; final angle emulator {alpha_emu:.9g}, bare {alpha_bare:.9g} rad", flush=True)
        sc = mod.scene
        n_samples = len(rec)
        sections, emu = breakdown(sc, packing, fork, tmp)
    summary = {
        "scene": args.scene, "run": mod.name, "hold": hold.name, "periods": args.periods, "freq_Hz": args.freq,
        "sigma_Y_Pa": args.sigma_Y, "samples": n_samples, "forked_samples": n, "steps_per_sample": scene.sample_steps(sc),
        "checkpoint_samples": sc.checkpoint_samples, "run_skin": sc.numerics.run_skin,
        "tangential": sc.grains.tangential, "repeats": args.repeats,
        "emulator_s": emu_s, "bare_s": bare_s, "ratios": ratios, "median_ratio": statistics.median(ratios),
        "breakdown": {"bare_sections_s": sections, "emulator": asdict(emu)},
        "units": {"emulator_s": "s", "bare_s": "s", "freq_Hz": "Hz", "sigma_Y_Pa": "Pa", "breakdown": "s"},
    }
    table = "\n".join([
        f"# The study's workload: {mod.name} of scene {args.scene} ({args.periods:g} periods at {args.freq:g} Hz, "
        f"forked at sample {n} of its hold; {n_samples} samples of {scene.sample_steps(sc)} steps, "
        f"a checkpoint every {sc.checkpoint_samples} samples; `grains.tangential = {sc.grains.tangential}`)",
        "",
        "| repeat | emulator (study worker), s | bare LAMMPS, one run, s | ratio |",
        "|---|---|---|---|",
        *(f"| {k + 1} | {e:.2f} | {b:.2f} | {r:.3f} |" for k, (e, b, r) in enumerate(zip(emu_s, bare_s, ratios))),
        "",
        f"median emulator/bare ratio: {statistics.median(ratios):.3f} over {len(ratios)} repeats (target <= 1.10)",
        "",
        "Where the time goes (one more forked run of each, LAMMPS's timer from its run summaries; the emulator's "
        "loop from the end of its first sample, as `analysis/bench_dem.py` times it):",
        "",
        *breakdown_table(sections, emu, scene.sample_steps(sc)),
        "",
    ])
    if args.out:
        outputs.write(Path(args.out), summary, table, settings=vars(args), scene=args.scene)
    else:
        print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
