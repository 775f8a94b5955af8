"""Engine failures provoked for real: each stops with advice, exit code 1, and keeps a readable record."""

import numpy as np
import pytest

from vane_dem import cli, scene, storage
from vane_dem import dem

pytestmark = pytest.mark.lammps

CASES = {
    # the hanging mass's inertia m r_p^2 all but vanishes: the vane whips the grains through the wall
    "lost_atoms": ({"protocol.sigma0": 1e6, "atwood.pulley_radius": 1e-9, "atwood.area": 1e-18,
                    "atwood.immersion": 1e-9, "atwood.amplitude": 0.0},
                   ["lost atoms", "numerics.dt_fraction", "atwood.pulley_radius"]),
    # two neighbours per grain cannot hold a packing's contacts
    "neighbour_overflow": ({"numerics.neigh_one": 2}, ["neighbour list overflow", "numerics.neigh_one"]),
    # a light pulley makes the vane accelerate fast; the limit stops it
    "runaway": ({"protocol.sigma0": 1e5, "atwood.pulley_radius": 1e-6, "atwood.area": 1e-14,
                 "numerics.max_omega": 3000.0, "protocol.t_w": 0.005},
                ["vane runaway", "numerics.max_omega", "protocol.sigma0"]),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_engine_failure(name, tmp_path, capsys):
    dem.prepare(scene.load_scene("tiny"))  # the packing itself is prepared with sane numerics
    over, words = CASES[name]
    out = tmp_path / f"{name}.h5"
    argv = ["run", "tiny", "--out", str(out), "--quiet"]
    for k, v in over.items():
        argv += ["--set", f"{k}={v!r}"]
    rc = cli.main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1
    assert len(err) == 1 and err[0].startswith("vane-dem: error:")
    for w in words:
        assert w.lower() in err[0].lower(), (w, err[0])
    rec = storage.read_record(out)  # readable, with every sample taken before the failure
    assert rec.status.startswith("failed: ")
    assert np.all(np.isfinite(rec["time"])) and np.all(np.diff(rec["time"]) > 0)
    if name == "runaway":
        assert len(rec) >= 1 and abs(rec["omega"][-1]) > 3000.0
