"""Bad input is refused in one line, exit code 2, before LAMMPS starts."""

import dataclasses

import pytest

from vane_dem import cli, dem, scene

GOOD_TINY = """
seed = 5
[cell]
R = "4.5 d"
H = "14 d"
[grains]
diameter = 2.0e-4
count = 300
[vane]
R0 = "2 d"
H0 = "2 d"
thickness = "0.5 d"
depth = "2 d"
[atwood]
pulley_radius = 1e-3
area = 1e-8
immersion = 1e-3
[protocol]
sigma0 = 2.0
t_w = 0.01
[sampling]
interval = 5e-4
"""

SET_CASES = [
    ("vane.R0=8d", "vane.R0"),                      # vane wider than the cell
    ("vane.depth=20d", "vane.depth"),               # deeper than the packing
    ("vane.depth=0.5d", "vane.depth"),              # blades stick out
    ("numerics.dt_fraction=0.5", "numerics.dt_fraction"),
    ("atwood.mass=-1.0", "atwood.mass"),            # negative mass
    ("atwood.mass=1.0", "atwood.mass"),             # inconsistent with sigma0
    ("atwood.amplitude=2e-3", "atwood.amplitude"),  # mass leaves the water
    ("cell.foo=1", "cell.foo"),                     # unknown key
    ("foo.bar=1", "foo.bar"),                       # unknown section
    ("cell.R=true", "cell.R"),                      # wrong type
    ('grains.density="heavy"', "grains.density"),
    ("protocol.sigma0=nan", "protocol.sigma0"),
    ("cell.R=inf", "cell.R"),
    ("cell.H=0", "cell.H"),
    ("grains.diameter=-1e-4", "grains.diameter"),
    ("seed=1.5", "seed"),
    ('seed="abc"', "seed"),
    ("grains.count=-5", "grains.count"),
    ("grains.count=2.5", "grains.count"),
    ('grains.tangential="hookean"', "grains.tangential"),
    ('atwood.waveform="square"', "atwood.waveform"),
    ("grains.poisson_ratio=0.6", "grains.poisson_ratio"),
    ("grains.restitution=0", "grains.restitution"),
    ("run_contact.restitution=1.5", "run_contact.restitution"),
    ("numerics.run_dt_fraction=0.5", "numerics.run_dt_fraction"),
    ("numerics.run_dt_fraction=-0.1", "numerics.run_dt_fraction"),
    ("numerics.run_skin=-1e-5", "numerics.run_skin"),
    ('numerics.run_skin="3 d"', "numerics.run_skin"),  # beyond half the tiny cell's radius
    ("grains.polydispersity=0.7", "grains.polydispersity"),
    ("sampling.interval=10.0", "sampling.interval"),
    ('cell.R="abc d"', "cell.R"),
    ("numerics.max_omega=1e9", "numerics.max_omega"),
    ("vane.blades=1", "vane.blades"),
    ("grains.count=100000", "grains.count"),        # does not fit in the cell
    ("protocol.ramp_rate=-1", "protocol.ramp_rate"),
    ("atwood.frequency=0", "atwood.frequency"),     # with modulation_time below
    ("sigma0", "--set"),                            # no '='
    # a creep protocol that must stay below the packing's measured threshold
    ("protocol.below_threshold=true", "protocol.sigma_Y"),   # ... but no threshold given
    ('protocol.below_threshold="yes"', "protocol.below_threshold"),
    ("numerics.checkpoint_interval=-1.0", "numerics.checkpoint_interval"),
    ("numerics.checkpoint_interval=nan", "numerics.checkpoint_interval"),
    ("numerics.neigh_one=0", "numerics.neigh_one"),
    ("protocol.sigma_Y=-3.0", "protocol.sigma_Y"),
]


def _check(capsys, argv, field, calls):
    rc = cli.main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert field in lines[0]
    assert not calls
    return lines[0]


#: every scene key a --set can name
KNOWN_KEYS = {f"{sec}.{f.name}" for sec, cls in scene.SECTIONS.items() for f in dataclasses.fields(cls)} | {"seed"}


@pytest.mark.parametrize("setting,field", SET_CASES)
def test_bad_set(setting, field, capsys, no_lammps, tmp_path):
    extra = ["--set", "protocol.modulation_time=0.01"] if setting.startswith("atwood.frequency") else []
    line = _check(capsys, ["run", "tiny", "--out", str(tmp_path / "x.h5"), "--set", setting, *extra], field, no_lammps)
    if setting.split("=")[0] in KNOWN_KEYS:
        # a case on a real field must be refused for its value: after a rename of the
        # field it would still pass, as an "unknown field", and test nothing
        assert "unknown" not in line, line


FILE_CASES = [
    (GOOD_TINY.replace("count = 300", "count = 300\nfill_height = 1e-3"), "fill_height"),
    (GOOD_TINY + "\n[extra]\nx = 1\n", "extra"),
    (GOOD_TINY.replace('R = "4.5 d"\n', ""), "cell.R"),            # missing required field
    (GOOD_TINY.replace("seed = 5", ""), "seed"),                     # no seed
    (GOOD_TINY.replace("[cell]", "[cell"), "SCENE"),                 # not TOML
    (GOOD_TINY.replace("count = 300", "count = 300\ncolour = 'red'"), "grains.colour"),
]


