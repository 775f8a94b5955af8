"""Documented values run, impossible or unbounded ones are refused: one line, exit code 2, before LAMMPS, nothing written.

Issue items 8 (values): ``inf`` where it is documented (``protocol.ramp_rate``,
``numerics.checkpoint_interval``) reaches the provenance as ``"inf"`` instead of
a traceback and a stub record; a run without end, beyond a cost bound, with
more grains than fit, an aliased modulation, a sampling interval under one
timestep or a skin beyond the cell is refused; ``run`` refuses ``study.*``.
Every case but one runs no LAMMPS (``no_lammps``); one bare-vane run shows
that ``inf`` now runs and reads back.
"""

import json
import math

import pytest

from vane_dem import cli, dem, provenance, scene, storage
from vane_dem.errors import InputError

TINY = scene.load_scene("tiny")
DT = scene.derive(TINY).dt  # the tiny scene's run timestep, s

# (--set values, the field the one-line refusal must name)
REFUSED = {
    # no end: 5e305 and 1e306 steps, and a ramp whose duration overflows to inf
    "t_w_1e300": (["protocol.t_w=1e300"], "protocol.t_w"),
    "ramp_rate_1e-300": (["protocol.ramp_rate=1e-300"], "protocol.ramp_rate"),
    "ramp_rate_denormal": (["protocol.ramp_rate=5e-324"], "protocol.ramp_rate"),
    # a skin of 100 d in a cell of radius 4.5 d
    "skin_100d": (["numerics.skin=100d"], "numerics.skin"),
    # a billion grains: as TOML writes it (a float), as an integer, and in a cell they fit (then the cost bound)
    "count_1e9": (["grains.count=1e9"], "grains.count"),
    "count_10**9": (["grains.count=1000000000"], "grains.count"),
    "count_1e8_big_cell": (["grains.count=100000000", "cell.R=0.05", "cell.H=0.2"], "grains.count"),
    # the nominal fill height fits at phi_nominal 0.73, the grains do not at random close packing
    "count_over_rcp": (["grains.phi_nominal=0.73", "grains.count=1150"], "grains.count"),
    # aliased modulations: 1e12 Hz, and a period of 2 timesteps (sampled every step)
    "frequency_1e12": (["atwood.frequency=1e12", "protocol.modulation_time=0.01"], "atwood.frequency"),
    "period_2_steps": ([f"sampling.interval={DT!r}", f"atwood.frequency={1 / (2 * DT)!r}",
                        "protocol.modulation_time=0.01"], "atwood.frequency"),
    "interval_1e-12": (["sampling.interval=1e-12"], "sampling.interval"),
    "dump_interval_1e-12": (["sampling.dump_interval=1e-12"], "sampling.dump_interval"),
    "study_override": (["study.sigma0=[1.0]"], "study.sigma0"),
    # a thousand simulated seconds: 5e8 steps, ~33 core-hours by the measured cost
    "cost_t_w_1000": (["protocol.t_w=1000.0"], "protocol.t_w"),
}


def _refused(capsys, argv, field, calls, tmp_path):
    rc = cli.main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert field in lines[0] and "Traceback" not in err, lines[0]
    assert not calls  # LAMMPS never started
    assert not any(tmp_path.iterdir()), list(tmp_path.iterdir())  # no record, no stub, no checkpoint
    return lines[0]


def _sets(values):
    return [a for v in values for a in ("--set", v)]


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_run_refuses_before_lammps(case, capsys, no_lammps, tmp_path):
    values, field = REFUSED[case]
    out = tmp_path / "run.h5"
    line = _refused(capsys, ["run", "tiny", "--out", str(out), *_sets(values)], field, no_lammps, tmp_path)
    if case.startswith("cost") or case == "count_1e8_big_cell":
        assert "core-hours" in line and "--max-core-hours = 24" in line, line  # the estimate, in the one line


def test_study_override_is_refused_by_prepare_too(capsys, no_lammps, tmp_path):
    line = _refused(capsys, ["prepare", "tiny", "--set", "study.points=[[0.1, 100.0]]"], "study.points", no_lammps,
                    tmp_path)
    assert "vane-dem study" in line


@pytest.mark.parametrize("values", [["protocol.t_w=1e300"], ["numerics.skin=100d"], ["sampling.interval=1e-12"],
                                    ["protocol.ramp_rate=5e-324"]])
def test_scene_show_refuses_the_scene_alike(values, capsys, tmp_path):
    # the scene itself is refused: no command computes with it (derive() used to overflow on inf steps)
    _refused(capsys, ["scene", "show", "tiny", *_sets(values)], values[0].split("=")[0], [], tmp_path)


def test_the_cost_bound_is_the_users_to_raise(capsys, no_lammps, tmp_path):
    argv = ["run", "tiny", "--out", str(tmp_path / "run.h5"), "--set", "protocol.t_w=1000.0", "--quiet"]
    with pytest.raises(AssertionError, match="must not start"):  # past every check: it reaches LAMMPS
        cli.main([*argv, "--max-core-hours", "100"])
    assert no_lammps == ["new_lammps"]
    no_lammps.clear()
    for bad in ("nan", "0", "-1"):
        _refused(capsys, [*argv, "--max-core-hours", bad], "--max-core-hours", no_lammps, tmp_path)


