"""The stage contracts: each declaration matches its input file, and a broken contract stops before LAMMPS acts."""

import re
from pathlib import Path

import pytest

from vane_dem import dem, scene
from vane_dem.dem import profile, templates
from vane_dem.dem.triggers import Grid, Periodic, Tick
from vane_dem.errors import RunError

FILE_STAGES = [templates.PACK, templates.VANE, templates.RUN, templates.RESUME, templates.STAGE, templates.RECORD,
               templates.RIGID, templates.TWO_GRAINS]
INPUT_FILES = sorted(p.name for p in templates.INPUTS.glob("*.in"))
REFERENCE = re.compile(r"\$\{(\w+)\}|\bv_(\w+)")


def _own_reads(name):
    """Variables a file's own command lines read before defining them (its include files not followed)."""
    reads, defines = set(), set()
    for line in (templates.INPUTS / name).read_text().splitlines():
        cmd = line.split("#", 1)[0]
        reads |= {a or b for a, b in REFERENCE.findall(cmd)} - defines
        if cmd.split()[:1] == ["variable"]:
            defines.add(cmd.split()[1])
    return reads


def _needs_block(name):
    """Words of the '# Needs:' line and its indented continuation lines."""
    words, inside = set(), False
    for line in (templates.INPUTS / name).read_text().splitlines():
        if line.startswith("# Needs:"):
            inside = True
        elif not line.startswith("#  "):
            inside = False
        if inside:
            words |= set(re.findall(r"\w+", line))
    return words


@pytest.mark.parametrize("stage", FILE_STAGES, ids=lambda s: s.name)
def test_file_stage_declares_what_its_file_reads_defines_and_yields(stage):
    reads, defines, yields = templates.file_contract(stage.parts[0].name)
    assert stage.reads == reads
    assert stage.defines == defines
    assert stage.yields == yields


def test_every_input_file_has_a_stage_or_is_included():
    staged = {s.parts[0].name for s in FILE_STAGES}
    included = {"common.in", "contact.in"}  # read through include (and by analysis/baseline.py's BARE as parts)
    assert set(INPUT_FILES) == staged | included


@pytest.mark.parametrize("name", INPUT_FILES)
def test_needs_line_names_every_variable_the_file_reads(name):
    assert _own_reads(name) <= _needs_block(name), f"{name}: '# Needs:' lacks {sorted(_own_reads(name) - _needs_block(name))}"


@pytest.mark.parametrize("over", [{}, {"grains.tangential": "linear_history"}, {"grains.pair_style": "gran/hertz/history", "grains.tangential": "mindlin"}])
def test_python_sets_only_variables_the_contact_files_read(over):
    sc = scene.load_scene("tiny", over)
    read = templates.file_contract("common.in")[0] | templates.file_contract("contact.in")[0]
    assert set(dem.contact_variables(sc, sc.cell.H)) == read


def test_linear_history_stiffness_is_the_hertz_linearisation():
    sc = scene.load_scene("tiny", {"grains.tangential": "linear_history"})
    kt = scene.hertz_linearisation(sc).k_tangential
    assert f"tangential linear_history {kt!r} 1.0 0.5 " in dem.contact_variables(sc, sc.cell.H)["paircoeff"]


class _FakeLammps:
    """Records what would reach LAMMPS."""

    def __init__(self, thermo=None):
        self.sent = []
        self._thermo = thermo or {}

    def extract_setting(self, name):
        return {"world_rank": 0, "world_size": 1}[name]

    def command(self, line):
        self.sent.append(line)

    def file(self, path):
        self.sent.append(f"<{Path(path).name}>")

    def last_thermo(self):
        return self._thermo

    def close(self):
        pass


@pytest.fixture
def fake(monkeypatch):
    box = {}

    def new():
        box["lmp"] = _FakeLammps(box.get("thermo"))
        return box["lmp"]

    monkeypatch.setattr(profile, "new_lammps", new)
    return box


def test_missing_variable_is_refused_before_lammps_reads_anything(fake):
    with profile.Lammps(scene.load_scene("tiny")) as lmp:
        with pytest.raises(RunError, match="record.in needs the variables T"):
            templates.RECORD.run(lmp, {"nsample": 10, "tip": 3})
        assert fake["lmp"].sent == []