FILE_CASES += [
    (GOOD_TINY.replace('[vane]\nR0 = "2 d"\nH0 = "2 d"\nthickness = "0.5 d"\ndepth = "2 d"\n', ""), "vane."),  # no [vane]
    (GOOD_TINY.replace("[sampling]\ninterval = 5e-4\n", ""), "sampling.interval"),                        # no [sampling]
    (GOOD_TINY.replace("interval = 5e-4", "interval = 5e-4\n[numerics]\ndt_fraction = 0.9"), "numerics.dt_fraction"),
]


@pytest.mark.parametrize("text,field", FILE_CASES)
def test_bad_file(text, field, capsys, no_lammps, tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(text)
    _check(capsys, ["run", str(p), "--out", str(tmp_path / "x.h5")], field, no_lammps)


def test_good_file_is_accepted(capsys, tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(GOOD_TINY)
    assert cli.main(["scene", "show", str(p), "--json"]) == 0


def test_missing_file(capsys, no_lammps, tmp_path):
    _check(capsys, ["prepare", str(tmp_path / "nope.toml")], "SCENE", no_lammps)


def test_unwritable_output(capsys, no_lammps, tmp_path):
    blocker = tmp_path / "afile"
    blocker.write_text("")
    _check(capsys, ["run", "tiny", "--out", str(blocker / "x.h5")], "--out", no_lammps)
    _check(capsys, ["run", "tiny", "--out", str(tmp_path)], "--out", no_lammps)


def test_existing_output_without_overwrite(capsys, no_lammps, tmp_path):
    out = tmp_path / "x.h5"
    out.write_text("")
    _check(capsys, ["run", "tiny", "--out", str(out)], "--out", no_lammps)


def test_cli_usage_error_is_one_line(capsys, no_lammps):
    with pytest.raises(SystemExit) as e:
        cli.main(["run", "tiny"])  # --out missing
    assert e.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_sigma0_above_measured_threshold(capsys, no_lammps, tmp_path):
    # a creep run below threshold, with the threshold measured by a ramp (dem_analysis.threshold_stress)
    argv = ["run", "tiny", "--out", str(tmp_path / "x.h5"), "--set", "protocol.below_threshold=true",
            "--set", "protocol.sigma_Y=8.0", "--set", "protocol.sigma0=9.0"]
    _check(capsys, argv, "protocol.sigma0", no_lammps)
    _check(capsys, argv[:-2] + ["--set", "protocol.sigma0=8.0"], "protocol.sigma_Y", no_lammps)


def test_resume_and_overwrite_together(capsys, no_lammps, tmp_path):
    _check(capsys, ["run", "tiny", "--out", str(tmp_path / "x.h5"), "--resume", "--overwrite"], "--resume", no_lammps)


def test_resume_of_a_file_that_is_not_a_record(capsys, no_lammps, tmp_path):
    out = tmp_path / "x.h5"
    out.write_text("not hdf5")
    _check(capsys, ["run", "tiny", "--out", str(out), "--resume"], "--out", no_lammps)


HERTZ = ["--set", "grains.pair_style=gran/hertz/history", "--set", "grains.tangential=mindlin"]


@pytest.mark.parametrize("setting,field,value", [
    ('grains.tangential="linear_history"', "grains.tangential", "linear_history"),
    ('run_contact.tangential="mindlin_rescale"', "run_contact.tangential", "mindlin_rescale"),
    ('run_contact.tangential="mindlin/force"', "run_contact.tangential", "mindlin/force"),
])
def test_a_tangential_model_gran_hertz_history_ignores_is_refused(setting, field, value, capsys, no_lammps, tmp_path):
    """gran/hertz/history has one tangential model: naming another is refused in one line, not silently ignored."""
    line = _check(capsys, ["run", "tiny", "--out", str(tmp_path / "x.h5"), *HERTZ, "--set", setting], field, no_lammps)
    assert value in line and "gran/hertz/history" in line and "mindlin" in line and "granular" in line, line
    # the same setting under pair_style granular is a run (it reaches LAMMPS)
    with pytest.raises(AssertionError, match="must not start"):
        cli.main(["run", "tiny", "--out", str(tmp_path / "y.h5"), "--set", setting, "--quiet"])


def test_the_guard_sits_where_lammps_starts(no_lammps, tmp_path, monkeypatch):
    """Good input reaches the patched new_lammps (conftest's no_lammps): the refusals above are not vacuous."""
    monkeypatch.setenv("VANE_DEM_CACHE", str(tmp_path))  # empty cache: prepare must start LAMMPS
    with pytest.raises(AssertionError, match="must not start"):
        dem.prepare(scene.load_scene("tiny"))
    assert no_lammps == ["new_lammps"]
