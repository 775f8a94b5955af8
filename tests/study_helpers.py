"""Shared by the study tests: the tiny study's settings, one local run of it per session, summary comparison,
a steadily drifting run measured against a given hold."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np

from vane_dem import cli, scene, storage, study
from vane_dem.study.per_replica import analyse
from vane_dem.study.specify import plan as plan_mod
from synthetic_runner import DEMO_PLAIN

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


def assert_same_one_packing_study(local: Path, out: Path) -> dict:
    """Two one-packing studies, each run afresh, are the same record for record (wall times aside) and in summary.

    ``local`` and ``out`` are study folders (the records of ``replicas/r00``);
    returns ``out``'s replica summary.
    """
    local, out = local / "replicas" / "r00", out / "replicas" / "r00"
    summary = read_summary(out)
    assert all(not v["reused"] and v["ok"] for v in summary["runs"].values()), summary["runs"]
    for name in summary["runs"]:
        a, b = (storage.read_record(d / "runs" / f"{name}.h5") for d in (local, out))
        assert a.status == b.status and a.status.startswith("complete")
        for k in a.timeseries:
            if k != "wall_time":
                np.testing.assert_array_equal(a[k], b[k], err_msg=f"{name}: {k}")
    assert summary_differences(read_summary(local), summary) == []
    return summary


#: the strain rate of :func:`steady_point`'s run, 1/s
STEADY_DRIFT = 2e-4


def steady_point(spec, hold_cols, run_end: float, status: str = "complete"):
    """A modulated run of steady drift :data:`STEADY_DRIFT` measured against a hold (``ModulatedPoint``).

    The run: the demo scene at sigma0 = 5 Pa, held from t = 0 to 0.1 s,
    then modulated at 100 Hz to ``run_end`` (s), a sample every 0.25 ms.
    The hold: a record of columns ``hold_cols`` (``time`` s, ``gamma``) and
    status ``status``.
    """
    sc, _ = study.load_study("demo", DEMO_PLAIN)
    f = 100.0
    mod = scene.with_overrides(sc, {"protocol.sigma0": 5.0, "protocol.t_w": 0.1, "protocol.modulation_time": run_end - 0.1,
                                    "protocol.ramp_rate": math.inf, "atwood.frequency": f,
                                    "atwood.amplitude": 1e-4})
    run = plan_mod.RunSpec("mod", plan_mod.MODULATED, 5.0, 0.5, f, mod)
    dt = 2.5e-4
    t = dt * np.arange(1, int(round(run_end / dt)) + 1)
    rec = storage.Record(path=None, kind="dem_run", layout_version="", status="complete", meta={},
                         timeseries={"time": t, "gamma": 1e-3 + STEADY_DRIFT * t + 1e-9 * np.sin(2 * np.pi * f * t),
                                     "sigma": 5.0 + 0.5 * np.sin(2 * np.pi * f * t)}, units={})
    hold = storage.Record(path=None, kind="dem_run", layout_version="", status=status, meta={},
                          timeseries=hold_cols, units={})
    return analyse.measure_point(run, rec, hold, spec, "triangle")
