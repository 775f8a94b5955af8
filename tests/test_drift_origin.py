"""The drift-origin sweep (analysis/drift_origin.py) through the runner hook: variants and table (no LAMMPS).

The synthetic runner writes records of one fluidity model whatever the
contact law, so two tangential models must give the same points: what
differs between the variants is only what the script put in their scenes.
"""

import json
from pathlib import Path

import pytest

import vane_dem
from vane_dem import storage
from vane_dem.errors import InputError
from synthetic_runner import SyntheticRunner

import drift_origin

# a short version of the sweep: 3 replicas, one amplitude pair and two frequencies, no lengthening
EXTRA = {"study.replicas": 3, "study.points": [[0.02, 40.0], [0.04, 40.0], [0.04, 80.0]], "study.max_periods": 0,
         "study.modulation_time": 0.2, "study.t_w": 0.1}


@pytest.mark.slow  # kept out of the default run for its length: -m slow
def test_models_sweep_table_and_resume(tmp_path):
    variants = drift_origin.select(["models"], ["mindlin", "linear_history"])
    assert [v.name for v in variants] == ["mindlin", "linear_history"]
    rows = drift_origin.sweep(variants, tmp_path, extra=EXTRA, runner=SyntheticRunner(), workers=2, progress=False)
    assert [r["variant"] for r in rows] == ["mindlin", "linear_history"]
    runs = tmp_path / "models" / "linear_history" / "replicas" / "r01" / "runs"
    rec = storage.read_record(next(runs.glob("mod_*.h5")))
    assert rec.meta["scene"]["run_contact"]["tangential"] == "linear_history"
    a, b = rows
    assert len(a["points"]) == 3 and a["points"] == b["points"]  # the synthetic DEM ignores the contact law
    assert all(p["fraction_drifting"] == 1.0 for p in a["points"])  # the letter's model drifts at every delta
    assert a["verdict"]["delta_exponent"]["status"] in ("agrees", "unresolved")
    md = (tmp_path / "table.md").read_text()
    assert "| models | linear_history | 3 |" in md and "0.04 @ 80 Hz" in md
    saved = json.loads((tmp_path / "table.json").read_text())
    assert saved["variants"] == rows
    cs = rows[1]["core_seconds"]  # every DEM record's wall time by kind of run: the synthetic ones keep none
    assert set(cs) == {"ramp", "creep", "mod", "total"} and cs["total"] == 0.0
    # paired on the same packings: the synthetic DEM gives the twin runs the same record, so nothing changes
    (pair,) = saved["paired"]
    assert pair["variant"] == "linear_history" and pair["sigma_Y_ratio"]["estimate"] == 1.0
    assert [(p["delta_level"], p["freq"], p["n_pairs"]) for p in pair["points"]] == [(0.02, 40.0, 3), (0.04, 40.0, 3),
                                                                                     (0.04, 80.0, 3)]
    for p in pair["points"]:
        assert p["strain_per_cycle_change"]["estimate"] == 0.0 and p["reference_strain_per_cycle"]["estimate"] > 0
        assert p["states"] == p["reference_states"] and "drifting" in p["states"]  # the study's own states
        assert set(p["states"]) <= {"drifting", "undecided"}  # nothing arrests in the letter's model
        # a twin's excess cannot be shown smaller than itself: each bound is hi / lo of one interval, >= 1
        assert p["excess_ratio_bounds"] and all(b >= 1.0 for b in p["excess_ratio_bounds"])
        assert p["drift_ratio"]["estimate"] == 1.0 and p["drift_ratio"]["n"] == 3  # twins drift alike
    assert "Paired against `mindlin`" in md and " / " in md
    # within each replica the letter's model drifts in proportion to delta: local exponent ~1 from 0.02 to 0.04
    steps = saved["amplitude_steps"]["models/mindlin"]
    assert [s_["delta_levels"] for s_ in steps] == [[0.02, 0.04]] * 3
    for s_ in steps:
        assert 0.8 < s_["exponent"] < 1.3
        # the bound (from the excess over the hold) does not call the letter's model steep
        assert s_["exponent_lower_bound"] is None or s_["exponent_lower_bound"] < 2
    assert "`models/mindlin`: local exponent" in md and "0.02 -> 0.04" in md
    # what the repository keeps: the table, each variant's summaries and reports, no records
    drift_origin.keep_products(tmp_path, tmp_path / "kept", variants)
    kept = tmp_path / "kept"
    assert (kept / "table.md").read_text() == md
    assert (kept / "models" / "linear_history" / "replicas" / "r02" / "summary.json").is_file()
    assert not list(kept.rglob("*.h5"))
    # the table is rebuilt from the summaries alone (what --table-only does after an interrupted sweep)
    assert drift_origin.write_table(tmp_path, variants) == rows


