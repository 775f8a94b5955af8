"""The packing cache heals: an entry is published only whole, checked on use, and prepared again when damaged.

A truncated or empty ``<key>.json`` used to give a JSONDecodeError traceback
(even in ``scene show``); a truncated ``<key>.data`` was served as valid and
the run then failed in LAMMPS with a message naming neither the file nor
``prepare --force``; and ``write_data`` on a full disk published a cut file.
"""

import json
import shutil

import pytest

from vane_dem import cli, dem, scene, storage
from vane_dem.dem.packing import data_file_damage

pytestmark = pytest.mark.lammps


@pytest.fixture
def own_cache(tmp_path, monkeypatch):
    """A private copy of the session's tiny packing (prepared there once), so that damaging it harms no other test."""
    sc = scene.load_scene("tiny")
    pk = dem.prepare(sc)
    cache = tmp_path / "cache"
    cache.mkdir()
    for f in pk.data_file.parent.glob(f"{pk.key}.*"):
        shutil.copy(f, cache / f.name)
    monkeypatch.setenv("VANE_DEM_CACHE", str(cache))
    return sc, cache / f"{pk.key}.data", cache / f"{pk.key}.json"


def test_an_entry_carries_the_size_and_checksum_of_its_data(own_cache):
    sc, data, js = own_cache
    stats = json.loads(js.read_text())
    assert stats["data_bytes"] == data.stat().st_size and len(stats["data_sha256"]) == 64
    assert dem.cached_packing(sc) is not None
    assert data_file_damage(data) is None


@pytest.mark.parametrize("damage", ["truncate data", "flip data", "empty json", "truncate json", "json not a table"])
def test_a_damaged_entry_is_reported_in_one_line_and_not_served(own_cache, capsys, damage):
    sc, data, js = own_cache
    what, part = damage.split(maxsplit=1)
    f = data if part == "data" else js
    if what == "truncate":
        f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    elif what == "flip":
        raw = bytearray(f.read_bytes())
        raw[len(raw) // 2] = ord("7") if raw[len(raw) // 2] != ord("7") else ord("8")
        f.write_bytes(bytes(raw))
    elif what == "empty":
        f.write_text("")
    else:
        f.write_text("[1, 2]")
    assert dem.cached_packing(sc) is None
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "damaged" in err[0] and "prepared again" in err[0]
    # scene show never fails on the cache: the grain count is just not known yet
    assert cli.main(["scene", "show", "tiny"]) == 0
    assert "n_grains = unknown" in capsys.readouterr().out


def test_a_damaged_entry_is_prepared_again_and_runs(own_cache, tmp_path, capsys):
    sc, data, js = own_cache
    whole = json.loads(js.read_text())
    data.write_bytes(data.read_bytes()[:1000])
    out = tmp_path / "run.h5"
    assert cli.main(["run", "tiny", "--out", str(out), "--quiet"]) == 0
    assert "damaged" in capsys.readouterr().err
    assert storage.read_record(out).status == "complete"
    again = json.loads(js.read_text())  # prepared again to the same packing: the recipe is deterministic
    assert again["data_sha256"] == whole["data_sha256"] and again["n_grains"] == whole["n_grains"]
    assert dem.cached_packing(sc) is not None


def test_an_entry_of_an_older_version_without_checksum_is_checked_by_its_structure(own_cache, capsys):
    sc, data, js = own_cache
    stats = json.loads(js.read_text())
    for k in ("data_bytes", "data_sha256"):
        stats.pop(k)
    js.write_text(json.dumps(stats))
    assert dem.cached_packing(sc) is not None  # whole: served
    lines = data.read_text().splitlines(True)
    data.write_text("".join(lines[: len(lines) - 40]))  # a few velocities lost
    assert dem.cached_packing(sc) is None
    assert "lines under Velocities" in capsys.readouterr().err


@pytest.mark.parametrize("cut", [0.3, 0.9, 0.999])
def test_a_cut_data_file_is_never_whole(own_cache, tmp_path, cut):
    _, data, _ = own_cache
    raw = data.read_bytes()
    bad = tmp_path / "cut.data"
    bad.write_bytes(raw[: int(len(raw) * cut)])
    assert data_file_damage(bad) is not None
