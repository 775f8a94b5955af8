"""analysis/outputs.py: a script's results.json, table.md and the statepoint.json that says what made them."""

import argparse
import json
import os
from pathlib import Path

import vane_dem

import outputs


def test_write_leaves_a_statepoint_with_the_settings_scene_commit_date_and_cores(tmp_path, capsys):
    args = argparse.Namespace(study_dir=Path("analysis/letter"), t_w=0.05, out=tmp_path / "out")
    outputs.write(args.out, {"rows": [1, 2]}, "| a |\n", settings=vars(args), scene="letter")
    assert json.loads((args.out / "results.json").read_text()) == {"rows": [1, 2]}
    assert (args.out / "table.md").read_text() == "| a |\n" and "| a |" in capsys.readouterr().out
    sp = json.loads((args.out / "statepoint.json").read_text())
    assert tuple(sp) == outputs.STATEPOINT_KEYS
    assert sp["scene"] == "letter" and sp["reconstructed"] is False
    assert sp["settings"] == {"study_dir": "analysis/letter", "t_w": 0.05, "out": str(tmp_path / "out")}
    assert sp["commit"] is None or len(sp["commit"]) == 40
    assert sp["date"].endswith("+00:00") and sp["cores"] == os.cpu_count() and sp["vane_dem"] == vane_dem.__version__


def test_a_caller_without_settings_still_gets_a_statepoint(tmp_path):
    outputs.write(tmp_path, {}, "")
    sp = json.loads((tmp_path / "statepoint.json").read_text())
    assert sp["settings"] == {} and sp["scene"] is None
