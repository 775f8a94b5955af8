"""Holds that end once at rest (``[study] rest_strain``, ``rest_window``), and the floor beyond their end.

Known answers: the rule ends a record at the first quarter-window check at
which the strain's range over the last window is within the bound, never
before the modulation's start plus a window; a hold ended so arrested (its
fate as a probe); a modulated run longer than such a hold is compared with
the hold's strain carried on, its floor's interval at least the bound, and
says so; such a hold is not lengthened.  Through the runner hook (no
LAMMPS), a study whose holds come to rest ends them there, judges its runs
past their ends and decides as many of them as the same study whose holds
run their whole length.  A real tiny-cell hold at rest ends at rest.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vane_dem import dem, scene, storage, study
from vane_dem.errors import InputError
from vane_dem.measure import flow_threshold as ft
from vane_dem.study.judging import judge
from vane_dem.study.running import lengths
from vane_dem.study.specify import plan as plan_mod
from vane_dem.study.specify import spec as spec_mod
from vane_dem.study.running.early_stop import first_stop
from vane_dem.study.running.rest import AT_REST, RestRule, at_rest
from synthetic_runner import DEMO_PLAIN, SyntheticRunner
from study_helpers import steady_point

DT = 1e-3  # s, a sample


def _hold(moves_until: float, t_end: float, step: float = 1e-6):
    """A hold's columns: the strain creeps by ``step`` a sample until ``moves_until`` (s), then stays put."""
    t = DT * np.arange(1, int(round(t_end / DT)) + 1)
    g = 1e-3 + step * np.minimum(t, moves_until) / DT
    return {"time": t, "gamma": g}


def test_the_rule_ends_a_hold_at_the_first_check_after_it_came_to_rest():
    rule = RestRule(t_from=0.15, window=0.1, strain=2e-7)
    cols = _hold(moves_until=0.31, t_end=1.0)
    n, why = first_stop(rule, cols)
    t_stop = cols["time"][n - 1]
    # at rest over a whole window from 0.41 s on; checks every 0.025 s from 0.15 s: the first at or after 0.41
    assert t_stop == pytest.approx(0.425) and why.startswith(AT_REST)
    assert at_rest(f"complete (stopped: {why} at t = {t_stop:.6g} s)")
    # a hold at rest from the start still runs to t_from: the modulated runs' first window
    n0, _ = first_stop(rule, _hold(moves_until=0.0, t_end=1.0))
    assert _hold(0.0, 1.0)["time"][n0 - 1] == pytest.approx(0.15)
    # a hold that keeps moving by more than the bound is never stopped
    assert first_stop(rule, _hold(moves_until=2.0, t_end=1.0, step=3e-9)) is None


def test_a_hold_ended_at_rest_arrested_and_other_stops_did_not():
    assert ft.probe_state(f"complete (stopped: {AT_REST}: gamma within 0 (<= 2e-07) over the last 0.2 s at t = 0.3 s)"
                          ) == ft.ARRESTS
    assert not at_rest("complete (stopped: decided drifting after 8 periods at t = 0.3 s)")
    assert not at_rest("complete") and not at_rest(None) and not at_rest(f"failed: {AT_REST}")


@pytest.mark.parametrize("bad, field", [({"study.rest_strain": 1e-7}, "study.rest_window"),
                                        ({"study.rest_window": 0.2}, "study.rest_strain"),
                                        ({"study.rest_strain": -1e-7, "study.rest_window": 0.2}, "study.rest_strain"),
                                        ({"study.rest_strain": 1e-7, "study.rest_window": 1e-5}, "study.rest_window"),
                                        ({"study.fork": "yes"}, "study.fork"),
                                        ({"study.rest_strain": 2e-7, "study.rest_window": 0.2,
                                          "study.probe_rest_strain": 1e-7}, "study.probe_rest_window"),
                                        ({"study.rest_strain": 2e-7, "study.rest_window": 0.2,
                                          "study.probe_rest_window": 0.1}, "study.probe_rest_strain"),
                                        ({"study.probe_rest_strain": 1e-7, "study.probe_rest_window": 0.1},
                                         "study.probe_rest_strain"),  # no rest rule for the holds
                                        ({"study.rest_strain": 2e-7, "study.rest_window": 0.2,
                                          "study.probe_rest_strain": 1e-7, "study.probe_rest_window": 1e-5},
                                         "study.probe_rest_window"),
                                        ({"study.rest_strain": 2e-7, "study.rest_window": 0.2,
                                          "study.probe_rest_strain": 0.0, "study.probe_rest_window": 0.1},
                                         "study.probe_rest_strain")])