def test_variable_no_file_reads_is_refused(fake):
    with profile.Lammps(scene.load_scene("tiny")) as lmp:
        with pytest.raises(RunError, match="does not read: E"):
            templates.RIGID.run(lmp, {"bodyfile": "b.txt", "E": 1e7})
        assert fake["lmp"].sent == []


def test_stage_sets_values_in_order_then_reads_its_file(fake):
    sc = scene.load_scene("tiny")
    with profile.Lammps(sc) as lmp:
        contact = dem.contact_variables(sc, sc.cell.H)
        templates.RUN.run(lmp, {"omp": contact.pop("omp"), "datafile": "p.data"})
        sent = fake["lmp"].sent
        assert sent[0] == f'variable inputs string "{templates.INPUTS}"'
        assert sent[-1] == "<run.in>"
        values = {**contact, "tip": 3, "fx": templates.Formula("-2.0*time*y[3]"),
                  "fy": templates.Formula("2.0*time*x[3]"), "bodyfile": "b.txt"}
        templates.STAGE.run(lmp, values)
        assert [s.split()[1] for s in sent[4:-1]] == list(values)  # inputs, omp, datafile, <run.in>, then these
        assert 'variable fy equal "2.0*time*x[3]"' in sent and 'variable dt string "%r"' % values["dt"] in sent
        assert sent[-1] == "<stage.in>"
        templates.RECORD.run(lmp, {"T": templates.Formula("2.0*time"), "nsample": 10, "tip": 3})
        assert sent[-1] == "<record.in>"


def test_inline_stage_fields_are_checked_and_written_exactly(fake):
    with profile.Lammps(scene.load_scene("tiny")) as lmp:
        lmp.defined.add("dd")
        with pytest.raises(RunError, match="fields"):
            templates.TOPUP.run(lmp, count=3, seed=7, overlap=0.1)
        templates.TOPUP.run(lmp, count=3, seed=7, overlap=2.2e-4 * 1.001, rho=2500.0)
        assert fake["lmp"].sent[0] == f"create_atoms 1 random 3 7 ins overlap {2.2e-4 * 1.001!r} maxtry 1000 units box"
        assert fake["lmp"].sent[2] == "set type 1 density 2500.0"


def test_inline_line_reading_an_undeclared_variable_is_a_definition_error():
    with pytest.raises(ValueError, match="not declared"):
        templates.Stage("bad", ("read_data ${datafile}",))


def test_thermo_lacking_a_declared_column_is_refused(fake):
    fake["thermo"] = {"Step": 1, "Time": 0.0, "c_kg": 0.0, "Atoms": 5}
    with profile.Lammps(scene.load_scene("tiny")) as lmp:
        lmp.thermo_columns = templates.PACK.yields
        with pytest.raises(RunError, match="lacks c_rg"):
            lmp.thermo()


def _fired(trigger, n=12, dt=0.1):
    return [k for k in range(1, n + 1) if trigger(Tick(done=k, total=n, time=k * dt, before=(k - 1) * dt))]


def test_periodic_trigger():
    assert _fired(Periodic(4, last=False)) == [4, 8]
    assert _fired(Periodic(4)) == [4, 8, 12]
    assert _fired(Periodic(4, last=False, end=True, also=3)) == [3, 4, 8, 12]
    assert _fired(Periodic(0)) == []


def test_grid_trigger_fires_at_the_first_sample_at_or_after_each_point():
    # samples every 0.1 s; points at 0.25, 0.55, 0.85, 1.15: the first samples at or after them are 3, 6, 9, 12
    assert _fired(Grid(0.25, 0.3)) == [3, 6, 9, 12]
    # a point on a sample fires there, within float rounding of sums of the sampling interval
    assert _fired(Grid(0.3, 0.3)) == [3, 6, 9, 12]
    # points closer than a sample: one firing per sample that passes any
    assert _fired(Grid(0.0, 0.04)) == list(range(1, 13))
    # a resumed run (its first tick's before is the checkpoint's time) fires where the whole run does
    whole = _fired(Grid(0.25, 0.3))
    resumed = [k for k in range(6, 13) if Grid(0.25, 0.3)(Tick(done=k, total=12, time=k * 0.1, before=(k - 1) * 0.1))]
    assert resumed == [k for k in whole if k >= 6]
    with pytest.raises(ValueError, match="spacing"):
        Grid(0.0, 0.0)
