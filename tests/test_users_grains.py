"""One grain count everywhere: the count after the vane's placement, named apart from the count poured.

The vane deletes the grains it overlaps.  ``n_grains_inserted`` (scene,
derived quantities) is what is poured; ``n_grains`` (packing statistics,
``scene show`` once the packing is cached, the records' packing metadata,
the bundled scenes' comments) is what every run simulates.
"""

import hashlib
import json
import re

import pytest

from vane_dem import cli, dem, scene, storage

COMMENT = re.compile(r"([\d,]+) grains poured, ([\d,]+) after the vane's placement")


def _show(capsys, name, *extra):
    assert cli.main(["scene", "show", name, "--json", *extra]) == 0
    return json.loads(capsys.readouterr().out)


def _comment_counts(name):
    head = " ".join(line.lstrip("# ") for line in scene.scene_path(name).read_text().splitlines()
                    if line.startswith("#"))
    m = COMMENT.search(head)
    assert m, f"{name}.toml: its comment must say 'N grains poured, M after the vane's placement'"
    return tuple(int(x.replace(",", "")) for x in m.groups())


def test_show_without_a_packing_says_the_count_is_not_known_yet(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("VANE_DEM_CACHE", str(tmp_path))
    d = _show(capsys, "tiny")
    sc = scene.load_scene("tiny")
    assert d["n_grains_inserted"] == d["derived"]["n_grains_inserted"] == sc.grains.count == sc.n_grains_inserted
    assert d["n_grains"] is None and "vane-dem prepare" in d["n_grains_note"]
    assert cli.main(["scene", "show", "tiny"]) == 0
    text = capsys.readouterr().out
    assert f"n_grains_inserted = {sc.grains.count}" in text
    assert re.search(r"n_grains = unknown\s+# known after `vane-dem prepare`", text)


def test_show_reads_the_count_after_placement_from_the_cached_packing(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("VANE_DEM_CACHE", str(tmp_path))
    sc = scene.load_scene("tiny")
    key = scene.packing_key(sc)
    data = b"fake\n"  # whole by its checksum: the cache serves only entries that match what was written with them
    (tmp_path / f"{key}.data").write_bytes(data)
    (tmp_path / f"{key}.json").write_text(json.dumps({"n_grains": 123, "n_requested": sc.n_grains_inserted,
                                                      "n_deleted": sc.n_grains_inserted - 123, "data_bytes": len(data),
                                                      "data_sha256": hashlib.sha256(data).hexdigest()}))
    d = _show(capsys, "tiny")
    assert d["n_grains"] == d["derived"]["n_grains"] == 123 and key in d["n_grains_note"]
    assert cli.main(["scene", "show", "tiny"]) == 0
    assert re.search(r"n_grains = 123\s+# after vane placement", capsys.readouterr().out)


def test_without_grains_the_count_is_zero_without_a_packing(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("VANE_DEM_CACHE", str(tmp_path))
    d = _show(capsys, "default", "--set", "grains.count=0")
    assert d["n_grains"] == 0 and d["n_grains_inserted"] == 0


@pytest.mark.parametrize("name", sorted(scene.BUNDLED))
def test_bundled_comments_state_the_poured_count(name):
    poured, _ = _comment_counts(name)
    assert poured == scene.derive(scene.load_scene(name)).n_grains_inserted


@pytest.mark.lammps
def test_the_count_after_placement_is_the_same_everywhere(tmp_path, capsys):
    sc = scene.load_scene("tiny", {"protocol.t_w": 0.005})
    pk = dem.prepare(sc)
    st = pk.stats
    assert st["n_grains"] == st["n_created"] - st["n_deleted"] and st["n_deleted"] > 0
    assert st["n_requested"] == st["n_created"] == sc.n_grains_inserted
    shown = _show(capsys, "tiny")
    out = dem.run(sc, tmp_path / "r.h5", packing=pk)
    rec = storage.read_record(out)
    assert rec.meta["packing"]["n_grains"] == shown["n_grains"] == st["n_grains"]
    assert rec.meta["derived"]["n_grains_inserted"] == shown["n_grains_inserted"] == sc.n_grains_inserted
    # the bundled comments: tiny and demo share this packing
    assert scene.packing_key(scene.load_scene("demo")) == pk.key
    for name in ("tiny", "demo"):
        assert _comment_counts(name) == (sc.n_grains_inserted, st["n_grains"])


@pytest.mark.slow
@pytest.mark.lammps
def test_default_comment_matches_its_packing():
    sc = scene.load_scene("default")
    assert _comment_counts("default") == (sc.n_grains_inserted, dem.prepare(sc).stats["n_grains"])
