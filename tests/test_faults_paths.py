"""Any valid path works: spaces, non-ASCII characters, long names, for the record, its checkpoint and dump,
the LAMMPS log and the packing cache.

Such a path failed after LAMMPS started ("Illegal fix rigid command", "'utf-8'
codec can't decode") and left a failed record behind: LAMMPS splits its
commands at white space.  LAMMPS now gets every path through
:func:`vane_dem.dem.profile.lammps_path`.
"""

import os

import numpy as np
import pytest

from vane_dem import cli, dem, scene, storage
from vane_dem.dem.profile import lammps_path

pytestmark = pytest.mark.lammps

NAMES = ["with space", "ünïcödé é", "quote's \"double\"", "dollar $x {brace} #hash", "l" * 200, "per%cent*star"]


@pytest.mark.parametrize("name", NAMES)
def test_lammps_gets_a_plain_word_for_any_path(tmp_path, name):
    target = tmp_path / name / f"{name[:50]}.h5.ckpt"
    target.mkdir(parents=True)
    alias = lammps_path(target / "ckpt-000000004.restart")
    assert alias.isascii() and " " not in alias and len(alias) < 200
    with open(alias, "w") as fh:  # the alias leads to the real place
        fh.write("x")
    assert (target / "ckpt-000000004.restart").read_text() == "x"
    plain = tmp_path / "plain" / "file.h5"
    assert lammps_path(plain) == str(plain)  # a plain path goes as it is


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "ref.h5"
    dem.run(scene.load_scene("tiny", {"protocol.t_w": 0.02, "numerics.checkpoint_interval": 0.004}), out)
    return storage.read_record(out)


def _same(rec, ref):
    assert rec.status == "complete" and len(rec) == len(ref)
    for k in ref.timeseries:
        if k != "wall_time":
            np.testing.assert_array_equal(rec[k], ref[k], err_msg=k)


@pytest.mark.parametrize("name", NAMES[:2] + NAMES[4:])
def test_a_run_with_checkpoint_dump_and_log_at_an_odd_path(tmp_path, reference, name):
    folder = tmp_path / f"dir {name[:20]}"
    out = folder / f"{name}.h5"
    log = folder / f"log {name[:30]}.lammps"
    common = ["--quiet", "--lammps-log", str(log), "--set", "sampling.dump_interval=0.002",
              "--set", "numerics.checkpoint_interval=0.004"]
    # a shorter hold kept with its final checkpoint (on the same 8-sample grid), then extended: LAMMPS writes and
    # reads the restart there
    assert cli.main(["run", "tiny", "--out", str(out), "--keep-checkpoint", "--set", "protocol.t_w=0.012",
                     *common]) == 0
    assert cli.main(["run", "tiny", "--out", str(out), "--resume", "--set", "protocol.t_w=0.02", *common]) == 0
    _same(storage.read_record(out), reference)
    assert out.with_suffix(".dump").stat().st_size > 0 and log.stat().st_size > 0


def test_a_packing_cache_at_an_odd_path(tmp_path, monkeypatch, reference):
    cache = tmp_path / "cache ü dir"
    monkeypatch.setenv("VANE_DEM_CACHE", str(cache))
    out = tmp_path / "r.h5"
    assert cli.main(["run", "tiny", "--out", str(out), "--quiet", "--set", "protocol.t_w=0.02",
                     "--set", "numerics.checkpoint_interval=0.004"]) == 0
    assert list(cache.glob("*.data"))
    _same(storage.read_record(out), reference)  # the same packing prepared in another folder: the same run
    assert os.path.isdir(cache)
