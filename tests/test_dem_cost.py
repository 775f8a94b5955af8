"""The cost measurements (analysis/baseline.py) and the removals of per-step work they led to."""

import re

import numpy as np
import pytest

from vane_dem import scene, storage
from vane_dem import dem
from vane_dem.dem import observers, templates
from vane_dem.dem.checkpoint import Start
from vane_dem.dem.driven import Sample, VaneRun
from vane_dem.dem.profile import Lammps

import baseline

REFERENCE = re.compile(r"\$\{(\w+)\}|\bv_(\w+)")

SUMMARY = """Loop time of {loop} on 1 procs for {steps} steps with 528 atoms

MPI task timing breakdown:
Section |  min time  |  avg time  |  max time  |%varavg| %total
---------------------------------------------------------------
Pair    | 0.049845   | {pair}   | 0.049845   |   0.0 | 67.55
Neigh   | 0          | 0          | 0          |   0.0 |  0.00
Comm    | 7.0732e-05 | 7.0732e-05 | 7.0732e-05 |   0.0 |  0.10
Output  | 9.9612e-05 | 9.9612e-05 | 9.9612e-05 |   0.0 |  0.14
Modify  | 0.023063   | 0.023063   | 0.023063   |   0.0 | 31.26
Other   |            | 0.0007076  |            |       |  0.96

Total # of neighbors = 1725
Neighbor list builds = {builds}
Dangerous builds = 0
"""


def test_timer_sections_sum_the_run_summaries():
    text = ("   Step  Time\n  272 0.0005\n" + SUMMARY.format(loop=0.07, steps=272, pair=0.05, builds=2)
            + "write_restart x\n" + SUMMARY.format(loop=0.08, steps=300, pair=0.06, builds=1))
    s = baseline.timer_sections(text)
    assert s["runs"] == 2 and s["steps"] == 572 and s["neighbor_builds"] == 3
    assert s["loop"] == pytest.approx(0.15) and s["Pair"] == pytest.approx(0.11)
    assert s["Modify"] == pytest.approx(2 * 0.023063) and s["Other"] == pytest.approx(2 * 0.0007076)
    assert set(baseline.SECTIONS) <= set(s)


def test_bare_stage_declares_what_its_parts_read():
    reads = set()
    for part in baseline.BARE.parts:
        if isinstance(part, templates.File):
            reads |= templates.file_contract(part.name)[0]
        else:
            reads |= {a or b for a, b in REFERENCE.findall(part)}
    assert baseline.BARE.reads == reads


def test_cost_units():
    c = baseline.Cost(seconds=2.0, cpu_seconds=1.0, steps=1000, atoms=500)
    assert c.ms_per_step == pytest.approx(2.0)
    assert c.ns_per_atom_step == pytest.approx(4000.0)
    assert c.cpu_ns_per_atom_step == pytest.approx(2000.0)


def _short(**over):
    return scene.load_scene("tiny", {"protocol.t_w": 0.003, **over})


