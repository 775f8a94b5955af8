"""One terminal convention on every command: a short human result with units, ``--json``, quiet pipes, usage.

stdout carries the result (a line, or a short table with units), ``--json``
its machine form, stderr the progress; a closed pipe ends quietly; bare
``vane-dem`` prints usage; help is plain text that names the bundled scenes
and explains every option; ``scene show`` validates ``[study]`` as ``study``
does.  The study's output is checked through the synthetic runner, ``run``
and ``prepare`` with LAMMPS on the tiny scene.
"""

import argparse
import json
import subprocess
import sys
import tomllib
from functools import partial
from pathlib import Path

import pytest

import vane_dem.study
from vane_dem import cli, scene
from synthetic_runner import DEMO_PLAIN_SET, ScatteredRunner

ROOT = Path(__file__).resolve().parents[1]
EXE = [sys.executable, "-m", "vane_dem"]


def _parsers(parser: argparse.ArgumentParser, path=("vane-dem",)):
    """Every parser of the CLI with its command path."""
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, (*path, name))


def test_bare_vane_dem_prints_usage_and_the_commands(capsys):
    assert cli.main([]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: vane-dem")
    for command in ("demo", "study", "scene", "prepare", "run", "export", "theory"):
        assert f"\n    {command} " in err, command


def test_help_is_plain_names_the_bundled_scenes_and_explains_every_option():
    for path, parser in _parsers(cli.build_parser()):
        text = parser.format_help()
        assert "``" not in text and ":mod:" not in text and ":func:" not in text, path
        for action in parser._actions:
            if action.option_strings and action.dest != "help":
                assert action.help and action.help != argparse.SUPPRESS, (path, action.option_strings)
            if action.dest == "scene" and path[-1] != "demo":
                assert all(name in action.help for name in scene.BUNDLED), (path, action.help)


def test_a_closed_pipe_ends_quietly():
    # `true` exits without reading: every write of scene show meets a pipe without a reader
    done = subprocess.run(["bash", "-o", "pipefail", "-c", " ".join(EXE) + " scene show demo --json | true"],
                          capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0 and "Traceback" not in done.stderr and "BrokenPipe" not in done.stderr, done.stderr


def test_scene_show_prints_units_and_the_validated_study_table(capsys):
    assert cli.main(["scene", "show", "demo"]) == 0
    out = capsys.readouterr().out
    assert "[study]" in out and "  t_w = 0.04 s" in out and "  R = 0.0009 m" in out and "  dt = " in out
    assert cli.main(["scene", "show", "demo", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["study"]["replicas"] == 2


@pytest.mark.parametrize("setting, field", [("study.replicaz=3", "study.replicaz"),
                                            ("study.sigma0=[2.0,nan]", "study.sigma0[1]")])
def test_scene_show_refuses_what_study_refuses(capsys, setting, field):
    assert cli.main(["scene", "show", "demo", "--set", setting]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0], err
    assert cli.main(["study", "demo", "--out", "unused", "--set", setting]) == 2  # the same refusal
    assert field in capsys.readouterr().err


def test_theory_text_has_units_and_says_why_a_value_is_missing(capsys):
    assert cli.main(["theory", "predict", "--G", "1e4", "--sigma-d", "1000", "--sigma0", "1700", "--delta", "50",
                     "--freq", "1"]) == 0
    out = capsys.readouterr().out
    assert "222.144 Pa/s" in out and "none (flow regime" in out and "None" not in out


def test_the_tested_lammps_range_is_the_pin_and_version_warns_outside_it(capsys, monkeypatch):
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    pin = next(d for d in deps if d.startswith("lammps"))
    assert pin == "lammps[mpi]" + ",".join(op + v for op, v in cli.LAMMPS_TESTED)  # an upper bound, the same range
    assert cli.lammps_in_tested_range("2025.7.22.4.0") and not cli.lammps_in_tested_range("2025.9.10")
    assert not cli.lammps_in_tested_range("2024.8.29")
    monkeypatch.setattr(cli.provenance, "versions", lambda: {"lammps": "2026.2.11", "mpich": "5.0.2"})
    with pytest.raises(SystemExit) as stop:
        cli.main(["--version"])
    cap = capsys.readouterr()
    assert stop.value.code == 0 and "LAMMPS 2026.2.11" in cap.out and "outside the tested range" in cap.err


def test_study_prints_the_fit_free_headline_and_the_verdict_in_30_lines(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(vane_dem.study, "run_study", partial(vane_dem.study.run_study, runner=ScatteredRunner()))
    args = ["demo", "--out", str(tmp_path / "s"), *DEMO_PLAIN_SET, "--set", "study.sigma0_fraction=[0.4]",
            "--set", "study.points=[[0.04, 100.0], [0.08, 100.0]]", "--set", "study.delta_fraction=true",
            "--set", "study.replicas=2", "--workers", "1", "--quiet"]
    assert cli.main(args) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert len(lines) <= 30 and "{" not in out  # no JSON unless asked
    assert lines[1].startswith("sigma_D measured") and "eta_ratio" in out and "2 replicas: no interval" in out
    assert cli.main([*args, "--json"]) == 0  # the records are reused: the analysis again, as JSON
    brief = json.loads(capsys.readouterr().out)
    s = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert brief["sigma_D_measured"] == s["sigma_D_measured"] and brief["verdict"] == s["verdict"]
    assert [p["ratio_measured"] for p in brief["points"]] == [p["ratio_measured"] for p in s["points"]]
    assert [p["ratio_fit"] for p in brief["points"]] == [p["ratio"] for p in s["points"]]  # the fit's, named so
    report = (tmp_path / "s" / "report.md").read_text()
    assert "[-, -]" not in report and "**True**" not in report and "1 replicas" not in report
    assert "| ratio_measured |" in report and "| ratio of the fit |" in report


@pytest.mark.lammps
def test_prepare_and_run_print_one_line_each(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("VANE_DEM_CACHE", str(tmp_path / "cache"))
    assert cli.main(["prepare", "tiny", "--quiet"]) == 0
    first = capsys.readouterr().out.splitlines()
    assert len(first) == 1 and "prepared in " in first[0] and " s;" in first[0], first
    assert cli.main(["prepare", "tiny", "--quiet", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["cached"] is True and d["wall_s"] < 5 and d["stats"]["n_grains"] > 0
    out = tmp_path / "run.h5"
    assert cli.main(["run", "tiny", "--out", str(out), "--quiet", "--set", "protocol.t_w=0.005"]) == 0
    line = capsys.readouterr().out.splitlines()
    assert len(line) == 1 and line[0].startswith("complete: ") and "samples, gamma = " in line[0] \
        and "s wall" in line[0], line
    assert cli.main(["run", "tiny", "--out", str(out), "--quiet", "--set", "protocol.t_w=0.005"]) == 2
    assert "--overwrite replaces it" in capsys.readouterr().err
    assert cli.main(["run", "tiny", "--out", str(out), "--quiet", "--resume", "--json",
                     "--set", "protocol.t_w=0.005"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["status"] == "complete" and d["samples"] > 1 and d["units"]["time_final"] == "s"
