"""The wheel holds every subpackage, the bundled scenes and the LAMMPS inputs."""

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_package_list_matches_the_folders():
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(conf["packages"])
    on_disk = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "vane_dem").rglob("__init__.py")}
    assert on_disk <= listed, f"subpackages missing from pyproject's packages: {sorted(on_disk - listed)}"
    assert conf["package-dir"]["vane_dem.lammps_inputs"] == "lammps_inputs"
    assert listed - on_disk == {"vane_dem.lammps_inputs"}


def test_every_input_file_is_shipped():
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert conf["package-data"]["vane_dem.lammps_inputs"] == ["*.in"]
    assert {p.suffix for p in (ROOT / "lammps_inputs").iterdir()} == {".in"}
    assert sorted((ROOT / "vane_dem" / "scene" / "bundled").glob("*.toml")), "no bundled scenes"
