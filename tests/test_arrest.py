"""The dynamical threshold from flow (sigma_D_arrest): the drop, its bisection, and levels set from it.

Known answers first: on records of the simple fluidity model the threshold
from flow and the one from rest are one (sigma_D), so each replica's
sigma_D_arrest must land within 10 % of its own known sigma_D, and the
levels of a ``sigma0_reference = "sigma_D"`` study must be the fractions
of it that the table asks for.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vane_dem import scene, study
from vane_dem.dem import drive
from vane_dem.errors import InputError
from vane_dem.measure.arrest import flow_history
from vane_dem.study.specify import plan
from synthetic_runner import DEMO_PLAIN, ScatteredRunner

LEVELS = [0.3, 0.8]
# flows of 2-3 ms at 1.02 x the lowest flowing from-rest load: the model's fluidity grows from 100 1/s but does
# not diverge before the drop (it would in 4 ms at 1.11 sigma_D)
OVERRIDES = {**DEMO_PLAIN, "study.sigma0_fraction": LEVELS, "study.points": [[0.04, 100.0]],
             "study.delta_fraction": True, "study.replicas": 3, "study.threshold_sigma_max": 40.0, "study.t_w": 0.2,
             "study.sigma_D_probes": 5, "study.arrest_probes": 5, "study.arrest_flow_load": 1.02,
             "study.arrest_flow_times": [0.002, 0.003], "study.arrest_bracket": 0.5,
             "study.sigma0_reference": "sigma_D", "study.segment_periods": 8.0,
             "study.full_length_point": [0.04, 100.0], "study.full_length_replicas": 2, "study.full_length_tobs": 1.0}
RUNNER = ScatteredRunner(noise=2e-5)


@pytest.fixture(scope="module")
def by_arrest(tmp_path_factory):
    sc, spec = study.load_study("demo", OVERRIDES)
    out = tmp_path_factory.mktemp("arrest") / "study"
    return spec, out, study.run_study(sc, spec, out, runner=RUNNER, workers=2, progress=False, figure_formats=())


def test_sigma_D_arrest_is_the_models_sigma_D_within_ten_percent(by_arrest):
    spec, out, s = by_arrest
    for e in s.replica_list:
        true = RUNNER.for_seed(e.seed).sigma_D
        rep = s.replica(e.index)
        arrest = rep.sigma_D_arrest
        assert arrest is not None and abs(arrest.value / true - 1) < 0.1, (arrest.value, true)
        # a drop just above the threshold's edge may still look arrested within its hold (and the reverse), so the
        # bracket is asked to lie within the same 10 %, not to hold the edge exactly
        assert 0.9 * true < arrest.ci[0] < arrest.ci[1] < 1.1 * true
        # both flow histories flowed, each bisected alike, and the threshold does not hang on the history
        assert [h.flowed for h in arrest.histories] == [True, True]
        assert all(len(h.probes) == spec.arrest_probes for h in arrest.histories)
        assert abs(arrest.history_ratio - 1) < 0.1
        # where the model makes the two thresholds one, the hysteresis is 1 to the two bisections' resolution
        assert abs(rep.threshold_hysteresis - 1) < 0.15
        assert rep.sigma_D_letter == arrest.value
        # the levels are fractions of the replica's own sigma_D_arrest
        holds = sorted(c.sigma0 for c in rep.creep)
        assert holds == pytest.approx([f * arrest.value for f in LEVELS], rel=1e-12)
        assert (rep.path / "runs" / f"flow_s{plan.tag(arrest.histories[0].load)}_t0.002.h5").is_file()


def test_the_top_level_carries_both_thresholds_and_their_ratio(by_arrest):
    _, out, s = by_arrest
    values = sorted(s.replica(e.index).sigma_D_arrest.value for e in s.replica_list)
    assert s.sigma_D_arrest.value == pytest.approx(values[1]) and s.sigma_D_arrest.units == "Pa"
    assert s.threshold_hysteresis.value == pytest.approx(1.0, abs=0.15)
    assert s.arrest_history_ratio.value == pytest.approx(1.0, abs=0.1)
    assert "sigma_D_arrest" in (out / "report.md").read_text()


def test_a_flow_that_decays_did_not_flow():
    t = np.linspace(0.0, 0.1, 101)
    accel = flow_history(30.0, 0.1, 0.0, t, 40 * t + 100 * t**2, "complete")
    assert accel.flowed and accel.rate == pytest.approx(40 + 200 * 0.095, rel=0.02)
    stopping = flow_history(30.0, 0.1, 0.0, t, 1 - np.exp(-t / 0.01), "complete")
    assert not stopping.flowed
    assert not flow_history(30.0, 0.1, 0.0, t, 40 * t, "failed: runaway").flowed


def test_the_drop_probe_shares_every_step_with_its_flow_before_the_drop():
    sc, spec = study.load_study("letter", {"study.sigma_D_probes": 4, "study.arrest_probes": 4})
    flow = plan.flow_run(sc, spec, 30.0, 0.05)
    probe = plan.arrest_run(flow, spec, 12.0, 2.0)
    n, t_w = plan.drop_sample(flow.scene, 0.05)
    span = scene.sample_steps(sc) * scene.timestep(sc, run=True)  # a sample's span on the run's timestep
    assert t_w == pytest.approx((n + 0.5) * span) and abs(n * span - 0.05) <= span / 2
    steps = scene.timestep(sc, run=True) * np.arange(1, n * scene.sample_steps(sc) + 1)
    assert np.array_equal(drive.applied_torque(flow.scene, steps), drive.applied_torque(probe.scene, steps))
    after = drive.applied_torque(probe.scene, np.array([t_w + span])) * probe.scene.stress_per_torque
    assert after[0] == pytest.approx(12.0, rel=1e-9)
    assert probe.scene.protocol.stop_strain == pytest.approx(2.0 + spec.arrest_flow_strain)
    assert plan.flow_name(probe) == flow.name
    # the LAMMPS formula says the same as numpy's law on both sides of the drop
    text = drive.torque_formula(probe.scene)
    assert "(time-" in text and ">0.0" in text


@pytest.mark.parametrize("over, field", [
    ({"study.sigma_D_probes": 0, "study.arrest_probes": 4}, "study.arrest_probes"),  # no from-rest probes: no flow load
    ({"study.sigma_D_probes": 4, "study.arrest_probes": 4, "study.arrest_flow_load": 0.9}, "study.arrest_flow_load"),
    ({"study.sigma_D_probes": 4, "study.arrest_probes": 4, "study.arrest_flow_times": []}, "study.arrest_flow_times"),
    ({"study.sigma_D_probes": 4, "study.arrest_probes": 4, "study.arrest_bracket": 1.5}, "study.arrest_bracket"),
    ({"study.sigma0_reference": "sigma_X"}, "study.sigma0_reference"),
    ({"study.sigma0_reference": "sigma_D"}, "study.sigma0_reference"),  # no drops to measure it by
])
def test_bad_arrest_fields_are_refused_naming_the_field(over, field):
    with pytest.raises(InputError) as exc:
        study.load_study("letter", over)
    assert exc.value.field == field


def test_a_drop_keeps_the_mass_in_the_water_at_any_amplitude():
    sc = scene.load_scene("letter", {"atwood.waveform": "drop", "atwood.amplitude": 5e-3, "protocol.t_w": 0.01,
                                     "protocol.modulation_time": 0.01, "protocol.sigma0": 30.0})
    t = np.array([0.005, 0.011])
    assert drive.immersion(sc, t)[1] == pytest.approx(sc.atwood.immersion + 5e-3)
    with pytest.raises(InputError):
        scene.load_scene("letter", {"atwood.amplitude": 5e-3, "protocol.modulation_time": 0.01,
                                    "protocol.sigma0": 30.0})
    assert math.isfinite(float(drive.applied_torque(sc, t)[1]))


def test_full_length_runs_follow_the_models_own_transient(by_arrest):
    """On the model's records the drift windows are the model's: its transient from the hold's state predicts them."""
    spec, out, s = by_arrest
    for k in range(2):
        rep = s.replica(k)
        for p in rep.points:
            level = p.sigma0 / rep.sigma_D_arrest.value
            assert p.drift_windows and p.T_obs_periods == pytest.approx(1 / (level * 0.04), rel=1e-9)
            assert p.drift_windows[-1].end == spec.full_periods(round(level, 6), 0.04)
            assert len(p.model_windows) == len(p.drift_windows)
            for w, m in zip(p.drift_windows[1:], p.model_windows[1:]):
                assert w.elastic_drift == pytest.approx(m.elastic_drift, rel=0.3), (p.name, w, m)
    # the replicas past full_length_replicas stopped once decided: shorter, no model windows
    assert all(not p.model_windows for p in s.replica(2).points)
    claim = s.verdict["drift_settled"]
    assert claim.n_runs >= 2 and s.drift_settled_model is not None
    top = [p for p in s.points if p.drift_windows]
    assert top and all(w.n_replicas >= 1 for p in top for w in p.drift_windows)


