"""The fraction of contacts at the Coulomb limit (sampling.sliding): known answers and the friction's ordering."""

import numpy as np
import pytest

from vane_dem import dem, scene, storage
from vane_dem.dem.contact import sliding_fraction
from vane_dem.errors import InputError


def test_sliding_fraction_counts_loaded_contacts_on_the_limit():
    mu = 0.5
    forces = np.array([[2.0, 1.0],             # on the limit: slides
                       [2.0, 1.0 - 1e-9],      # on it to rounding: slides
                       [2.0, 0.9],             # stuck
                       [0.0, 0.0],             # touching, unloaded: not counted
                       [1.0, 0.1]])            # stuck
    assert sliding_fraction(forces, mu) == pytest.approx(2 / 4)
    assert sliding_fraction(np.zeros((0, 2)), mu) == 0.0


#: the pair style whose per-contact forces LAMMPS reads without writing (see the refusal below)
#: gran/hertz/history takes one tangential law, mindlin (the bundled scenes name mindlin_rescale/force)
HERTZ = {"grains.pair_style": "gran/hertz/history", "grains.tangential": "mindlin"}


def _run(tmp_path, name, **over):
    sc = scene.load_scene("tiny", {"sampling.sliding": True, "protocol.t_w": 0.005, **HERTZ, **over})
    rec = storage.read_record(dem.run(sc, tmp_path / f"{name}.h5"))
    assert rec.status == "complete"
    return rec


@pytest.mark.lammps
def test_sliding_fraction_is_zero_without_sliding_and_grows_as_friction_falls(tmp_path):
    base = _run(tmp_path, "base")
    stuck = _run(tmp_path, "stuck", **{"run_contact.friction": 1000.0})
    slippery = _run(tmp_path, "slippery", **{"run_contact.friction": 0.05})
    assert base.units["sliding_fraction"] == "1" and "sliding_fraction" in base.meta["columns"]
    assert np.all(stuck["sliding_fraction"] == 0.0)  # the no-sliding control: no contact reaches mu |F_n|
    f0, f1 = base["sliding_fraction"], slippery["sliding_fraction"]
    assert np.all((0 <= f0) & (f0 <= 1)) and f0.max() > 0
    assert np.median(f1) > 3 * np.median(f0)  # a tenth of the friction: many more contacts on the limit


@pytest.mark.lammps
def test_a_run_without_sliding_records_no_such_column(tmp_path):
    sc = scene.load_scene("tiny", {"protocol.t_w": 0.002})
    rec = storage.read_record(dem.run(sc, tmp_path / "plain.h5"))
    assert "sliding_fraction" not in rec.timeseries and "sliding_fraction" not in rec.meta["columns"]


def test_sliding_under_mpi_is_refused_before_any_work(tmp_path, monkeypatch):
    monkeypatch.setenv("PMI_SIZE", "2")
    sc = scene.load_scene("tiny", {"sampling.sliding": True, **HERTZ})
    with pytest.raises(InputError, match="sampling.sliding.*one MPI rank"):
        dem.run(sc, tmp_path / "x.h5")
    assert not (tmp_path / "x.h5").exists()


def test_a_record_from_before_a_field_existed_is_the_same_scene():
    sc = scene.load_scene("tiny")
    old = sc.to_dict()
    del old["sampling"]["sliding"]
    assert scene.differences(sc, old) == []
    assert scene.differences(scene.load_scene("tiny", {"sampling.sliding": True, **HERTZ}), old) == [
        "grains.pair_style", "grains.tangential", "sampling.sliding"]


def test_sliding_with_pair_granular_is_refused_at_load():
    # pair granular's single() changes the contacts' springs in this LAMMPS: an observation that alters the run
    with pytest.raises(InputError, match="sampling.sliding.*pair_style = granular.*gran/hertz/history"):
        scene.load_scene("tiny", {"sampling.sliding": True})


@pytest.mark.lammps
def test_observing_the_run_leaves_it_bit_for_bit_the_same(tmp_path):
    # neither the sliding compute (gran/hertz/history) nor a trajectory dump may change what the grains do
    base = {"protocol.t_w": 0.005, **HERTZ}
    plain = storage.read_record(dem.run(scene.load_scene("tiny", base), tmp_path / "plain.h5"))
    slid = _run(tmp_path, "slid")
    dumped = storage.read_record(dem.run(scene.load_scene("tiny", base | {"sampling.dump_interval": 0.001}),
                                         tmp_path / "dumped.h5"))
    assert (tmp_path / "dumped.dump").stat().st_size > 0 and slid["sliding_fraction"].max() > 0
    for rec in (slid, dumped):
        for col in ("gamma", "omega", "torque_contact", "kinetic_energy"):
            np.testing.assert_array_equal(rec[col], plain[col])
