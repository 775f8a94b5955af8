"""The cost of every point, observed: core-seconds from the records' own wall times.

The timed synthetic runner writes records whose ``wall_time`` grows by a
known amount a sample for each role, run on a known number of MPI ranks,
from a packing of known preparation time; every point's ``core_seconds``
must be the sum the module :mod:`vane_dem.study.over_replicas.cost` describes, computed
here from those numbers and the records' lengths alone.
"""

import math
import shutil
import statistics

import pytest

from vane_dem import storage, study
from vane_dem.study.over_replicas import cost
from vane_dem.study.judging import judge
from vane_dem.study.specify.plan import CREEP, MODULATED, RAMP
from synthetic_runner import DEMO_PLAIN, SyntheticRunner, TimedRunner

import cost_table

FREQS = (50.0, 100.0)
OVER = {**DEMO_PLAIN, "study.sigma0_fraction": [0.25], "study.points": [[0.04, FREQS[0]], [0.04, FREQS[1]]],
        "study.delta_fraction": True, "study.replicas": 3, "study.threshold_sigma_max": 40.0, "study.t_w": 0.2,
        "study.segment_periods": 8.0, "study.max_periods": 16.0, "study.sigma_D_probes": 1}
WALL = {"ramp": 1.0e-3, "creep": 2.0e-3, "modulated": 5.0e-3, "probe": 3.0e-3}  # s of wall time a sample
RANKS, PACKING = 2, 7.0  # MPI ranks of every run; s of wall time the packing took
RUNNER = TimedRunner(noise=2e-6, wall_per_sample=tuple(WALL.items()), mpi_ranks=RANKS, packing_wall_s=PACKING)


@pytest.fixture(scope="module")
def timed(tmp_path_factory):
    sc, spec = study.load_study("demo", OVER)
    out = tmp_path_factory.mktemp("cost") / "study"
    summary = study.run_study(sc, spec, out, runner=RUNNER, workers=1, progress=False, figure_formats=()).as_json()
    return sc, spec, out, summary


def _role(name: str) -> str:
    return {"ramp": "ramp", "creep_": "creep", "mod_": "modulated", "probe_": "probe"}[
        next(p for p in ("ramp", "creep_", "mod_", "probe_") if name.startswith(p))]


def _expected(out):
    """Per point (by frequency) the sum the cost module must give, from the known wall times and the records."""
    by_freq = {f: 0.0 for f in FREQS}
    total = packings = 0.0
    for rep in sorted((out / "replicas").iterdir()):
        recs = {f.stem: storage.read_record(f) for f in (rep / "runs").glob("*.h5")}
        core = {n: len(r["time"]) * WALL[_role(n)] * RANKS for n, r in recs.items()}
        mods = {n: recs[n].meta["scene"]["atwood"]["frequency"] for n in recs if n.startswith("mod_")}
        hold = sum(v for n, v in core.items() if n.startswith("creep_"))
        shared = sum(v for n, v in core.items() if n == "ramp" or n.startswith("probe_")) + PACKING * RANKS
        for n, f in mods.items():
            by_freq[f] += core[n] + hold / len(mods) + shared / len(mods)
        total += sum(core.values())
        packings += PACKING * RANKS
    return by_freq, total, packings


def test_every_point_costs_its_runs_and_its_shares(timed):
    _, _, out, s = timed
    by_freq, total, packings = _expected(out)
    assert total > 0
    for p in s["points"]:
        assert p["core_seconds"] == pytest.approx(by_freq[p["freq"]], rel=1e-12)
        parts = p["core_seconds_parts"]
        assert set(parts) == set(cost.PARTS)
        assert sum(parts.values()) == pytest.approx(p["core_seconds"], rel=1e-12)
        assert parts["packings"] == pytest.approx(3 * PACKING * RANKS / 2)  # 3 replicas, 2 points each
        assert p["units"]["core_seconds"] == "s"
    # nothing is counted twice or left out: every replica has a plan here
    assert sum(p["core_seconds"] for p in s["points"]) == pytest.approx(total + packings, rel=1e-12)
    tm = s["timing"]
    assert tm["runs_core_s"] == pytest.approx(total, rel=1e-12)
    assert tm["packings_core_s"] == pytest.approx(packings, rel=1e-12)
    assert tm["workers"] == 1
    assert tm["wall_s"] >= tm["runs_wall_s"] > 0 and tm["wall_s"] >= tm["analysis_wall_s"] > 0


