"""The Python API of ``import vane_dem``: lazy names, typed study results, and the README's example, run."""

import json
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

import vane_dem
from vane_dem import storage

README = Path(__file__).resolve().parents[1] / "README.md"
HEAVY = ("numpy", "scipy", "h5py", "lammps", "matplotlib", "MDAnalysis", "distributed", "dask", "tqdm")


def _imported_after(code: str) -> list[str]:
    probe = f"import sys\n{code}\nprint(' '.join(m for m in {HEAVY!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60, check=True)
    return out.stdout.split()


def test_import_is_cheap():
    assert _imported_after("import vane_dem") == []


def test_version_loads_no_engine():
    # numpy and h5py come with the CLI's modules (about 0.2 s); nothing heavier may
    loaded = _imported_after("from vane_dem import cli\ntry:\n    cli.main(['--version'])\nexcept SystemExit:\n    pass")
    assert not set(loaded) & {"scipy", "lammps", "matplotlib", "MDAnalysis", "distributed", "dask"}, loaded


def test_every_public_name_resolves_and_is_documented():
    assert len(set(vane_dem.__all__)) == len(vane_dem.__all__)
    for name in vane_dem.__all__:
        obj = getattr(vane_dem, name)
        if name != "__version__":
            assert (obj.__doc__ or "").strip(), name
    assert set(vane_dem.__all__) <= set(dir(vane_dem))
    assert vane_dem.run is vane_dem.dem.run and vane_dem.read_record is storage.read_record
    with pytest.raises(AttributeError, match="no_such_thing"):
        vane_dem.no_such_thing  # noqa: B018


# --- read_study --------------------------------------------------------------------------------------------

def _value(v, stderr, units, **extra):
    return {"value": v, "stderr": stderr, "units": units, **extra}


#: a one-packing study's summary.json of layout 1.0 (what earlier versions wrote at a study's top)
SUMMARY = {
    "layout": "vane_dem_study_summary", "layout_version": "1.0", "vane_dem": "0.1.0", "scene": "demo",
    "units_system": "SI",
    "sigma_Y": _value(12.5, 0.14, "Pa", method="stress ramp"), "sigma_D": _value(10.0, 0.01, "Pa"),
    "G": _value(2.0e4, 13.0, "Pa"), "a": _value(9.9, 0.03, "1"), "r": _value(None, None, "1", reason="no fit"),
    "points": [
        {"name": "mod_s4_d0.5_f100", "sigma0": 4.0, "delta": 0.5, "freq": 100.0, "waveform": "triangle",
         "R_sigma": 200.0, "status": "complete", "gamma_dot_inf": 4.5e-3, "gamma_dot_inf_stderr": 6e-6,
         "gamma_dot_inf_ci": [4.49e-3, 4.53e-3], "resolved": True, "eta_dem": 885.9, "eta_dem_stderr": 1.2,
         "eta_pred": 916.3, "eta_pred_stderr": 0.24, "ratio": 0.967, "ratio_stderr": 0.0013,
         "regime_pred": "subthreshold", "units": {"gamma_dot_inf": "1/s"}},
        {"name": "mod_s6_d1_f250", "sigma0": 6.0, "delta": 1.0, "freq": 250.0, "waveform": "triangle",
         "R_sigma": 1000.0, "status": "failed: run failed", "gamma_dot_inf": None, "gamma_dot_inf_ci": None,
         "eta_dem": None, "eta_pred": None, "eta_pred_reason": "no fit", "ratio": None, "ratio_reason": "no eta",
         "reason": "the run failed"},
    ],
    "runs": {"ramp": {"reused": True, "ok": True, "wall_s": 1.5, "error": None},
             "mod_s6_d1_f250": {"reused": False, "ok": False, "wall_s": 0.5, "error": "RunError: lost atoms"}},
    "fit": {"converged": True, "success": True}, "fit_error": None,
    "verdict": {"eta_ratio": {"estimate": 0.97, "ci": [0.9, 1.05], "expected": 1.0, "status": "agrees",
                              "n_runs": 3, "why": "within a factor 2"}},
}


def _study_dir(tmp_path, summary=SUMMARY, name="study"):
    d = tmp_path / name
    d.mkdir()
    (d / "summary.json").write_text(json.dumps(summary))
    return d


