"""Shared by the study tests: the tiny study's settings, one local run of it per session, summary comparison."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

from vane_dem import cli

# the tiny scene with one sigma0 and one fast modulation point: three short LAMMPS runs
TINY = ["--set", "study.sigma0=[2.0]", "--set", "study.points=[[0.2, 400.0]]", "--set", "study.t_w=0.005",
        "--set", "study.modulation_time=0.03", "--set", "study.threshold_sigma_max=40.0",
        "--set", "study.threshold_ramp_rate=2000.0"]

#: summary keys that are wall times: they differ between any two executions
TIMING_KEYS = {"wall_s", "runs_wall_s", "fit_wall_s", "analysis_fit_wall_s", "wall_s_all_starts", "analysis_wall_s"}

_LOCAL: dict[str, Path] = {}


def local_tiny_study(tmp_path_factory) -> Path:
    """The tiny study through the CLI on two local workers, run once per session; treat the folder as read-only."""
    if "tiny" not in _LOCAL:
        out = tmp_path_factory.mktemp("tiny_local") / "study"
        rc = cli.main(["study", "tiny", "--out", str(out), "--workers", "2", "--quiet", *TINY])
        assert rc == 0
        _LOCAL["tiny"] = out
    return _LOCAL["tiny"]


def copy_study(src: Path, dst: Path) -> Path:
    """A copy of a study folder to modify."""
    shutil.copytree(src, dst)
    return dst


def summary_differences(a, b, path: str = "$") -> list[str]:
    """Where two summaries differ, wall times and the runs' ``reused`` flags aside (exact equality otherwise)."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            if k in TIMING_KEYS or (path.startswith("$.runs.") and k == "reused"):
                continue
            if path == "$" and k == "provenance":  # when, where and by which command: not a result
                continue
            if k not in a or k not in b:
                out.append(f"{path}.{k}: in one only")
            else:
                out += summary_differences(a[k], b[k], f"{path}.{k}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: lengths {len(a)} and {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in summary_differences(x, y, f"{path}[{i}]")]
    same = a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))
    return [] if same and type(a) is type(b) else [f"{path}: {a!r} != {b!r}"]


def read_summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())