def test_decided_replicas_and_decided_points(timed):
    _, spec, _, s = timed
    for p in s["points"]:
        st = p["states"]
        assert p["decided_replicas"] == st["drifting"] + st["arrested"] + st["flowing"]
        assert p["decided_replicas"] == sum(r["state"] != "undecided" for r in p["runs"])
        lo, hi = p["strain_per_cycle_gmean_ci"]
        within = (not st["drifting"]) or (lo is not None and (hi - lo) / (2 * p["strain_per_cycle_gmean"])
                                          <= spec.target_ci)
        assert p["decided"] == (p["decided_replicas"] == p["n_replicas"] and within)
    assert any(p["decided"] for p in s["points"])  # the report's line below has numbers to give


def test_the_report_opens_its_cost_section_with_the_median_and_worst_decided_point(timed):
    _, _, out, s = timed
    text = (out / "report.md").read_text()
    section = text[text.index("## What each point cost"):]
    first = next(line for line in section.splitlines()[1:] if line.strip())
    decided = [p for p in s["points"] if p["decided"]]
    worst = max(decided, key=lambda p: p["core_seconds"])
    med = statistics.median(p["core_seconds"] for p in decided)
    assert first.startswith("Core-seconds per decided point: median ")
    assert f"median {med:.4g} core-s" in first and f"worst {worst['core_seconds']:.4g} core-s" in first
    assert f"`{worst['name']}`" in first and f"{len(decided)} of {len(s['points'])} points decided" in first
    # then the points every replica of which is decided, whatever the drift's interval
    every = [p for p in s["points"] if p["decided_replicas"] == p["n_replicas"]]
    assert len(every) >= len(decided)
    second = section.splitlines()[section.splitlines().index(first) + 1]
    worst = max(every, key=lambda p: p["core_seconds"])
    assert second.startswith("Core-seconds per point decided on every replica")
    assert f"median {statistics.median(p['core_seconds'] for p in every):.4g} core-s" in second
    assert f"worst {worst['core_seconds']:.4g} core-s (`{worst['name']}`)" in second
    assert f"{len(every)} of {len(s['points'])} points." in second


@pytest.mark.slow  # kept out of the default run for its length: -m slow
def test_a_rerun_reads_the_same_cost_from_the_records(timed):
    sc, spec, out, s = timed
    again = study.run_study(sc, spec, out, runner=RUNNER, workers=1, progress=False, figure_formats=()).as_json()
    assert all(v["reused"] for v in again["runs"].values())  # nothing ran: the records' own wall times say it
    assert [p["core_seconds"] for p in again["points"]] == [p["core_seconds"] for p in s["points"]]
    assert again["timing"]["runs_core_s"] == s["timing"]["runs_core_s"]


def test_a_record_without_wall_times_leaves_the_cost_unknown(tmp_path):
    sc, spec = study.load_study("demo", OVER)
    from vane_dem.study.specify.spec import resolve
    from vane_dem.study.specify.plan import plan_runs

    mine = resolve(spec, 12.0)
    runs = [r for r in plan_runs(sc, mine) if r.role in (RAMP, CREEP, MODULATED)]
    for r in runs:  # the hold left without wall times: the points of its level cannot be costed
        (SyntheticRunner() if r.role == CREEP else RUNNER).run(r.scene, tmp_path / f"{r.name}.h5", None)
    rc = cost.replica_cost(0, runs, [r.name for r in runs], tmp_path)
    assert rc.packing_core_s == pytest.approx(PACKING * RANKS)
    assert rc.runs_core_s is None
    pcs = cost.point_costs([rc])
    assert len(pcs) == len(FREQS)
    for pc in pcs.values():
        assert pc.core_s is None and pc.parts["holds"] is None and pc.parts["runs"] is not None
        assert "creep_" in pc.reason
    # and a record that is not there at all
    missing = cost.record_cost(tmp_path / "nothing.h5")
    assert missing.core_s is None and missing.why


