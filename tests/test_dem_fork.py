"""A modulated run started from its hold's kept state (``[study] fork``, :mod:`vane_dem.dem.fork`).

Known answers, on real tiny-cell runs: where the hold and the run
checkpoint at the same samples, the forked run is the run from t = 0 bit
for bit (every column but the wall time); its first samples are the
hold's, their wall time 0 (the hold paid for them; what the fork saves is
measured in the letter study, ``analysis/letter/``).  A fork is refused, with the reason, where the
scenes differ in anything but what shapes the drive after the fork, where
the drive already differs before it, or where the hold kept no branch (and
a hold run again from t = 0 drops its old branch); the study's plan gives
every hold its branch sample and every modulated run its fork.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vane_dem import dem, scene, storage, study
from vane_dem.dem.fork import Fork, branch_dir, fork_problem, fork_record
from vane_dem.study.running import lengths
from vane_dem.study.specify import plan as plan_mod
from vane_dem.study.specify import spec as spec_mod
from vane_dem.study.running.execute import record_path
from vane_dem.study.running.runner import LammpsRunner

#: a checkpoint every sample: the hold's branch sample is one of the run's checkpoints too
BASE = {"protocol.sigma0": 5.0, "protocol.ramp_rate": math.inf, "numerics.checkpoint_interval": 5.0e-4}
HOLD = {**BASE, "protocol.t_w": 0.03, "protocol.modulation_time": 0.0, "atwood.amplitude": 0.0}
MOD = {**BASE, "protocol.t_w": 0.01, "protocol.modulation_time": 0.02, "atwood.amplitude": 2e-4,
       "atwood.frequency": 100.0}


def _shared(sc) -> int:
    """Samples up to the modulation's start (10 ms): the last sample at or before it."""
    span = scene.sample_steps(sc) * scene.timestep(sc, run=True)
    return int(math.floor(0.01 / span + 1e-9))


@pytest.fixture(scope="module")
def hold(tmp_path_factory):
    sc = scene.load_scene("tiny", HOLD)
    out = tmp_path_factory.mktemp("fork") / "hold.h5"
    n = _shared(sc)
    LammpsRunner().run(sc, out, dem.prepare(sc), branch_at=n)
    return sc, out, n


@pytest.mark.lammps
def test_a_forked_run_is_the_run_from_t0_bit_for_bit(hold, tmp_path):
    _, src, n = hold
    sc = scene.load_scene("tiny", MOD)
    packing = dem.prepare(sc)
    runner = LammpsRunner()
    runner.run(sc, tmp_path / "forked.h5", packing, fork=Fork(str(src), n))
    runner.run(sc, tmp_path / "scratch.h5", packing)
    a, b = storage.read_record(tmp_path / "forked.h5"), storage.read_record(tmp_path / "scratch.h5")
    assert a.status == b.status == "complete" and len(a) == len(b) == scene.sample_count(sc)
    for k in a.timeseries:
        if k != "wall_time":
            assert np.array_equal(a[k], b[k]), k
    h = storage.read_record(src)
    assert np.array_equal(a["gamma"][:n], h["gamma"][:n])  # the shared samples are the hold's
    assert not a["wall_time"][:n].any() and a["wall_time"][n] > 0  # ... and cost the hold, not the run
    assert a.meta["forked"]["from"] == "hold.h5" and a.meta["forked"]["samples"] == n
    assert a.meta["scene"] == sc.to_dict() and a.meta["torque_formula"] == dem.drive.torque_formula(sc)


@pytest.mark.lammps
@pytest.mark.parametrize("change, says", [({"protocol.sigma0": 6.0}, "protocol.sigma0"),
                                          ({"grains.friction": 0.4}, "grains.friction"),
                                          ({"protocol.t_w": 0.005}, "drives differ")])
def test_a_fork_that_would_change_the_physics_is_refused(hold, tmp_path, change, says):
    _, src, n = hold
    sc = scene.load_scene("tiny", {**MOD, **change})
    why = fork_problem(sc, Fork(str(src), n))
    assert why is not None and says in why
    assert fork_record(sc, tmp_path / "run.h5", Fork(str(src), n)) == why
    assert not (tmp_path / "run.h5").exists()


