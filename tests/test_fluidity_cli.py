"""The ``vane-dem theory`` commands: JSON keys, refusals, HDF5 trajectories, appendix figures."""

import json

import numpy as np
import pytest

from vane_dem import cli, storage
from vane_dem.fluidity import theory


def run_cli(capsys, *argv):
    code = cli.main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_predict_json_keys_and_values(capsys):
    code, out, _ = run_cli(capsys, "theory", "predict", "--G", "1e5", "--sigma-d", "1240", "--sigma0", "1100",
                           "--delta", "7.5", "--freq", "0.01", "--waveform", "triangle", "--json")
    assert code == 0
    d = json.loads(out)
    assert {"f_star", "eta", "gamma_dot_inf", "regime"} <= set(d)
    expect = theory.predict(1e5, 1240, 1100, 4 * 7.5 * 0.01)
    assert d["f_star"] == pytest.approx(expect.f_star) and d["regime"] == "subthreshold"


def test_predict_flow_regime_is_not_nan(capsys):
    code, out, _ = run_cli(capsys, "theory", "predict", "--G", "1e5", "--sigma-d", "1000", "--sigma0", "1000",
                           "--delta", "1", "--freq", "1", "--json")
    d = json.loads(out)
    assert code == 0 and d["regime"] == "flow" and d["f_star"] is None and "NaN" not in out


def test_steady_json_keys(capsys):
    code, out, _ = run_cli(capsys, "theory", "steady", "--G", "1e4", "--a", "1", "--r", "100", "--sigma0", "700",
                           "--delta", "5", "--freq", "1", "--waveform", "triangle", "--json")
    d = json.loads(out)
    assert code == 0
    assert d["eta"] == pytest.approx(700 / d["gamma_dot_mean"])
    assert d["periods_to_converge"] > 0 and d["f_mean"] > 0


@pytest.mark.parametrize("arg,value", [("--G", "-1"), ("--delta", "0"), ("--delta", "-2"), ("--freq", "0"),
                                       ("--sigma0", "nan"), ("--G", "inf"), ("--freq", "abc")])
def test_bad_numbers_are_one_line_exit_2(capsys, arg, value):
    argv = {"--G": "1e4", "--sigma-d": "1000", "--sigma0": "500", "--delta": "5", "--freq": "1"}
    argv[arg] = value
    flat = [x for kv in argv.items() for x in kv]
    with pytest.raises(SystemExit) as exc:
        cli.main(["theory", "predict", *flat])
    err = capsys.readouterr().err
    assert exc.value.code == 2
    assert len(err.strip().splitlines()) == 1
    assert arg in err and value in err and "allowed" in err


def test_simulate_writes_a_complete_record_with_units(tmp_path, capsys):
    out = tmp_path / "run.h5"
    code, _, _ = run_cli(capsys, "theory", "simulate", "--G", "1e4", "--a", "1", "--r", "100", "--sigma0", "700",
                         "--delta", "50", "--freq", "1", "--ramp-rate", "100", "--t-w", "5", "--periods", "200",
                         "--samples", "800", "--out", str(out))
    assert code == 0
    rec = storage.read_record(out)
    assert rec.status == "complete" and len(rec) == 800
    assert rec.units["f"] == "1/s" and rec.units["sigma"] == "Pa" and rec.units["time"] == "s"
    assert np.all(rec["f"] >= 0) and rec["gamma"][-1] > rec["gamma"][0]
    assert rec["time"][-1] == pytest.approx(7.0 + 5.0 + 200.0)
    assert rec.meta["model"]["sigma_D"] == pytest.approx(1000.0)
    # refuses to overwrite without --overwrite, before any work
    code = cli.main(["theory", "simulate", "--G", "1e4", "--a", "1", "--r", "100", "--sigma0", "700", "--delta", "50",
                     "--freq", "1", "--out", str(out)])
    assert code == 2 and "--overwrite" in capsys.readouterr().err


