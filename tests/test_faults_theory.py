"""Faults of the ``vane-dem theory`` commands: over/underflowing inputs, numerical failures, memory, NaN records.

Each case calls the CLI (or the Python API) and checks the exit code, that
the message is one line naming the argument, and that no record claims to
be complete when it holds a non-finite value.  No LAMMPS; a few seconds.
"""

import json

import numpy as np
import pytest

from vane_dem import storage
from vane_dem.cli import main
from vane_dem.errors import RunError
from vane_dem.fluidity import steady, stress
from vane_dem.fluidity.models import SimpleModel
from vane_dem.fluidity.riccati import Trajectory

MODEL = ["--G", "1e4", "--a", "1", "--r", "100"]
MOD = ["--sigma0", "700", "--delta", "50", "--freq", "1"]
BASE = {
    "predict": ["theory", "predict", "--G", "1e4", "--sigma-d", "1000", *MOD, "--json"],
    "steady": ["theory", "steady", *MODEL, *MOD, "--json"],
    "simulate": ["theory", "simulate", *MODEL, *MOD, "--periods", "20", "--samples", "50", "--json"],
}


def run(capsys, argv):
    """Exit code, stdout and stderr of ``vane-dem argv`` (argparse refusals raise SystemExit)."""
    try:
        rc = main(list(argv))
    except SystemExit as exc:
        rc = exc.code
    out = capsys.readouterr()
    return rc, out.out, out.err


def with_option(argv, flag, value):
    argv = list(argv)
    if flag in argv:
        argv[argv.index(flag) + 1] = value
    else:
        argv += [flag, value]
    return argv


def assert_one_line(err, *words):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    for w in words:
        assert w in lines[0], (w, err)


# ---------------------------------------------------------------------------- the reported cases


def test_steady_tiny_modulus_is_refused_not_a_traceback(capsys):
    rc, out, err = run(capsys, with_option(BASE["steady"], "--G", "1e-300"))
    assert rc == 2 and out == ""
    assert_one_line(err, "--G", "1e-300", "within")


def test_steady_peak_below_threshold_is_never_flow(capsys):
    # sigma0 + delta = 999.9001 < sigma_D = 1000: the fluidity cannot diverge, so "flow" would be a lie
    argv = with_option(with_option(BASE["steady"], "--sigma0", "999.9"), "--delta", "1e-4")
    rc, out, err = run(capsys, argv)
    assert rc == 2 and "flow" not in out
    assert_one_line(err, "--delta", "0.0001", "rounding", "allowed")


def test_steady_api_reports_the_numerical_failure_as_an_error():
    model = SimpleModel(1e4, 1.0, 100.0)
    with pytest.raises(RunError, match="never reaches sigma_D"):
        steady.steady_state(model, stress.Sine(999.9, 1e-4, 1.0))


def test_steady_just_resolvable_case_is_subthreshold_and_honest(capsys):
    rc, out, _ = run(capsys, with_option(with_option(BASE["steady"], "--sigma0", "990"), "--delta", "1"))
    d = json.loads(out)
    assert rc == 0 and d["regime"] == "subthreshold" and d["f_mean"] > 0
    # the rounding of the fixed point (eps / (1 - multiplier)^2) is part of the estimate
    assert d["error_estimate"] >= np.finfo(float).eps / (1 - d["multiplier"]) ** 2


def test_steady_genuine_flow_is_still_flow(capsys):
    rc, out, _ = run(capsys, with_option(BASE["steady"], "--sigma0", "1200"))
    assert rc == 0 and json.loads(out)["regime"] == "flow"


def test_simulate_huge_periods_refused_with_memory_estimate(tmp_path, capsys):
    out = tmp_path / "run.h5"
    rc, _, err = run(capsys, [*with_option(BASE["simulate"], "--periods", "1e15"), "--out", str(out)])
    assert rc == 2 and not out.exists()
    assert_one_line(err, "--periods", "GiB", "at most")


@pytest.mark.parametrize("samples", ["1000000000", "400000000"])
def test_simulate_huge_samples_refused_with_memory_estimate(tmp_path, capsys, samples):
    out = tmp_path / "run.h5"
    rc, _, err = run(capsys, [*with_option(BASE["simulate"], "--samples", samples), "--out", str(out)])
    assert rc == 2 and not out.exists()
    assert_one_line(err, "--samples", samples, "GiB", "at most")


def test_simulate_samples_in_e_notation_refused_by_argparse(tmp_path, capsys):
    rc, _, err = run(capsys, [*with_option(BASE["simulate"], "--samples", "1e9"), "--out", str(tmp_path / "r.h5")])
    assert rc == 2
    assert_one_line(err, "--samples", "1e9")


