"""A study that cannot measure what it was asked exits 1 and says why in one line; its summary is written all the same.

Issue item 10: every replica's threshold above ``study.threshold_sigma_max``
(no sigma_Y, so no plan and no point), or every replica's points beyond what
the tank can drive, used to exit 0 with an empty study; the reason was only
in the replica table.  Through the runner hook (no LAMMPS): the synthetic
packings yield at sigma_Y = 12.2 Pa, scaled by ~20 % per seed.
"""

import json

import pytest

import vane_dem.study
from vane_dem import cli
from vane_dem.cli.study import unmeasured
from synthetic_runner import DEMO_PLAIN_SET, ScatteredRunner

# relative stresses: each replica's plan waits for its own ramp
BASE = [*DEMO_PLAIN_SET, "--set", "study.sigma0_fraction=[0.4]", "--set", "study.points=[[0.04, 100.0]]",
        "--set", "study.delta_fraction=true", "--set", "study.replicas=2", "--set", "study.sigma_D_probes=0",
        "--workers", "1", "--quiet"]

PRODUCTS = ("summary.json", "report.md", "study.h5", "points.csv")


@pytest.fixture
def synthetic(monkeypatch):
    """``vane-dem study`` with the synthetic runner instead of LAMMPS."""
    real = vane_dem.study.run_study

    def with_runner(*args, **kwargs):
        return real(*args, runner=ScatteredRunner(), **kwargs)

    monkeypatch.setattr(vane_dem.study, "run_study", with_runner)


def _study(capsys, tmp_path, *sets):
    out = tmp_path / "study"
    rc = cli.main(["study", "demo", "--out", str(out), *BASE, *sets])
    cap = capsys.readouterr()
    return rc, cap.out, [ln for ln in cap.err.splitlines() if ln.strip()], out


def test_every_threshold_beyond_sigma_max_exits_1_with_the_reason(synthetic, no_lammps, capsys, tmp_path):
    # the ramps stop at 5 Pa, below every packing's threshold: no sigma_Y, no plan, no point
    rc, stdout, err, out = _study(capsys, tmp_path, "--set", "study.threshold_sigma_max=5.0")
    assert rc == 1, err
    assert len(err) == 1, err
    line = err[0]
    assert "nothing measured" in line and "no sigma_Y" in line and "5.0 Pa" in line, line
    assert "study.threshold_sigma_max" in line and "r00, r01" in line, line  # what to change; both replicas
    assert all((out / f).is_file() for f in PRODUCTS)  # the summary is written all the same
    s = json.loads((out / "summary.json").read_text())
    assert s["points"] == [] and all(e["reason"].startswith("no sigma_Y") for e in s["replica_list"])
    assert "no interval" in stdout and "eta_ratio" in stdout and len(stdout.splitlines()) <= 30  # the brief as text
    assert cli.main(["study", "demo", "--out", str(out), *BASE, "--json",
                     "--set", "study.threshold_sigma_max=5.0"]) == 1  # rerun: every record reused
    assert json.loads(capsys.readouterr().out)["points"] == []  # its machine form
    assert not no_lammps


def test_no_replica_with_a_plan_exits_1_with_the_reason(synthetic, no_lammps, capsys, tmp_path):
    # each replica finds its sigma_Y, but the tank cannot drive its point: the plan is refused replica by replica
    rc, _, err, out = _study(capsys, tmp_path, "--set", "study.threshold_sigma_max=40.0",
                             "--set", "study.points=[[0.9, 100.0]]", "--set", "atwood.immersion=2e-5",
                             "--set", "atwood.amplitude=1e-5")
    assert rc == 1, err
    assert len(err) == 1 and "nothing measured" in err[0] and "atwood.immersion" in err[0], err
    assert "threshold_sigma_max" not in err[0]  # the hint is for thresholds out of range only
    assert all((out / f).is_file() for f in PRODUCTS) and not no_lammps


def test_unmeasured_reads_the_summary():
    entry = {"index": 0, "seed": 1, "folder": "replicas/r00", "sigma_Y": None}
    assert unmeasured({"points": [{"name": "p"}], "replica_list": [entry]}) is None  # a measured study
    why = unmeasured({"points": [], "replica_list": [{**entry, "reason": "no sigma_Y: gamma never exceeded 0.01 "
                                                                         "below 5.0 Pa"},
                                                     {**entry, "index": 1, "reason": "no sigma_Y: gamma never "
                                                                                     "exceeded 0.01 below 5.0 Pa"}]})
    assert why.count("no sigma_Y") == 1 and "r00, r01" in why and "\n" not in why  # said once, in one line
    assert unmeasured({"points": [], "replica_list": []}) == "no point in the summary"