def test_rest_and_fork_fields_are_validated(bad, field):
    with pytest.raises(InputError) as err:
        study.load_study("demo", bad)
    assert err.value.field == field


def test_a_probe_rests_by_its_own_rule_and_a_hold_by_the_holds():
    both = {"study.rest_strain": 2e-7, "study.rest_window": 0.2}
    sc, spec = study.load_study("demo", {**DEMO_PLAIN, **both, "study.probe_rest_strain": 1e-7,
                                         "study.probe_rest_window": 0.1})
    _, holds_only = study.load_study("demo", {**DEMO_PLAIN, **both})
    probe = plan_mod.probe_run(sc, spec, 3.0)
    hold = next(r for r in plan_mod.plan_runs(sc, spec_mod.resolve(spec, 10.0)) if r.role == plan_mod.CREEP)
    start = sc.ramp_time + spec.t_w  # both are loaded at once (ramp_rate inf) and held t_w first
    assert RestRule.of(probe, spec) == RestRule(start + 0.1, 0.1, 1e-7)
    assert RestRule.of(hold, spec) == RestRule.of(hold, holds_only) == RestRule(hold.scene.ramp_time + spec.t_w + 0.2,
                                                                                  0.2, 2e-7)
    assert RestRule.of(probe, holds_only) == RestRule(start + 0.2, 0.2, 2e-7)  # unset: the holds' rule
    # the floor a hold at rest stands for is the holds' bound alone
    assert spec.rest_bound == holds_only.rest_bound == pytest.approx(1e-6)
    # a probe that came to rest over 0.1 s ends there; under the holds' rule it would run a window more
    cols = _hold(moves_until=0.02, t_end=1.0)
    n_probe, _ = first_stop(RestRule.of(probe, spec), cols)
    n_hold, _ = first_stop(RestRule.of(probe, holds_only), cols)
    assert cols["time"][n_probe - 1] < cols["time"][n_hold - 1] - 0.09


def test_a_run_past_a_hold_at_rest_is_judged_against_its_strain_carried_on_and_says_so():
    _, spec = study.load_study("demo", {**DEMO_PLAIN, "study.rest_strain": 2e-7, "study.rest_window": 0.2})
    hold = _hold(moves_until=0.05, t_end=0.3)
    stopped = f"complete (stopped: {AT_REST}: ... at t = 0.3 s)"
    p = steady_point(spec, hold, run_end=0.6, status=stopped)
    bound = spec.rest_bound
    assert bound == pytest.approx(1e-6)
    assert p.baseline_held_to == pytest.approx(0.3)
    base = p.creep_baseline
    assert base.gamma_dot_inf == pytest.approx(0.0, abs=1e-12)  # at rest: nothing beyond its end
    assert base.ci[1] - base.gamma_dot_inf >= bound * (1 - 1e-12) and base.gamma_dot_inf - base.ci[0] >= bound * (1 - 1e-12)
    state = judge.run_state(spec, p)
    assert state.state == "drifting" and "hold at rest from t = 0.3 s" in state.why
    # the same hold without the at-rest status is not carried on: its rate over the window is not known
    q = steady_point(spec, hold, run_end=0.6, status="complete")
    assert q.baseline_held_to is None
    # a hold that covers the run's window is used as it is, at rest or not
    r = steady_point(spec, _hold(moves_until=0.05, t_end=0.7), run_end=0.6, status=stopped)
    assert r.baseline_held_to is None and r.creep_baseline.ci[1] - r.creep_baseline.ci[0] < bound


#: where a one-replica study keeps its records
RUNS = "replicas/r00/runs"
#: a one-replica synthetic study, judged every 2 periods
STUDY_OVER = {**DEMO_PLAIN, "study.sigma0": [2.0], "study.points": [[0.2, 50.0], [0.05, 100.0]], "study.t_w": 0.05,
              "study.segment_periods": 8.0, "study.max_periods": 32.0, "study.decide_every": 2,
              "study.threshold_sigma_max": 40.0}
#: ... whose holds end "at rest" once the noise-free model's log creep is slower than 6e-5 1/s (the drifts: 4e-4, 8e-4)
REST_OVER = {**STUDY_OVER, "study.rest_strain": 3e-6, "study.rest_window": 0.05}