def test_appendix_figures(tmp_path):
    import fig_appendix

    curves = fig_appendix.exponent_curves(t_end=3e3, n_out=60)
    final = {ex: f[-1] for ex, (t, f) in curves.items()}
    # finite fluidity iff nu != lambda: (2, 1, 1) keeps ageing as 1/t, the others plateau
    t = curves[(2.0, 1.0, 1.0)][0]
    assert final[(2.0, 1.0, 1.0)] * t[-1] == pytest.approx(1.0 / (1.0 - 0.7), rel=0.1)
    for ex in [(2.0, 0.0, 2.0), (2.0, 1.0, 2.0), (1.0, 0.0, 1.0)]:
        assert final[ex] > 10 * final[(2.0, 1.0, 1.0)]
    series = fig_appendix.random_forcing(quick=True)
    for s, y in series.values():
        small = s < 0.5
        assert np.allclose(y[small], s[small] / np.sqrt(1 - s[small] ** 2), rtol=0.02)
    assert fig_appendix.main(["--out", str(tmp_path), "--quick"]) == 0
    for name in ("appendix_exponents.png", "appendix_random_forcing.png"):
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


SIM = ["theory", "simulate", "--G", "1e4", "--a", "1", "--r", "100", "--sigma0", "700", "--delta", "50", "--freq", "1",
       "--periods", "20", "--samples", "50"]


@pytest.mark.parametrize("arg,value", [("--steps-per-period", "0"), ("--steps-per-period", "2.5"), ("--samples", "1"),
                                       ("--samples", "many"), ("--seed", "-1"), ("--n-modes", "0")])
def test_simulate_integer_arguments_are_checked_before_any_record(tmp_path, capsys, arg, value):
    out = tmp_path / "run.h5"
    extra = ["--waveform", "flatband"] if arg in ("--seed", "--n-modes") else []
    with pytest.raises(SystemExit) as exc:
        cli.main([*SIM, *extra, arg, value, "--out", str(out)])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and len(err.strip().splitlines()) == 1 and arg in err and value in err
    assert not out.exists()


def test_general_model_needs_its_exponents_and_the_simple_one_refuses_them(capsys):
    base = ["theory", "steady", "--G", "1e4", "--a", "1", "--r", "100", "--sigma0", "700", "--delta", "5", "--freq", "1"]
    code, _, err = run_cli(capsys, *base, "--model", "general", "--alpha", "2", "--nu", "2")
    assert code == 2 and "--lam" in err and "--model general" in err and len(err.strip().splitlines()) == 1
    code, _, err = run_cli(capsys, *base, "--alpha", "3")
    assert code == 2 and "--alpha" in err and "only with --model general" in err
    code, _, err = run_cli(capsys, *base, "--seed", "4")
    assert code == 2 and "--seed" in err and "flatband" in err
    # the general model with the simple model's exponents gives the simple model's steady state
    code, out_g, _ = run_cli(capsys, *base, "--model", "general", "--alpha", "2", "--lam", "0", "--nu", "2", "--json")
    code_s, out_s, _ = run_cli(capsys, *base, "--json")
    assert code == code_s == 0
    assert json.loads(out_g)["f_mean"] == pytest.approx(json.loads(out_s)["f_mean"], rel=1e-6)


def test_simulate_json_and_a_failed_record_is_replaced(tmp_path, capsys):
    out = tmp_path / "run.h5"
    code, stdout, _ = run_cli(capsys, *SIM, "--out", str(out), "--json")
    d = json.loads(stdout)
    assert code == 0 and d["samples"] == 50 and d["status"] == "complete" and d["out"] == str(out)
    assert d["t_end"] == pytest.approx(20.0) and storage.read_record(out).status == "complete"
    # a record left "failed" (an interrupted simulation) blocks nothing: the rerun replaces it
    with storage.RecordWriter(out, kind="fluidity_simulation", columns={"time": "s"}, overwrite=True) as w:
        w.set_status("failed: interrupted")
    code, _, _ = run_cli(capsys, *SIM, "--out", str(out))
    assert code == 0 and storage.read_record(out).status == "complete" and len(storage.read_record(out)) == 50