def test_simulate_too_many_integration_nodes_refused(tmp_path, capsys):
    out = tmp_path / "run.h5"
    rc, _, err = run(capsys, [*with_option(BASE["simulate"], "--periods", "1e9"), "--samples", "5000", "--out", str(out)])
    assert rc == 2 and not out.exists()
    assert_one_line(err, "--periods", "integration nodes")


def test_simulate_huge_start_fluidity_refused_and_no_complete_record(tmp_path, capsys):
    out = tmp_path / "run.h5"
    rc, _, err = run(capsys, [*with_option(BASE["simulate"], "--f0", "1e300"), "--out", str(out)])
    assert rc == 2
    assert_one_line(err, "--f0", "1e+300")
    assert not out.exists()  # refused before the record was opened: nothing claims to be complete


def test_a_nan_strain_makes_the_record_failed_and_exit_1(tmp_path, capsys, monkeypatch):
    """Whatever slips past the checks: a non-finite sample stops the run, the record says failed."""
    import vane_dem.fluidity.simulate as sim

    def nan_after_ten(model, hist, t_end, f0, **kw):
        t = np.linspace(0.0, t_end, 20)
        gamma = np.where(np.arange(20) < 10, 1e-3, np.nan)
        one = np.ones(20)
        yield Trajectory(t, 700 * one, one, gamma, one)

    monkeypatch.setattr(sim, "simulate", nan_after_ten)
    out = tmp_path / "run.h5"
    rc, _, err = run(capsys, [*BASE["simulate"], "--out", str(out)])
    assert rc == 1
    assert_one_line(err, "non-finite strain at t =")
    rec = storage.read_record(out)
    assert rec.status != "complete" and rec.status.startswith("failed: non-finite strain at t =")
    assert len(rec) == 10 and np.all(np.isfinite(rec["gamma"]))


def test_predict_tiny_threshold_is_refused_not_a_traceback(capsys):
    rc, _, err = run(capsys, with_option(BASE["predict"], "--sigma-d", "1e-300"))
    assert rc == 2
    assert_one_line(err, "--sigma-d")


def test_general_model_neutral_exponents_refused(capsys):
    argv = [*BASE["steady"], "--model", "general", "--alpha", "2", "--lam", "0", "--nu", "0"]
    rc, _, err = run(capsys, argv)
    assert rc == 2
    assert_one_line(err, "--nu", "identically")


# ---------------------------------------------------------------------------- every option at its extremes

OPTIONS = {
    "predict": ["--G", "--sigma-d", "--sigma0", "--delta", "--freq"],
    "steady": ["--G", "--a", "--r", "--sigma0", "--delta", "--freq", "--f0", "--tol"],
    "simulate": ["--G", "--a", "--r", "--sigma0", "--delta", "--freq", "--f0", "--ramp-rate", "--t-w", "--periods",
                 "--steps-per-period"],
}
EXTREMES = ["1e-300", "1e300", "inf", "nan", "-1", "0"]
SWEEP = [(c, o, v) for c, opts in OPTIONS.items() for o in opts for v in EXTREMES]


@pytest.mark.parametrize("command,flag,value", SWEEP)
def test_every_extreme_works_or_is_refused_in_one_line(tmp_path, capsys, command, flag, value):
    argv = with_option(BASE[command], flag, value)
    if command == "simulate":
        argv += ["--out", str(tmp_path / "run.h5")]
    rc, out, err = run(capsys, argv)
    assert rc in (0, 1, 2), (rc, err)
    if rc == 0:
        assert "NaN" not in out and "Infinity" not in out
        d = json.loads(out)
        if command == "simulate":
            rec = storage.read_record(tmp_path / "run.h5")
            assert rec.status.startswith("complete")
            for col in ("time", "sigma", "f", "gamma", "gamma_dot"):
                assert np.all(np.isfinite(rec[col])), col
        if command == "steady" and d["regime"] == "flow":
            # flow only where the stress does reach sigma_D (sigma_D = 1000 Pa unless --G, --a or --r moved it)
            assert flag in ("--G", "--a", "--r", "--sigma0", "--delta")
    else:
        lines = err.strip().splitlines()
        assert len(lines) == 1, err
        if rc == 2:
            assert flag in lines[0], err
        if command == "simulate" and (tmp_path / "run.h5").exists():
            assert not storage.read_record(tmp_path / "run.h5").status.startswith("complete")
