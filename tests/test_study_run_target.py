"""The half-width that decides a run (``[study] run_target_ci``) apart from the point's (``target_ci``).

Known answers: without ``run_target_ci`` a run is decided at ``target_ci``
(as before the field existed); with it, a run whose excess drift is known
to +-40 % is undecided at a run target of 30 % and drifting at 50 %, and the
stop rule, which is the study's own judgement, follows it; a point's
``decided`` still asks its replicas' geometric mean for ``target_ci``.  Bad
values are refused, naming the field.  ``analysis/decide_replay.py``, asked
for a synthetic study's own rule, stops every run at its record's end in
the study's state, and every looser setting no later.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from vane_dem import storage, study
from vane_dem.errors import InputError
from vane_dem.study.judging import judge
from synthetic_runner import DEMO_PLAIN
from study_helpers import STEADY_DRIFT, steady_point

def _spec(**over):
    return study.load_study("demo", {**DEMO_PLAIN, **{f"study.{k}": v for k, v in over.items()}})[1]


def _point(spec, rel_half: float):
    """A steady drifting run against a hold that does not move, its drift's interval then set to +-``rel_half``."""
    t = np.linspace(2.5e-4, 0.3, 1200)
    p = steady_point(spec, {"time": t, "gamma": np.full_like(t, 1e-3)}, run_end=0.3)
    b = p.drift.gamma_dot_inf
    return replace(p, drift=replace(p.drift, ci=(b * (1 - rel_half), b * (1 + rel_half))))


def test_without_it_a_run_is_decided_at_the_points_target():
    spec = _spec()
    assert spec.run_target_ci is None and spec.run_target == spec.target_ci == 0.3
    assert judge.run_state(spec, _point(spec, 0.25)).state == "drifting"
    assert judge.run_state(spec, _point(spec, 0.4)).state == "undecided"


def test_a_run_is_decided_at_its_own_target():
    spec = _spec(run_target_ci=0.5)
    assert spec.run_target == 0.5 and spec.target_ci == 0.3
    p = _point(spec, 0.4)
    assert p.drift.gamma_dot_inf == pytest.approx(STEADY_DRIFT, rel=1e-6)
    assert judge.run_state(spec, p).state == "drifting"
    assert judge.run_state(_spec(run_target_ci=0.3), p).state == "undecided"
    state = judge.run_state(spec, _point(spec, 0.6))
    assert state.state == "undecided" and "(target 50 %)" in state.why


def test_a_point_is_still_decided_at_target_ci():
    # every replica decided (drifting), the geometric mean known to +-40 %: not within the point's 30 %
    states = {"drifting": 8}
    assert not judge.point_decided(states, 8, 1.0, (0.6, 1.4), _spec(run_target_ci=0.5).target_ci)
    assert judge.point_decided(states, 8, 1.0, (0.75, 1.25), _spec(run_target_ci=0.5).target_ci)


def test_the_letter_scene_decides_its_runs_at_50_percent_every_period():
    _, spec = study.load_study("letter")
    assert (spec.run_target, spec.target_ci, spec.decide_every) == (0.5, 0.3, 1)
    assert spec.as_dict()["run_target_ci"] == 0.5


@pytest.mark.parametrize("bad", [0.0, -0.5, "0.5", True])
def test_run_target_ci_is_validated(bad):
    with pytest.raises(InputError) as err:
        _spec(run_target_ci=bad)
    assert err.value.field == "study.run_target_ci"


@pytest.mark.slow  # kept out of the default run for its length: -m slow
def test_the_replay_of_the_recorded_rule_is_the_study_itself(tmp_path):
    """analysis/decide_replay.py: under the study's own rule every run stops at its record's end, in its state."""

    from synthetic_runner import TimedRunner

    import decide_replay

    over = {**DEMO_PLAIN, "study.sigma0_fraction": [0.25], "study.points": [[0.04, 50.0], [0.04, 100.0]],
            "study.delta_fraction": True, "study.replicas": 3, "study.threshold_sigma_max": 40.0, "study.t_w": 0.2,
            "study.segment_periods": 8.0, "study.max_periods": 16.0, "study.decide_every": 2}
    sc, spec = study.load_study("demo", over)
    out = tmp_path / "study"
    summary = study.run_study(sc, spec, out, runner=TimedRunner(noise=2e-6), workers=1, progress=False,
                              figure_formats=()).as_json()
    data = decide_replay.replay(out)
    states = {(r["replica"], tuple(r["point"])): r for r in data["runs"]}
    assert len(states) == 6
    for p in summary["points"]:
        for run in p["runs"]:
            r = states[(f"r{run['replica']:02d}", (p["sigma0_level"], p["delta_level"], p["freq"]))]
            rec = storage.read_record(out / "replicas" / r["replica"] / "runs" / f"{r['run']}.h5")
            own = r["settings"][0]
            assert own["samples"] == len(rec["time"]) and own["state"] == run["state"]
            assert own["core_s"] == rec["wall_time"][-1]
            # every other setting is no stricter: it stops there or before
            assert all(s["samples"] <= own["samples"] for s in r["settings"])
    rows = decide_replay.tally(data, summary)
    decided = [p["core_seconds"] for p in summary["points"] if p["decided_replicas"] == p["n_replicas"]]
    assert decided
    assert rows[0]["median_core_s"] == pytest.approx(float(np.median(decided)), rel=1e-12)
    assert rows[0]["state_changes"] == 0 and "| setting |" in decide_replay.table(rows, "synthetic")