def _rest_study(tmp_path_factory, name, rest):
    """The synthetic study of :data:`STUDY_OVER`, its holds ended at rest or not."""
    sc, spec = study.load_study("demo", REST_OVER if rest else STUDY_OVER)
    out = tmp_path_factory.mktemp(name) / "study"
    summary = study.run_study(sc, spec, out, runner=SyntheticRunner(noise=0.0), workers=1, progress=False,
                              figure_formats=()).as_json()
    return spec, out, summary


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    return _rest_study(tmp_path_factory, "full", rest=False)


@pytest.fixture(scope="module")
def rested(tmp_path_factory):
    return _rest_study(tmp_path_factory, "rested", rest=True)


def test_a_study_ends_its_holds_at_rest_and_judges_its_runs_past_them(rested):
    spec, out, summary = rested
    hold = storage.read_record(next(out.glob(f"{RUNS}/creep_*.h5")))
    planned = scene.sample_count(scene.from_dict(hold.meta["scene"]))
    assert at_rest(hold.status) and len(hold) < planned
    assert hold["time"][-1] >= spec.t_w + spec.rest_window - 1e-9  # not before the runs' first window
    replica = study.read_study(out / RUNS.rsplit("/", 1)[0]).as_json()
    carried = [p for p in replica["points"] if (p.get("creep_baseline") or {}).get("held_to") is not None]
    assert carried, "some run outlasted its hold: the case under test"
    assert all(p["creep_baseline"]["held_to"] == pytest.approx(hold["time"][-1]) for p in carried)
    assert all(r["state"] != "undecided" for p in summary["points"] for r in p["runs"])


@pytest.mark.slow  # kept out of the default run for its length: -m slow
def test_holds_ended_at_rest_give_the_verdicts_of_holds_run_to_their_end(full, rested):
    states = {p["freq"]: [r["state"] for r in p["runs"]] for p in rested[2]["points"]}
    full_states = {p["freq"]: [r["state"] for r in p["runs"]] for p in full[2]["points"]}
    assert states == full_states
    hold = storage.read_record(next(rested[1].glob(f"{RUNS}/creep_*.h5")))
    full_hold = storage.read_record(next(full[1].glob(f"{RUNS}/creep_*.h5")))
    assert len(hold) < len(full_hold)


def test_a_hold_at_rest_is_not_lengthened(rested, tmp_path):
    spec, out, _ = rested
    base, _ = study.load_study("demo", REST_OVER)
    run_dir = out / RUNS
    runs = lengths.adopt_lengths(plan_mod.plan_runs(base, spec), spec, run_dir)
    # the plan as if one run had been lengthened to 24 periods: its hold would have to follow it
    mod = next(r for r in runs if r.role == plan_mod.MODULATED)
    runs = [plan_mod.lengthen(r, spec, 24 / r.freq) if r is mod else r for r in runs]
    rep = lengths.Replica(base, spec, runs, run_dir, None)
    assert not [r for r in lengths.to_lengthen(rep, {}) if r.role == plan_mod.CREEP]
    # the same hold without its at-rest status would be lengthened
    copy = tmp_path / "runs"
    copy.mkdir()
    for f in run_dir.glob("*.h5"):
        rec = storage.read_record(f)
        with storage.RecordWriter(copy / f.name, kind="dem_run", columns=rec.units, meta=rec.meta) as w:
            w.append({k: rec[k] for k in rec.units})
            w.set_status("complete" if f.name.startswith("creep_") else rec.status)
    rep = lengths.Replica(base, spec, runs, copy, None)
    assert [r.name for r in lengths.to_lengthen(rep, {}) if r.role == plan_mod.CREEP] == [
        r.name for r in runs if r.role == plan_mod.CREEP]


@pytest.mark.lammps
def test_a_real_hold_at_rest_ends_at_rest(tmp_path):
    sc = scene.load_scene("tiny", {"protocol.sigma0": 2.0, "protocol.t_w": 0.2, "protocol.ramp_rate": math.inf})
    rule = RestRule(t_from=0.04, window=0.03, strain=1e-6)
    out = dem.run(sc, tmp_path / "hold.h5", stop=rule, keep_checkpoint=True)
    rec = storage.read_record(out)
    assert at_rest(rec.status), rec.status
    t, g = rec["time"], rec["gamma"]
    assert t[-1] < sc.duration - 0.03 and t[-1] >= 0.04 - 1e-12
    assert np.ptp(g[t >= t[-1] - 0.03 - 1e-12]) <= 1e-6
    assert ft.probe_state(rec.status, t, g, t_load=0.0, t_start=0.01) == ft.ARRESTS