@pytest.mark.lammps
def test_emulator_cost_accounts_for_its_span_and_records_what_run_records(tmp_path):
    sc = _short(**{"numerics.checkpoint_interval": 0.001})
    packing = dem.prepare(sc)
    ref = storage.read_record(dem.run(sc, tmp_path / "ref.h5", packing=packing))
    n = len(ref) - 1  # the first n samples of the run
    with baseline.BareRun(sc, packing, log=tmp_path / "bare.log") as bare:
        emu = baseline.emulator_cost(sc, packing, tmp_path / "emu.h5", samples=n, log=tmp_path / "emu.log",
                                     beside=bare)
    b = bare.cost()
    rec = storage.read_record(tmp_path / "emu.h5")
    nsample = rec.meta["run"]["steps_per_sample"]
    assert len(rec) == n
    # the timed span: from the end of the first sample to the end; the bare ran one chunk after every sample
    assert emu.steps == (n - 1) * nsample and b.steps == n * nsample
    # one LAMMPS run per sample, and a setup (run 0, no steps) before each checkpoint's write_restart
    checkpoints = sum(1 for k in range(2, n) if k % sc.checkpoint_samples == 0)
    assert checkpoints >= 1
    assert emu.sections["steps"] == emu.steps and emu.sections["runs"] == n - 1 + checkpoints
    assert b.sections["steps"] == b.steps and b.seconds == pytest.approx(b.sections["loop"])
    assert emu.atoms == b.atoms == packing.stats["n_grains"] + packing.stats["vane_spheres"]
    assert {"setup", "thermo", "row", "Recorder", "Guards", "Checkpointer", "unaccounted"} <= set(emu.parts)
    # what the parts name is nearly all of the span (the rest: the loop over observers, the clock reads)
    named = emu.sections["loop"] + sum(v for k, v in emu.parts.items() if k != "unaccounted")
    assert named == pytest.approx(emu.seconds, rel=0.05)
    assert emu.parts["Checkpointer"] > 0 and emu.parts["Recorder"] > 0
    # instrumentation and run summaries leave the dynamics alone: the run's first n samples, bit for bit
    assert rec.status == ref.status == "complete"
    for k in ref.timeseries:
        if k != "wall_time":
            np.testing.assert_array_equal(rec[k], ref[k][:n], err_msg=k)


@pytest.mark.lammps
def test_bare_cost_times_one_run(tmp_path):
    sc = _short()
    c = baseline.bare_cost(sc, dem.prepare(sc), 50, log=tmp_path / "bare.log")
    assert c.steps == 50 and c.sections["runs"] == 1 and c.sections["steps"] == 50
    assert c.seconds > 0 and c.parts["setup"] >= 0
    assert baseline.bare_cost(sc, dem.prepare(sc), 20).sections == {}


@pytest.mark.lammps
def test_no_energy_or_virial_compute_left_for_the_variables_to_schedule(tmp_path):
    """thermo's default pe and pressure computes are removed: the drive's variables would make every step tally them."""
    sc = _short()
    with Lammps(sc) as lmp:
        VaneRun(lmp, sc, tmp_path / "x.h5", dem.prepare(sc), Start())
        computes = set(lmp.lmp.available_ids("compute"))
    assert not computes & {"thermo_pe", "thermo_press"}
    assert {"kg", "rg", "zc", "zm"} <= computes


@pytest.mark.lammps
def test_record_is_the_same_whatever_the_flush_cadence(tmp_path, monkeypatch):
    sc = _short(**{"numerics.checkpoint_interval": float("inf")})
    packing = dem.prepare(sc)
    monkeypatch.setattr(observers.Recorder, "FLUSH_SECONDS", 0.0)  # every sample
    every = storage.read_record(dem.run(sc, tmp_path / "every.h5", packing=packing))
    monkeypatch.setattr(observers.Recorder, "FLUSH_SECONDS", 1e9)  # only at the end
    once = storage.read_record(dem.run(sc, tmp_path / "once.h5", packing=packing))
    assert len(every) == len(once) == int(round(sc.duration / sc.sampling.interval))
    for k in every.timeseries:
        if k != "wall_time":
            np.testing.assert_array_equal(every[k], once[k], err_msg=k)


class _Writer:
    """Stands in for storage.RecordWriter: counts the appends and their rows."""

    columns = {"a": "1"}

    def __init__(self):
        self.appends, self.status = [], None

    def append(self, rows):
        self.appends.append(list(rows["a"]))

    def set_status(self, status):
        self.status = status

    def close(self):
        pass


class _Run:
    n_samples = 10


def _sample(done):
    return Sample(done=done, total=_Run.n_samples, time=0.1 * done, before=0.1 * (done - 1), row={"a": float(done)})


def _recorder(flush_every):
    rec = observers.Recorder.__new__(observers.Recorder)  # no run, no file: the buffering alone
    rec.writer, rec.pending, rec.flush_on, rec.flushed_at = _Writer(), [], observers.Periodic(flush_every), 0.0
    return rec