def test_a_drop_that_lost_grains_while_flowing_flowed():
    """A drop that threw grains out of the cell at an undiminished rate kept flowing; one that slowed decided nothing."""
    from vane_dem.measure.arrest import failed_drop_state

    t = np.linspace(0.0, 0.09, 289)
    flowing = np.where(t < 0.05, 60 * t, 3.0 + 110 * (t - 0.05))  # r00's drop to 26.8 Pa in the threshold study
    assert failed_drop_state(t, flowing, 0.05) == "flows"
    stopping = np.where(t < 0.05, 60 * t, 3.0 + 0.5 * (1 - np.exp(-(t - 0.05) / 0.005)))
    assert failed_drop_state(t, stopping, 0.05) == "undecided"
    assert failed_drop_state(t[:163], flowing[:163], 0.05) == "undecided"  # lost at the drop: too few samples


@pytest.mark.slow  # a synthetic study of its own (25 s): kept out of the default run, -m slow runs it
def test_a_flow_that_fails_leaves_its_history_without_drops_and_says_why(tmp_path):
    """The second flow history diverges (the model's blow-up, as a DEM flow may lose grains): the first still measures."""
    # one replica, one level, and a token fit: the test is about the thresholds
    over = {**OVERRIDES, "study.replicas": 1, "study.arrest_flow_times": [0.002, 0.05], "study.full_length_point": None,
            "study.full_length_replicas": 0, "study.sigma0_fraction": [0.3], "study.fit_evaluations": 10}
    sc, spec = study.load_study("demo", over)
    s = study.run_study(sc, spec, tmp_path, runner=RUNNER, workers=1, progress=False, figure_formats=())
    arrest = s.replica(0).sigma_D_arrest
    first, second = arrest.histories
    assert first.flowed and abs(arrest.value / RUNNER.for_seed(s.replica_list[0].seed).sigma_D - 1) < 0.1
    assert not second.flowed and second.probes == [] and second.sigma_D_arrest is None
    assert second.reason.startswith("no drops from the flow at") and "the flow run failed" in second.reason
    assert arrest.history_ratio is None