@pytest.mark.slow  # kept out of the default run for its length: -m slow
def test_stiffness_trend_reads_the_models_reference_and_fits_across_kappa(tmp_path):
    # the synthetic DEM ignores E: the same packings drift alike at every stiffness, so b = 0 exactly
    extra = EXTRA | {"study.points": [[0.24, 40.0]]}
    drift_origin.sweep(drift_origin.select(["models"], ["mindlin"]) + drift_origin.select(["stiffness"], ["E_1e+08"])
                       + drift_origin.select(["timestep"], ["dt_0.1"]),
                       tmp_path, extra=extra, runner=SyntheticRunner(), workers=2, progress=False)
    st = json.loads((tmp_path / "table.json").read_text())["trends"]["stiffness"]
    assert [r["variant"] for r in st["settings"]] == ["E_1e+07", "E_1e+08"]
    assert st["settings"][0]["study"] == "models/mindlin"  # E = 1e7 Pa is the default scene: not run twice
    k7, k8 = (r["x"] for r in st["settings"])
    assert k8 / k7 == pytest.approx(10 ** (2 / 3), rel=1e-12)  # kappa = (E/P)^(2/3)
    assert all(r["n_used"] == r["n_beyond_hold"] == 3 for r in st["settings"])  # the letter's model creeps beyond every hold
    assert st["strain_per_cycle"]["exponent"]["estimate"] == pytest.approx(0.0, abs=1e-9)
    assert st["eta"]["exponent"]["estimate"] == pytest.approx(0.0, abs=1e-9)
    at = st["strain_per_cycle"]["at"]
    assert at["lo"] <= at["estimate"] <= at["hi"]
    assert st["settings"][0]["q"]["status"] in ("agrees", "unresolved")  # one amplitude: no exponent
    assert "Stiffness at delta/sigma0 = 0.24" in (tmp_path / "table.md").read_text()
    assert json.loads((tmp_path / "table.json").read_text())["trends"]["size"] is None  # one size: no trend
    # the time step: the same reading, dt = 0.25 t_R being the default scene, the value quoted at the finest step
    ts = json.loads((tmp_path / "table.json").read_text())["trends"]["timestep"]
    assert [(r["variant"], r["study"], r["x"]) for r in ts["settings"]] == [("dt_0.1", "timestep/dt_0.1", 0.1),
                                                                          ("dt_0.25", "models/mindlin", 0.25)]
    assert ts["at"] == 0.1 and ts["strain_per_cycle"]["exponent"]["estimate"] == pytest.approx(0.0, abs=1e-9)
    # mindlin_rescale's size trend starts from its own models study, not mindlin's: not run here, so no trend
    r2, r3 = drift_origin.select(["rescale_size"], None)
    assert r3.overrides == drift_origin._scaled(1.5) | {"run_contact.tangential": "mindlin_rescale"}
    assert drift_origin.study_of(tmp_path, r2) is None and drift_origin.study_of(tmp_path, r3) is None
    assert json.loads((tmp_path / "table.json").read_text())["trends"]["rescale_size"] is None
    assert drift_origin.pairs(tmp_path) == []  # mindlin alone in models, no size/R0_3d


@pytest.mark.parametrize("name", ["R0_3d", "R0_4d"])
def test_a_scaled_cell_can_drive_the_letters_amplitudes(name):
    """The tank's area grows with the torque per stress: the scaled cells' 0.24 sigma0 needs the base's immersion."""
    from vane_dem import study
    from vane_dem.study.specify.plan import plan_runs
    from vane_dem.study.specify.spec import resolve

    (v,) = drift_origin.select(["size"], [name])
    s = v.overrides["atwood.area"] / 1e-7
    base = drift_origin.BASE | {"study.points": [[0.24, 40.0]], "study.replicas": 1}
    sc, spec = study.load_study("letter", base | v.overrides)
    assert sc.vane.R0 == pytest.approx(2 * s ** (1 / 3) * sc.grains.diameter)  # area ~ R0^3
    sigma_Y = 12.0  # Pa: above the medians measured at R0 = 2 d and 3 d (9.7 and 10.9 Pa)
    runs = plan_runs(sc, resolve(spec, sigma_Y))
    amp = max(r.scene.atwood.amplitude for r in runs)
    assert 0 < amp < sc.atwood.immersion
    # without the scaled tank the same point cannot be driven (what the first R0 = 3 d study met)
    sc0, spec0 = study.load_study("letter", base | {k: x for k, x in v.overrides.items() if k != "atwood.area"})
    with pytest.raises(InputError, match="atwood.immersion"):
        plan_runs(sc0, resolve(spec0, sigma_Y))


def test_the_kept_table_rows_are_what_the_typed_reader_gives():
    """Every kept variant's row of table.json (its verdict, points, sigma_Y) read again through vane_dem.read_study."""
    import drift_tables

    kept_dir = Path(__file__).resolve().parents[1] / "analysis" / "drift_origin"
    rows = {(r["group"], r["variant"]): r for r in json.loads((kept_dir / "table.json").read_text())["variants"]}
    checked = 0
    for v in drift_origin.VARIANTS:
        d = drift_origin.folder(kept_dir, v)
        if (d / "summary.json").is_file() and (v.group, v.name) in rows:
            new = json.loads(json.dumps(drift_tables.row(v, vane_dem.read_study(d))))
            assert new == {k: rows[(v.group, v.name)][k] for k in new}, (v.group, v.name)
            checked += 1
    assert checked >= 18