def test_the_step_bound_holds_whatever_the_cost_bound(capsys, no_lammps, tmp_path):
    t_w = 2 * scene.MAX_RUN_STEPS * DT  # twice the steps allowed
    line = _refused(capsys, ["run", "tiny", "--out", str(tmp_path / "run.h5"), "--set", f"protocol.t_w={t_w!r}",
                             "--max-core-hours", "inf"], "protocol.t_w", no_lammps, tmp_path)
    assert "at most 1e+10 steps" in line


def test_the_python_api_takes_the_same_bound(no_lammps, tmp_path):
    sc = scene.load_scene("tiny", {"protocol.t_w": 1000.0})
    with pytest.raises(InputError, match="core-hours") as exc:
        dem.run(sc, tmp_path / "run.h5")
    assert exc.value.field == "protocol.t_w" and str(exc.value).count("\n") == 0
    with pytest.raises(InputError, match="core-hours"):
        dem.run(TINY, tmp_path / "run.h5", max_core_hours=1e-6)
    assert not no_lammps and not any(tmp_path.iterdir())
    est = scene.check_run_cost(TINY)  # the estimate: steps x atoms x the measured cost per atom-step
    assert est == pytest.approx(scene.run_steps(TINY) * (TINY.n_grains_inserted + len(scene.vane_spheres(TINY)))
                                * 386e-9 / 3600)


@pytest.mark.parametrize("name", scene.BUNDLED)
def test_bundled_scenes_pass_every_bound(name):
    sc = scene.load_scene(name)
    assert scene.check_run_cost(sc) < 1.0  # minutes, not days
    assert scene.run_steps(sc) < scene.MAX_RUN_STEPS


def test_bounds_let_the_edges_through():
    # 5 samples a period (the study's tiny point), one sample a step, skin at half the radius, grains at 0.6
    ok = {"atwood.frequency": 400.0, "protocol.modulation_time": 0.01}
    assert scene.load_scene("tiny", ok).atwood.frequency == 400.0
    assert scene.load_scene("tiny", {"sampling.interval": DT}).sampling.interval == DT
    assert scene.load_scene("tiny", {"numerics.skin": "2.25 d"}).numerics.skin == pytest.approx(0.5 * TINY.cell.R)
    assert scene.load_scene("tiny", {"grains.phi_nominal": 0.73, "grains.count": 1000}).grains.count == 1000


def _strict(text):
    """JSON as the standard writes it: Infinity and NaN are not numbers there."""
    return json.loads(text, parse_constant=lambda c: pytest.fail(f"non-standard JSON constant {c}"))


INF_SETS = ["protocol.ramp_rate=inf", "numerics.checkpoint_interval=inf"]


def test_inf_overrides_are_written_as_the_string_inf_and_load_again():
    overrides = dict(scene.parse_override(s) for s in INF_SETS)
    assert overrides == {"protocol.ramp_rate": math.inf, "numerics.checkpoint_interval": math.inf}
    provenance.note_invocation(["run", "tiny"], overrides)
    try:
        text = storage.to_json(provenance.collect(scene=TINY))  # refused non-finite floats before
    finally:
        provenance.note_invocation([], {})
    back = _strict(text)["overrides"]
    assert back == {"protocol.ramp_rate": "inf", "numerics.checkpoint_interval": "inf"}
    # read back, the overrides give the same scene again
    assert scene.load_scene("tiny", back) == scene.load_scene("tiny", overrides)
    assert provenance.json_safe({"a": [-math.inf, math.nan, 1.5], "b": (2,)}) == {"a": ["-inf", "nan", 1.5],
                                                                                 "b": [2]}


def test_scene_show_json_with_inf_is_standard_json(capsys):
    assert cli.main(["scene", "show", "tiny", "--json", *_sets(INF_SETS)]) == 0
    d = _strict(capsys.readouterr().out)
    assert d["protocol"]["ramp_rate"] == "inf" and d["numerics"]["checkpoint_interval"] == "inf"


@pytest.mark.lammps
def test_inf_runs_and_its_record_reads_back(tmp_path, capsys):
    """The one LAMMPS run: the bare vane (no grains, seconds) with both documented infinities."""
    out = tmp_path / "run.h5"
    argv = ["run", "tiny", "--out", str(out), "--quiet", "--set", "grains.count=0", "--set", "protocol.t_w=0.005",
            *_sets(INF_SETS)]
    assert cli.main(argv) == 0, capsys.readouterr().err
    rec = storage.read_record(out)
    assert rec.status == "complete" and len(rec["time"]) == scene.sample_count(scene.load_scene("tiny", {
        "grains.count": 0, "protocol.t_w": 0.005}))
    prov = rec.meta["provenance"]
    assert prov["overrides"]["protocol.ramp_rate"] == prov["overrides"]["numerics.checkpoint_interval"] == "inf"
    assert rec.meta["scene"]["numerics"]["checkpoint_interval"] == "inf"
    assert rec.meta["run"]["checkpoint_every_samples"] == 0 and not dem.checkpoint_dir(out).exists()
    assert not scene.differences(scene.from_dict(rec.meta["scene"]),
                                 scene.load_scene(prov["scene"]["origin"], prov["overrides"]))
    # the record is whole: a rerun is told it is complete, not blocked by a stub
    assert cli.main([*argv, "--resume"]) == 0 and "already complete" in capsys.readouterr().err