@pytest.mark.lammps
def test_no_branch_no_fork_and_a_fresh_hold_drops_its_old_branch(hold, tmp_path):
    sc_hold, src, n = hold
    sc = scene.load_scene("tiny", MOD)
    assert "at sample" in fork_problem(sc, Fork(str(src), n + 1))
    assert "keeps no whole branch" in fork_problem(sc, Fork(str(tmp_path / "none.h5"), n))
    # a damaged branch is no branch
    copy = tmp_path / "hold.h5"
    copy.write_bytes(src.read_bytes())
    branch = branch_dir(copy)
    branch.mkdir()
    for f in branch_dir(src).iterdir():
        (branch / f.name).write_bytes(f.read_bytes())
    restart = next(branch.glob("*.restart"))
    restart.write_bytes(restart.read_bytes()[:-8])
    assert "keeps no whole branch" in fork_problem(sc, Fork(str(copy), n))
    # a hold run again from t = 0 without a branch sample leaves none
    dem.run(sc_hold, copy, overwrite=True)
    assert not branch.exists()


def test_the_plan_gives_holds_their_branch_and_runs_their_fork(tmp_path):
    sc, spec = study.load_study("letter", {"study.replicas": 1})
    spec = spec_mod.resolve(spec, 11.0)
    runs = plan_mod.plan_runs(sc, spec)
    rep = lengths.Replica(sc, spec, runs, tmp_path, None)
    holds = {r.sigma0: r for r in runs if r.role == plan_mod.CREEP}
    for r in runs:
        job = rep.job(r)
        if r.role == plan_mod.CREEP:
            assert job.start.branch_at == plan_mod.fork_sample(r, spec) and job.start.fork is None
        elif r.role == plan_mod.MODULATED:
            assert job.start.fork == Fork(str(record_path(tmp_path, holds[r.sigma0])), plan_mod.fork_sample(r, spec))
            assert job.start.fork.samples == plan_mod.fork_sample(holds[r.sigma0], spec)  # the hold's own count
        else:
            assert job.start is None
    # the shared samples end at or before the modulation's start, within one sample of it
    r = next(r for r in runs if r.role == plan_mod.MODULATED)
    span = scene.sample_steps(r.scene) * scene.timestep(r.scene, run=True)
    t_m = dem.drive.modulation_start(r.scene)
    assert t_m - span < plan_mod.fork_sample(r, spec) * span <= t_m + 1e-12
    off = lengths.Replica(sc, spec_mod.resolve(study.load_study("letter", {"study.fork": False})[1], 11.0), runs,
                          tmp_path, None)
    assert all(off.job(r).start is None for r in runs)


@pytest.mark.lammps
def test_a_drop_probe_forked_from_its_flow_is_the_drop_from_t0_bit_for_bit(tmp_path):
    """The drops that measure sigma_D_arrest start from their flow's state at the drop: the same physics, exactly."""
    sc, spec = study.load_study("tiny", {"study.sigma0": [2.0], "study.points": [[0.2, 400.0]], "study.t_w": 0.005,
                                         "study.modulation_time": 0.03, "study.threshold_sigma_max": 40.0,
                                         "study.sigma_D_probes": 1, "study.arrest_probes": 1,
                                         "study.arrest_hold": 0.01, "numerics.checkpoint_interval": 5.0e-4})
    flow = plan_mod.flow_run(sc, spec, 20.0, 0.005)
    n, _ = plan_mod.drop_sample(flow.scene, 0.005)
    packing = dem.prepare(sc)
    runner = LammpsRunner()
    runner.run(flow.scene, tmp_path / f"{flow.name}.h5", packing, branch_at=n)
    strain = float(storage.read_record(tmp_path / f"{flow.name}.h5")["gamma"][n - 1])
    drop = plan_mod.arrest_run(flow, spec, 5.0, strain)
    assert fork_problem(drop.scene, Fork(str(tmp_path / f"{flow.name}.h5"), n)) is None
    runner.run(drop.scene, tmp_path / "forked.h5", packing, fork=Fork(str(tmp_path / f"{flow.name}.h5"), n))
    runner.run(drop.scene, tmp_path / "scratch.h5", packing)
    a, b = storage.read_record(tmp_path / "forked.h5"), storage.read_record(tmp_path / "scratch.h5")
    assert a.status == b.status and len(a) == len(b) > n
    for k in a.timeseries:
        if k != "wall_time":
            assert np.array_equal(a[k], b[k]), k
    # the load dropped half a sample after the branch, from 20 Pa to 5 Pa, and stayed there
    assert a["sigma"][n - 1] == pytest.approx(20.0, rel=1e-9) and a["sigma"][n + 1:] == pytest.approx(5.0, rel=1e-9)
