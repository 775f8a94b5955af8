"""``vane-dem study --json`` reads the typed result tree, and says what summary.json says."""

import json
from pathlib import Path

import pytest

import vane_dem
from vane_dem.cli.study import POINT_KEYS, brief

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", ["letter", "demo_run", "letter_R0_3d"])
def test_the_json_brief_is_the_summarys_own_numbers(name):
    raw = json.loads((ROOT / "analysis" / name / "summary.json").read_text())
    out = json.loads(json.dumps(brief(vane_dem.read_study(ROOT / "analysis" / name), "out")))
    for key in ("sigma_D_measured", "G_inphase", "sigma_Y"):
        assert out[key] == raw[key], key
    assert out["verdict"] == raw["verdict"]
    assert out["fit"] == {"sigma_D": raw["fit_fixed_G"]["sigma_D"], "method": raw["fit_fixed_G"]["method"]}
    for p, q in zip(out["points"], raw["points"]):
        assert {k: p[k] for k in POINT_KEYS} == {k: q.get(k) for k in POINT_KEYS}
        assert (p["eta_pred_fit"], p["ratio_fit"]) == (q.get("eta_pred"), q.get("ratio"))
    assert "sigma_D_arrest" not in out  # these studies measured no drops from a flow