def test_point_decided_needs_every_replica_and_the_target():
    st = {"drifting": 3, "arrested": 0, "flowing": 0, "undecided": 0}
    assert judge.point_decided(st, 3, 1.0, [0.8, 1.2], 0.3)
    assert not judge.point_decided(st, 3, 1.0, [0.5, 1.5], 0.3)  # +-50 %
    assert not judge.point_decided(st, 3, 1.0, [None, None], 0.3)  # no interval
    assert not judge.point_decided({**st, "drifting": 2, "undecided": 1}, 3, 1.0, [0.9, 1.1], 0.3)
    assert judge.point_decided({"drifting": 0, "arrested": 2, "flowing": 1, "undecided": 0}, 3, None, None, 0.3)
    assert not judge.point_decided(st, 0, None, None, 0.3)
    assert math.isclose(judge.relative_half_width(2.0, [1.0, 3.0]), 0.5)


def _projection_parts(tm: dict) -> tuple[float, float, float]:
    """The cost table's stated model from a summary's ``timing``: work (core-s), core occupancy, analysis core-s."""
    work = tm["runs_core_s"] + tm["packings_core_s"]
    return work, min(1.0, work / (tm["workers"] * tm["runs_wall_s"])), tm["analysis_wall_s"] * tm["workers"]


def test_the_cost_table_projects_from_the_measured_study(timed):
    """analysis/cost_table.py: measured numbers as the summary gives them, projections by its stated model."""
    _, _, out, s = timed
    row = cost_table.study_row("synthetic", out)
    tm = s["timing"]
    assert row["replicas"] == 3 and row["points"] == 2 and row["tangential"] == "mindlin_rescale/force"
    decided = [p["core_seconds"] for p in s["points"] if p["decided"]]
    assert row["points_decided"] == len(decided)
    assert row["decided_point_core_s_median"] == (statistics.median(decided) if decided else None)
    on_all = [p["core_seconds"] for p in s["points"] if p["decided_replicas"] == p["n_replicas"]]
    assert row["points_decided_on_all_replicas"] == len(on_all)
    assert row["point_decided_on_all_core_s_median"] == (statistics.median(on_all) if on_all else None)
    # the critical path, from the known wall times: packing, ramp, probes, and a hold followed by its longest run
    chains = []
    for rep in sorted((out / "replicas").iterdir()):
        recs = {f.stem: storage.read_record(f) for f in (rep / "runs").glob("*.h5")}
        core = {n: len(r["time"]) * WALL[_role(n)] * RANKS for n, r in recs.items()}
        probes = sum(v for n, v in core.items() if n.startswith("probe_"))
        hold_mod = max(v + max(core[m] for m in core if m.startswith("mod_")) for n, v in core.items()
                       if n.startswith("creep_"))  # one level here
        chains.append(PACKING * RANKS + core["ramp"] + probes + hold_mod)
    assert row["critical_path"]["core_s"] == pytest.approx(max(chains), rel=1e-12)
    work, occ, analysis = _projection_parts(tm)
    assert row["occupancy"] == pytest.approx(occ, rel=1e-12)
    assert row["projected_core_s"] == pytest.approx(64 / 3 * (work + analysis), rel=1e-12)
    for cores in (2, 64):
        spread = 64 / 3 * (work / occ + analysis) / cores
        assert row[f"projected_wall_s_{cores}_cores"] == pytest.approx(max(spread, max(chains) + analysis / 3),
                                                                       rel=1e-12)
    md = cost_table.markdown([row])
    assert md.count("\n") == 3 and "`demo` (mindlin_rescale/force) | 3 |" in md


def test_the_cost_table_of_a_folder_without_its_records(timed, tmp_path):
    """A study folder of only its products (records not kept): the law from the provenance, no critical path."""
    _, _, out, s = timed
    shutil.copy(out / "summary.json", tmp_path / "summary.json")
    row = cost_table.study_row("products", tmp_path)
    assert row["tangential"] == "mindlin_rescale/force"  # the demo scene's, built again from its text
    assert row["critical_path"]["core_s"] is None and "no costed records" in row["critical_path"]["reason"]
    tm = s["timing"]
    work, occ, analysis = _projection_parts(tm)
    spread = 64 / 3 * (work / occ + analysis) / 64
    assert row["projected_wall_s_64_cores"] == pytest.approx(spread, rel=1e-12)  # no floor to hold it up