def test_read_study_types_a_one_packing_summary_of_layout_1(tmp_path):
    s = vane_dem.read_study(_study_dir(tmp_path))
    assert isinstance(s, vane_dem.ReplicaSummary) and s.kind == "replica" and s.scene == "demo"
    assert s.sigma_Y == vane_dem.Quantity(value=12.5, stderr=0.14, units="Pa", method="stress ramp")
    assert s.G.units == "Pa" and not s.r.known and s.r.reason == "no fit" and "undetermined" in str(s.r)
    assert str(s.a) == "9.9 +- 0.03"
    ok, failed = s.points
    assert ok.complete and ok.gamma_dot_inf == 4.5e-3 and ok.units["gamma_dot_inf"] == "1/s"
    assert ok.gamma_dot_inf_ci == [4.49e-3, 4.53e-3] and ok.ratio == 0.967
    assert not failed.complete and failed.eta_dem is None and failed.ratio_reason == "no eta"
    assert failed.gamma_dot_inf_ci is None and failed.reason == "the run failed"
    assert s.point("mod_s6_d1_f250") is failed and s.failed_runs == ["mod_s6_d1_f250"]
    assert s.runs["ramp"].reused and s.record_path("ramp") == s.path / "runs" / "ramp.h5"
    assert s.fit_converged is True and s.fit_error is None
    assert s.verdict == {"eta_ratio": vane_dem.VerdictClaim(estimate=0.97, ci=(0.9, 1.05), expected=1.0,
                                                            status="agrees", n_runs=3, why="within a factor 2")}
    assert s.as_json() == json.loads(json.dumps(SUMMARY))  # what was read is what is written back
    with pytest.raises(Exception, match="frozen"):
        s.G = s.a
    with pytest.raises(KeyError, match="mod_s4_d0.5_f100"):
        s.point("nope")


def test_read_study_without_verdict_or_fit(tmp_path):
    summary = {k: v for k, v in SUMMARY.items() if k != "verdict"}
    summary.update(fit=None, fit_error="too few records")
    s = vane_dem.read_study(_study_dir(tmp_path, summary))
    assert s.verdict is None and s.fit_converged is None and s.fit_error == "too few records"


def test_read_study_refuses_a_key_outside_the_layout(tmp_path):
    with pytest.raises(vane_dem.InputError, match="of a replica .1 problem; first at future_key: Extra inputs are not permitted"):
        vane_dem.read_study(_study_dir(tmp_path, {**SUMMARY, "future_key": {"kept": "nowhere"}}))


# --- run_study -----------------------------------------------------------------------------------------------

def test_run_study_checks_the_scheduler_before_the_packing(tmp_path, no_lammps):
    pytest.importorskip("distributed")
    t0 = time.perf_counter()
    with pytest.raises(vane_dem.InputError, match="--scheduler"):
        vane_dem.run_study("demo", tmp_path / "s", scheduler="bogus://x")
    with pytest.raises(vane_dem.InputError, match="--scheduler"):
        vane_dem.run_study("demo", tmp_path / "s", scheduler="tcp://127.0.0.1:1")
    assert time.perf_counter() - t0 < 10


def test_run_study_refuses_mixed_forms(tmp_path, no_lammps):
    sc = vane_dem.load_scene("demo")
    with pytest.raises(vane_dem.InputError, match="spec"):
        vane_dem.run_study(sc, tmp_path / "s")
    with pytest.raises(vane_dem.InputError, match="spec"):
        vane_dem.run_study("demo", tmp_path / "s", spec={"sigma0": [2.0]})
    with pytest.raises(vane_dem.InputError, match="workers"):
        vane_dem.run_study("demo", tmp_path / "s", workers=0)
    with pytest.raises(vane_dem.InputError, match="study.sigma0"):
        vane_dem.run_study(sc, tmp_path / "s", spec={"sigma0": [], "points": [[0.5, 100.0]]})


# --- the README's example ----------------------------------------------------------------------------------

def readme_example() -> str:
    text = README.read_text()
    section = text.split("\n## Python API\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 1, "the Python API section has one example"
    return blocks[0]


@pytest.mark.lammps
def test_readme_example_runs(tmp_path, tmp_path_factory, monkeypatch, capsys):
    from study_helpers import TINY, local_tiny_study

    code = readme_example()
    # the example's study is the tiny study of the test helpers (same overrides): its three records are
    # reused from the session's run of it, as a rerun into the same folder reuses them, and the example
    # still loads, plans, analyses, writes and reads the whole study
    for setting in TINY[1::2]:
        key, value = setting.split("=", 1)
        assert f'"{key}": {value}' in code, f"the README's study must be the helpers' tiny study ({setting})"
    shutil.copytree(local_tiny_study(tmp_path_factory), tmp_path / "study")
    monkeypatch.chdir(tmp_path)
    t0 = time.perf_counter()
    exec(compile(code, "README.md", "exec"), {"__name__": "__main__"})
    wall = time.perf_counter() - t0
    out = capsys.readouterr().out
    assert "grains poured" in out and "sigma_Y =" in out and "f* =" in out
    assert storage.read_record(tmp_path / "run.h5").status == "complete"
    s = vane_dem.read_study(tmp_path / "study")
    assert all(r.ok and r.reused for r in s.runs.values()), s.runs  # else the example's study ran afresh
    assert wall < 40, wall  # about 12 s here: one 10-sample run, the study's analysis, the theory
