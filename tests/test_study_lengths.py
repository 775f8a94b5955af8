"""Run length set by the state: undecided runs are lengthened, their holds alike, until decided or capped.

Synthetic records (no LAMMPS) whose strain noise is large enough that one
short segment leaves most drifts undecided; the runner writes the longer
record afresh, with the same samples where the runs overlap (the model and
its noise are drawn in time order), as a DEM extension would.
"""

import math
from dataclasses import replace

import pytest

from vane_dem import storage, study
from vane_dem.fluidity import theory
from vane_dem.study.running import lengths
from vane_dem.study.specify import plan as plan_mod
from synthetic_runner import DEMO_PLAIN, ScatteredRunner
from study_helpers import summary_differences

SEGMENT, CAP = 0.08, 24.0  # s, periods: at 100 Hz, 8 periods a segment and at most three segments
OVER = {**DEMO_PLAIN, "study.sigma0_fraction": [0.25], "study.points": [[0.01, 100.0], [0.04, 100.0]], "study.delta_fraction": True,
        "study.replicas": 2, "study.threshold_sigma_max": 40.0, "study.t_w": 0.2,
        "study.modulation_time": SEGMENT, "study.max_periods": CAP}
RUNNER = ScatteredRunner(noise=2e-5)


@pytest.fixture(scope="module")
def lengthened(tmp_path_factory):
    sc, spec = study.load_study("demo", OVER)
    out = tmp_path_factory.mktemp("lengths") / "study"
    summary = study.run_study(sc, spec, out, runner=RUNNER, workers=1, progress=False, figure_formats=("png",)).as_json()
    return sc, spec, out, summary


def _records(out):
    return {f"{f.parent.parent.name}/{f.stem}": storage.read_record(f) for f in sorted(out.glob("replicas/*/runs/*.h5"))}


def test_undecided_runs_are_lengthened_until_decided_or_capped(lengthened):
    sc, spec, out, s = lengthened
    recs = _records(out)
    mods = {k: r for k, r in recs.items() if "/mod_" in k}
    lengths_s = {k: r.meta["scene"]["protocol"]["modulation_time"] for k, r in mods.items()}
    assert any(v > SEGMENT + 1e-9 for v in lengths_s.values())  # the noise left some first segments undecided
    for k, v in lengths_s.items():
        n = round(v / SEGMENT)
        assert v == pytest.approx(n * SEGMENT) and 100.0 * v <= CAP + 1e-9  # whole segments, within the cap
    # every run is decided, or could not be lengthened again within the cap
    undecided = sum(p["states"]["undecided"] for p in s["points"])
    capped = sum(1 for v in lengths_s.values() if 100.0 * (v + SEGMENT) > CAP + 1e-9)
    assert undecided <= capped
    # each hold lasts as long as the longest modulated run of its replica at its sigma0
    for k, r in recs.items():
        if "/creep_" in k:
            rep = k.split("/")[0]
            longest = max(v for m, v in lengths_s.items() if m.startswith(rep + "/"))
            assert r.meta["scene"]["protocol"]["t_w"] == pytest.approx(spec.t_w + longest)
    # the summary says how long the runs were, against the theory's T_obs = sigma_D / delta
    for p in s["points"]:
        assert SEGMENT * p["freq"] - 1e-9 <= p["periods"] <= CAP + 1e-9
        assert p["periods_range"][0] <= p["periods"] <= p["periods_range"][1]
        assert p["T_obs_periods"] == pytest.approx(s["sigma_D"]["value"] / p["delta"], rel=0.5)


@pytest.mark.slow  # kept out of the default run for its length: -m slow
def test_a_rerun_continues_from_the_lengths_reached(lengthened):
    sc, spec, out, s = lengthened
    before = {k: len(r) for k, r in _records(out).items()}
    again = study.run_study(sc, spec, out, runner=RUNNER, workers=1, progress=False, figure_formats=("png",)).as_json()
    assert all(v["reused"] for v in again["runs"].values())  # nothing shortened, nothing run again
    assert {k: len(r) for k, r in _records(out).items()} == before
    assert summary_differences(s, again) == []


def test_to_lengthen_skips_decided_runs_and_respects_the_cap(lengthened):
    from vane_dem import scene as scene_mod
    from vane_dem.study.judging import judge
    from vane_dem.study.per_replica.analyse import measure_points, read_records
    from vane_dem.study.per_replica.results import RunInfo
    from vane_dem.study.specify.spec import resolve

    sc, spec, out, s = lengthened
    k, prefix, run_dir = 0, "r00/", out / "replicas/r00/runs"
    rsc = scene_mod.with_overrides(sc, {"seed": s["replica_list"][k]["seed"]})
    mine = resolve(spec, s["replica_list"][k]["sigma_Y"])
    runs = lengths.adopt_lengths(plan_mod.plan_runs(rsc, mine), mine, run_dir)
    info = {prefix + r.name: RunInfo(True, True, 0.0, None) for r in runs}
    assert lengths.to_lengthen(lengths.Replica(rsc, mine, runs, run_dir, None, prefix), info) == []  # all done
    # with the cap lifted, exactly the runs still undecided go on, by one segment, and their holds follow
    loose = replace(mine, max_periods=1e3)
    more = {r.name: r for r in lengths.to_lengthen(lengths.Replica(rsc, loose, runs, run_dir, None, prefix), info)}
    states = {p.name: judge.run_state(loose, p).state for p in measure_points(rsc, loose, runs, read_records(runs, run_dir), info)}
    assert {n for n in more if n.startswith("mod_")} == {n for n, st in states.items() if st == "undecided"}
    final = {r.name: plan_mod.run_length(more.get(r.name, r), loose) for r in runs if r.role != plan_mod.RAMP}
    for r in runs:
        if r.name in more and r.role == plan_mod.MODULATED:
            assert final[r.name] == pytest.approx(plan_mod.run_length(r, loose) + SEGMENT)
        if r.role == plan_mod.CREEP:
            assert final[r.name] == pytest.approx(max(final[m.name] for m in runs
                                                      if m.role == plan_mod.MODULATED and m.sigma0 == r.sigma0))
    assert theory.observation_periods(10.0, 0.1) == pytest.approx(100.0)
    assert math.isnan(theory.observation_periods(None, 0.1))


def test_the_replica_figure_is_written_and_linked(lengthened):
    _, _, out, _ = lengthened
    assert (out / "fig_replicas.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "](fig_replicas.png)" in (out / "report.md").read_text()


def test_the_figures_over_replicas_redraw_from_summary_json_alone(lengthened, tmp_path):
    from vane_dem import read_study
    from vane_dem.study.products.figure_index import REPLICA_FIGURES
    from vane_dem.study.products.figure_inputs import figure_inputs
    from vane_dem.study.products.per_replica import save_figure

    _, _, out, _ = lengthened
    inputs = figure_inputs(read_study(out))  # the file, not the study's live results
    assert inputs.runs and all(r.sigma0 > 0 and r.R_sigma > 0 for r in inputs.runs)
    drawn = 0
    for f in REPLICA_FIGURES:
        fig = f.draw(inputs)
        if (out / f"{f.stem}.png").exists():
            (again,) = save_figure(fig, tmp_path, f.stem, f.dpi)
            assert again.read_bytes() == (out / f"{f.stem}.png").read_bytes(), f.stem  # the same pixels, byte for byte
            drawn += 1
    assert drawn >= 1
