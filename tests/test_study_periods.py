"""Run length in periods: ``[study] segment_periods`` sets every run's first segment and its increments.

With segments in seconds (``modulation_time``) the fastest point already holds
the most periods after one segment and is the first to reach ``max_periods``;
with segments in periods every frequency starts alike and can be lengthened
up to the cap.  Synthetic records (no LAMMPS) at 50 and 200 Hz: with the old
0.16 s segment the 200 Hz runs would have started at 32 periods, past the
cap of 24, and never been lengthened.
"""

import pytest

from vane_dem import scene as scene_mod
from vane_dem import storage, study
from vane_dem.errors import InputError
from vane_dem.study.running import lengths
from vane_dem.study.specify import plan as plan_mod
from vane_dem.study.specify.spec import resolve
from synthetic_runner import DEMO_PLAIN, ScatteredRunner
from study_helpers import summary_differences

NSEG, CAP = 8.0, 24.0  # periods a segment, periods at most
FREQS = (50.0, 200.0)  # Hz
OVER = {**DEMO_PLAIN, "study.sigma0_fraction": [0.25], "study.points": [[0.02, FREQS[0]], [0.02, FREQS[1]]],
        "study.delta_fraction": True, "study.replicas": 2, "study.threshold_sigma_max": 40.0, "study.t_w": 0.2,
        "study.segment_periods": NSEG, "study.max_periods": CAP}
RUNNER = ScatteredRunner(noise=2e-5)


@pytest.fixture(scope="module")
def in_periods(tmp_path_factory):
    sc, spec = study.load_study("demo", OVER)
    out = tmp_path_factory.mktemp("periods") / "study"
    summary = study.run_study(sc, spec, out, runner=RUNNER, workers=1, progress=False, figure_formats=()).as_json()
    return sc, spec, out, summary


def _protocols(out):
    """``{rNN/name: (protocol, frequency Hz)}`` of every record of the study."""
    out_ = {}
    for f in sorted(out.glob("replicas/*/runs/*.h5")):
        sc = storage.read_record(f).meta["scene"]
        out_[f"{f.parent.parent.name}/{f.stem}"] = (sc["protocol"], sc["atwood"]["frequency"])
    return out_


def test_the_plan_gives_every_frequency_one_segment_of_periods():
    sc, spec = study.load_study("demo", {**OVER, "study.modulation_time": 0.5})  # segment_periods wins
    assert spec.segment_periods == NSEG
    mine = resolve(spec, 12.0)
    runs = plan_mod.plan_runs(sc, mine)
    mods = [r for r in runs if r.role == plan_mod.MODULATED]
    assert sorted(r.freq for r in mods) == sorted(FREQS)
    for r in mods:
        assert r.scene.protocol.modulation_time * r.freq == pytest.approx(NSEG)
        assert lengths.periods(r) == pytest.approx(NSEG)
    # the hold lasts as long as the longest first run of its level (the slowest point's), the probes alike
    hold = next(r for r in runs if r.role == plan_mod.CREEP)
    assert hold.scene.protocol.t_w == pytest.approx(mine.t_w + NSEG / min(FREQS))
    assert plan_mod.probe_run(sc, mine, 3.0).scene.protocol.t_w == pytest.approx(mine.t_w + NSEG / min(FREQS))


@pytest.mark.parametrize("name", ["demo", "letter", "default", "tiny"])
def test_without_segment_periods_every_bundled_study_plans_as_before(name):
    over = {"study.sigma0": [2.0], "study.points": [[0.2, 400.0]], "study.t_w": 0.005,
            "study.modulation_time": 0.03, "study.threshold_sigma_max": 40.0} if name == "tiny" else {}
    if name != "tiny":
        over["study.segment_periods"] = 0  # the scenes that set it (letter), as they would plan without it
    try:
        sc, spec = study.load_study(name, over)
    except InputError:  # a scene without a [study] table
        pytest.skip(f"{name} has no [study] table")
    assert spec.segment_periods == 0.0
    mine = resolve(spec, 4.0 * max(spec.sigma0_fraction or (1.0,))) if spec.relative else spec
    for f in {f for _, f in spec.points}:
        assert spec.segment(f) == spec.modulation_time
    assert spec.first_hold() == spec.modulation_time
    for r in plan_mod.plan_runs(sc, mine):
        if r.role == plan_mod.MODULATED:
            assert r.scene.protocol.modulation_time == spec.modulation_time
        elif r.role == plan_mod.CREEP:
            assert r.scene.protocol.t_w == spec.t_w + spec.modulation_time