def test_recorder_writes_at_checkpoint_samples_and_at_the_end(monkeypatch):
    monkeypatch.setattr(observers.Recorder, "FLUSH_SECONDS", 1e9)
    rec = _recorder(4)
    for k in range(1, 8):
        rec.act(_Run(), _sample(k))
    assert rec.writer.appends == [[1.0, 2.0, 3.0, 4.0]]  # the checkpoint after sample 4 finds them on disk
    rec.finish("complete")
    assert rec.writer.appends[-1] == [5.0, 6.0, 7.0] and rec.writer.status == "complete"


def test_recorder_keeps_the_failing_sample(monkeypatch):
    monkeypatch.setattr(observers.Recorder, "FLUSH_SECONDS", 1e9)
    rec = _recorder(0)
    for k in range(1, 4):
        rec.act(_Run(), _sample(k))
    assert rec.writer.appends == []
    rec.fail(RuntimeError("vane runaway"))
    assert rec.writer.appends == [[1.0, 2.0, 3.0]] and rec.writer.status.startswith("failed")


def test_recorder_writes_by_wall_time(monkeypatch):
    monkeypatch.setattr(observers.Recorder, "FLUSH_SECONDS", 0.0)
    rec = _recorder(0)
    for k in range(1, 4):
        rec.act(_Run(), _sample(k))
    assert rec.writer.appends == [[1.0], [2.0], [3.0]]


@pytest.mark.lammps
def test_the_workload_baseline_is_the_same_run_as_the_study_worker(tmp_path):
    """analysis/bench_workload's bare LAMMPS run (one ``run``, the rigid vane and the Atwood drive, no Python
    between samples) ends where the study's worker ends on the same forked modulated run: the same physics,
    so its ratio measures only the emulator's layer.

    Checkpoints are set beyond the run here: each one sets the run up again (the rigid body re-read, as a
    resume does, so that a resumed run equals an uninterrupted one), and that moves the round-off (the demo's
    run at its own cadence: 1.9e-10 rad of 5.3e-5 rad travelled)."""
    import dataclasses

    import bench_workload
    from vane_dem.dem.checkpoint import read_checkpoint
    from vane_dem.dem.fork import Fork
    from vane_dem.study.specify.plan import fork_sample
    from vane_dem.study.running.runner import LammpsRunner

    def no_checkpoints(sc):
        return dataclasses.replace(sc, numerics=dataclasses.replace(sc.numerics, checkpoint_interval=1.0))

    hold, mod, spec = bench_workload.workload("demo", 11.3, 100.0, 2.0)
    hold = dataclasses.replace(hold, scene=no_checkpoints(hold.scene))
    mod = dataclasses.replace(mod, scene=no_checkpoints(mod.scene))
    packing = dem.prepare(hold.scene)
    runner = LammpsRunner()
    n = fork_sample(mod, spec)
    runner.run(hold.scene, tmp_path / "hold.h5", packing, branch_at=n)
    fork = Fork(str(tmp_path / "hold.h5"), n)
    seed = tmp_path / "seed.h5"
    assert dem.fork_record(mod.scene, seed, fork, packing) is None
    start = Start.from_checkpoint(seed, read_checkpoint(seed))
    assert start.time > 0  # the modulated run starts from its hold's branch, not from rest
    bench_workload.emulator(runner, mod, packing, fork, tmp_path / "mod.h5")
    rec = storage.read_record(tmp_path / "mod.h5")
    _, alpha_bare, _ = bench_workload.bare(mod.scene, packing, start, tmp_path / "bare.h5")
    assert rec.status == "complete" and len(rec) < mod.scene.checkpoint_samples
    end = float(rec["alpha"][-1])
    assert abs(end - start.alpha) > 1e-6  # it turned (rad): the equality below is not two vanes at rest
    # the emulator adds the angle's unwrapped increments sample by sample, the bare run takes one difference:
    # the same trajectory gives the same angle to a few ulps of the sum
    assert alpha_bare == pytest.approx(end, rel=1e-12, abs=0)
