"""Runs that stop once decided: ``[study] decide_every`` judges each modulated run while it runs.

Two studies of the same synthetic packings (no LAMMPS), one judged only at
the end of each segment (``decide_every`` = 0), one every two whole periods.
A run of the second must be the first's record cut at the first check at
which the study's own judgement (hold, drift, ``target_ci``) is decided, as
an oracle that re-judges the first's records period by period finds it;
the decision is the one the study reports; a rerun keeps every record and
the summary.  Then a real tiny-cell run under a stop rule: it stops at the
check the rule names, keeps no checkpoint, and a run interrupted and resumed
stops at the same sample as one that was not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from vane_dem import dem, scene, storage, study
from vane_dem.dem.triggers import Grid
from vane_dem.errors import InputError
from vane_dem.study.per_replica import analyse
from vane_dem.study.judging import judge
from vane_dem.study.specify import plan as plan_mod
from vane_dem.study.running.early_stop import DecidedRule
from vane_dem.study.replicated import replica_seed
from synthetic_runner import DEMO_PLAIN, ScatteredRunner
from study_helpers import summary_differences

EVERY = 2  # whole periods between checks
OVER = {**DEMO_PLAIN, "study.sigma0_fraction": [0.25], "study.points": [[0.02, 50.0], [0.005, 200.0]],
        "study.delta_fraction": True, "study.replicas": 2, "study.threshold_sigma_max": 40.0, "study.t_w": 0.2,
        "study.segment_periods": 12.0, "study.max_periods": 24.0}


def _study(tmp_path_factory, name, decide_every):
    sc, spec = study.load_study("demo", {**OVER, "study.decide_every": decide_every})
    # the second replica's packing is arrested: its runs decide "arrested", the first's drift
    runner = ScatteredRunner(noise=2e-5, arrested_seeds=(replica_seed(sc.seed, 1),))
    out = tmp_path_factory.mktemp(name) / "study"
    summary = study.run_study(sc, spec, out, runner=runner, workers=1, progress=False, figure_formats=()).as_json()
    return sc, spec, out, summary, runner


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    return _study(tmp_path_factory, "full", 0)


@pytest.fixture(scope="module")
def stopped(tmp_path_factory):
    return _study(tmp_path_factory, "stopped", EVERY)


def _records(out):
    """``{rNN/run name: Record}`` of every modulated record of a study."""
    return {f"{f.parent.parent.name}/{f.stem}": storage.read_record(f)
            for f in sorted(out.glob("replicas/*/runs/mod_*.h5"))}


def _modulated(rec, name):
    """The modulated run a record is, as planned (its scene as recorded: the segment's end, not where it stopped)."""
    sc = scene.from_dict(rec.meta["scene"])
    delta = float(name.split("_d")[1].split("_f")[0])  # the run's name carries its amplitude, Pa
    return plan_mod.RunSpec(name, plan_mod.MODULATED, sc.protocol.sigma0, delta, sc.atwood.frequency, sc)


def _state(summary, rep, freq):
    """The state the study's summary gives the run of replica ``rep`` (``rNN``) at ``freq`` (Hz)."""
    point = next(p for p in summary["points"] if p["freq"] == freq)
    return next(r["state"] for r in point["runs"] if r["replica"] == int(rep[1:]))


def _oracle(rec, hold, run, spec, waveform):
    """The first check (whole periods, a multiple of EVERY) at which the record so far is decided, or None.

    Re-judges whole-period prefixes of a record run to its end, by time, with
    the study's own measurement and classification: not through the rule.
    """
    t_m = dem.drive.modulation_start(run.scene)
    n_per = math.floor((rec["time"][-1] - t_m) * run.freq + 1e-9)
    for k in range(EVERY, n_per + 1, EVERY):
        keep = rec["time"] <= t_m + k / run.freq + 1e-9
        cols = {c: rec[c][keep] for c in ("time", "sigma", "gamma")}
        try:
            point = analyse.measure_point(run, cols, hold, spec, waveform)
        except InputError:
            continue
        state = judge.run_state(spec, point).state
        if state != "undecided":
            return k, state
    return None


def test_stopped_runs_are_the_full_records_cut(full, stopped):
    recs_full, recs_stop = _records(full[2]), _records(stopped[2])
    assert recs_full.keys() == recs_stop.keys() and recs_full
    n_stopped = 0
    for key, rs in recs_stop.items():
        rf = recs_full[key]
        n = len(rs["time"])
        assert n <= len(rf["time"]), key
        for c in rf.units:  # bit for bit: the same run, cut
            np.testing.assert_array_equal(rs[c], rf[c][:n], err_msg=f"{key}: {c}")
        assert rs.meta["scene"] == rf.meta["scene"], key  # planned alike: it stopped, it was not shortened
        n_stopped += "stopped: decided" in rs.status
    assert n_stopped >= 2, f"only {n_stopped} of {len(recs_stop)} runs stopped early"
    # the point of it: fewer samples run for the same decisions
    assert sum(len(r["time"]) for r in recs_stop.values()) < sum(len(r["time"]) for r in recs_full.values())


def test_each_run_stops_at_the_check_an_independent_oracle_finds(full, stopped):
    _, spec, out_full, _, _ = full
    waveform = full[0].atwood.waveform
    summary = stopped[3]
    recs_full, recs_stop = _records(out_full), _records(stopped[2])
    for key, rs in recs_stop.items():
        rep, name = key.split("/")
        run = _modulated(rs, name)
        hold = storage.read_record(out_full / "replicas" / rep / "runs" / f"{plan_mod.creep_name(run.sigma0)}.h5")
        found = _oracle(recs_full[key], hold, run, spec, waveform)
        periods = math.floor((rs["time"][-1] - dem.drive.modulation_start(run.scene)) * run.freq + 1e-9)
        if "stopped: decided" in rs.status:
            assert found is not None, key
            k, state = found
            assert (periods, periods % EVERY) == (k, 0), key  # at the first decided check, a whole check
            assert f"decided {state} after {k} periods" in rs.status
            # the study's verdict on the stopped record is the one that stopped it
            assert _state(summary, rep, run.freq) == state, key
        else:  # never decided at a check within its record: it ran to its last segment's end
            assert found is None or found[0] > periods, (key, found, periods)
            assert rs.status == "complete", key


def test_a_run_decided_at_a_segment_end_is_decided_when_checked_more_often(full, stopped):
    for rep_pt_full, rep_pt_stop in zip(full[3]["points"], stopped[3]["points"]):
        for a, b in zip(rep_pt_full["runs"], rep_pt_stop["runs"]):
            if a["state"] != "undecided":
                assert b["state"] != "undecided", (rep_pt_full["freq"], a["replica"])


@pytest.mark.slow  # kept out of the default run for its length: -m slow
def test_a_rerun_keeps_every_record_and_the_summary(stopped, tmp_path):
    sc, spec, out, summary, runner = stopped
    before = {f: f.read_bytes() for f in sorted(out.glob("replicas/*/runs/*.h5"))}
    again = study.run_study(sc, spec, out, runner=runner, workers=1, progress=False, figure_formats=()).as_json()
    after = {f: f.read_bytes() for f in sorted(out.glob("replicas/*/runs/*.h5"))}
    assert after.keys() == before.keys()
    assert [f.name for f in before if after[f] != before[f]] == []
    assert all(v["reused"] for v in again["runs"].values())
    assert summary_differences(summary, again) == []


@pytest.mark.parametrize("bad", [-1, 1.5, 20_000, "2", True])
def test_decide_every_is_validated(bad):
    with pytest.raises(InputError, match=r"study\.decide_every"):
        study.load_study("demo", {**OVER, "study.decide_every": bad})


def test_a_rule_is_not_asked_past_the_hold(stopped):
    """A run longer than its hold is judged after its segment (against the hold lengthened), never early."""
    sc, spec, out, _, _ = stopped
    rs = _records(out)
    key = next(iter(rs))
    rep, name = key.split("/")
    run = _modulated(rs[key], name)
    hold = out / "replicas" / rep / "runs" / f"{plan_mod.creep_name(run.sigma0)}.h5"
    rule = DecidedRule(run, spec, str(hold), sc.atwood.waveform)
    t_hold = storage.read_record(hold)["time"][-1]
    cols = {c: rs[key][c] for c in rule.columns}
    late = {c: np.append(v, v[-1] + (t_hold - v[-1] + 1.0 if c == "time" else 0.0)) for c, v in cols.items()}
    assert rule(late) is None
    assert DecidedRule(run, spec, str(out / "no_such_hold.h5"), sc.atwood.waveform)(cols) is None


# -- a real run under a stop rule ---------------------------------------------------------------------------

TINY = {"protocol.sigma0": 10.0, "protocol.t_w": 0.03, "numerics.checkpoint_interval": 0.002}  # 4 samples/checkpoint


@dataclass(frozen=True)
class RowsRule:
    """Stop once the run holds ``rows`` samples, asked every ``every`` s of simulated time.

    It counts the rows it was given, so a resumed run stops where an
    uninterrupted one does only if the rows before the checkpoint reach it.
    """

    rows: int
    every: float
    interrupt_at: int = 0  # a check at which to raise KeyboardInterrupt (0: never)
    columns = ("time", "gamma")

    @property
    def trigger(self):
        return Grid(self.every, self.every)

    def __call__(self, cols):
        n = len(cols["time"])
        if self.interrupt_at and self.trigger.index(cols["time"][-1]) >= self.interrupt_at:
            raise KeyboardInterrupt
        assert np.all(np.diff(cols["time"]) > 0)
        return f"{n} rows" if n >= self.rows else None


@pytest.mark.lammps
def test_a_real_run_stops_at_the_check_and_keeps_no_checkpoint(tmp_path):
    sc = scene.load_scene("tiny", TINY)
    dem.prepare(sc)
    dt = sc.sampling.interval
    rule = RowsRule(rows=23, every=3 * dt)  # checks every 3 samples: the first at >= 23 rows is row 24
    out = dem.run(sc, tmp_path / "stop.h5", stop=rule, keep_checkpoint=True)
    rec = storage.read_record(out)
    assert len(rec["time"]) == 24 < scene.sample_count(sc)
    assert rec.status.startswith("complete (stopped: 24 rows at t = ")
    assert not dem.checkpoint_dir(out).exists()  # a stopped run cannot be extended: nothing kept
    # resuming a stopped run: complete, untouched
    mtime = out.stat().st_mtime_ns
    dem.run(sc, out, resume=True, stop=rule)
    assert out.stat().st_mtime_ns == mtime


@pytest.mark.lammps
def test_an_interrupted_run_resumed_stops_at_the_same_sample(tmp_path):
    sc = scene.load_scene("tiny", TINY)
    dem.prepare(sc)
    dt = sc.sampling.interval
    rule = RowsRule(rows=30, every=3 * dt)
    ref = storage.read_record(dem.run(sc, tmp_path / "ref.h5", stop=rule))
    out = tmp_path / "cut.h5"
    with pytest.raises(KeyboardInterrupt):
        dem.run(sc, out, stop=RowsRule(rows=30, every=3 * dt, interrupt_at=7))  # at row 21, checkpoint at 20
    assert storage.read_record(out).status.startswith("failed")
    dem.run(sc, out, resume=True, stop=rule)
    rec = storage.read_record(out)
    assert rec.status == ref.status
    assert len(rec["time"]) == 30
    for c in ref.units:
        if c != "wall_time":  # the clock's, not the run's
            np.testing.assert_array_equal(rec[c], ref[c], err_msg=c)


def test_the_benchmark_reads_the_two_studies_side_by_side(full, stopped):
    """analysis/bench_early_stop.py's comparison, on the synthetic pair: its sums are the records'."""
    import bench_early_stop

    res = bench_early_stop.compare(full[2], stopped[2], EVERY)
    recs_full, recs_stop = _records(full[2]), _records(stopped[2])
    assert res["modulated_runs"] == len(recs_full)
    assert res["samples"] == {"baseline": sum(len(r["time"]) for r in recs_full.values()),
                              "stopped": sum(len(r["time"]) for r in recs_stop.values())}
    assert res["runs_stopped"] == sum("stopped: decided" in r.status for r in recs_stop.values())
    same = sum(a == b for a, b in res["states"].values())
    assert res["states_agree"] == [same, len(recs_full)]
    assert "| modulated samples |" in bench_early_stop.table(res)


def test_the_periods_a_point_reports_are_those_its_runs_held(stopped):
    """A run stopped once decided held the periods it ran, not its planned segment's."""
    _, _, out, summary, _ = stopped
    held: dict[float, list[float]] = {}
    short = 0
    for key, rec in _records(out).items():
        run = _modulated(rec, key.split("/")[1])
        planned = run.freq * run.scene.protocol.modulation_time
        ran = math.floor((rec["time"][-1] - dem.drive.modulation_start(run.scene)) * run.freq + 1e-9)
        short += ran < planned
        held.setdefault(run.freq, []).append(float(ran) if ran < planned else planned)
    assert short >= 1  # some run stopped short of its plan
    for p in summary["points"]:
        assert p["periods_range"] == [min(held[p["freq"]]), max(held[p["freq"]])], p["freq"]