@pytest.mark.parametrize("over, field", [
    ({"study.segment_periods": 4.0}, "study.segment_periods"),  # under the drift estimate's 8 periods
    ({"study.segment_periods": -8.0}, "study.segment_periods"),
    ({"study.segment_periods": "eight"}, "study.segment_periods"),
    ({"study.segment_periods": 16.0, "study.max_periods": 12.0}, "study.max_periods"),  # the cap below one segment
])
def test_a_bad_segment_is_refused_when_the_study_is_loaded(over, field):
    with pytest.raises(InputError) as err:
        study.load_study("demo", {**OVER, **over})
    assert err.value.field == field
    assert str(err.value).startswith(f"{field} = ")


def test_segments_in_periods_let_every_frequency_be_lengthened_to_the_cap(in_periods):
    sc, spec, out, s = in_periods
    recs = _protocols(out)
    mods = {k: (p["modulation_time"], f) for k, (p, f) in recs.items() if "/mod_" in k}
    for k, (tm, f) in mods.items():
        n = tm * f / NSEG
        assert n == pytest.approx(round(n)) and round(n) >= 1 and tm * f <= CAP + 1e-9  # whole segments, capped
    # the fastest point was lengthened past its first segment: in seconds it could not have been
    assert any(tm * f > NSEG + 1e-9 for tm, f in mods.values() if f == max(FREQS))
    assert spec.modulation_time * max(FREQS) > CAP
    # every run is decided, or its next segment would pass the cap
    undecided = sum(p["states"]["undecided"] for p in s["points"])
    capped = sum(1 for tm, f in mods.values() if (tm + NSEG / f) * f > CAP + 1e-9)
    assert undecided <= capped
    # each hold covers the longest modulated run of its replica's level
    for k, (p, _) in recs.items():
        if "/creep_" in k:
            rep = k.split("/")[0]
            assert p["t_w"] == pytest.approx(spec.t_w + max(tm for m, (tm, _) in mods.items()
                                                            if m.startswith(rep + "/")))
    for p in s["points"]:
        assert NSEG - 1e-9 <= p["periods"] <= CAP + 1e-9
    assert s["study"]["segment_periods"] == NSEG


def test_a_rerun_keeps_every_length_reached(in_periods):
    sc, spec, out, s = in_periods
    before = _protocols(out)
    again = study.run_study(sc, spec, out, runner=RUNNER, workers=1, progress=False, figure_formats=()).as_json()
    assert all(v["reused"] for v in again["runs"].values())
    assert _protocols(out) == before
    assert summary_differences(s, again) == []


def test_checkpoints_fall_on_every_frequencys_segment_ends():
    sc, spec = study.load_study("demo", {**OVER, "study.points": [[0.02, 40.0], [0.02, 100.0], [0.02, 250.0]]})
    mine = resolve(spec, 12.0)
    at = scene_mod.with_overrides(sc, {"protocol.sigma0": mine.sigma0[0]})
    ci = plan_mod.segment_checkpoint_interval(at, mine)
    assert ci is not None
    g = round(ci / sc.sampling.interval)
    for _, f in mine.points:
        for k in (1, 2, 3):
            end = scene_mod.sample_count(at, at.ramp_time + mine.t_w + k * mine.segment(f))
            assert end % g == 0, (f, k)
