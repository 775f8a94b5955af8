"""The fluidity fit recovers G, a and r from noisy synthetic records of the model itself."""

import math

import numpy as np
import pytest

from vane_dem.measure import fit
from vane_dem.fluidity import models, riccati, stress

G, SD, A = 2.0e4, 10.0, 0.3  # Pa, Pa, 1 -- of the order of the demo's DEM


def _records(noise, seed=1):
    m = models.SimpleModel.from_threshold(G, A, SD)
    dt = 5e-4
    t = np.arange(1, 601) * dt
    rng = np.random.default_rng(seed)
    recs = []
    for s0 in (4.0, 6.0):
        for delta, freq in ((0.0, 100.0), (0.5, 100.0), (1.0, 100.0), (1.0, 250.0)):
            mod = stress.Triangle(s0, delta, freq) if delta > 0 else stress.Constant(s0)
            h = stress.letter_protocol(math.inf, s0, 0.05, mod)  # step load, hold, triangle: the letter's protocol
            tr = riccati.integrate_simple(m, h, t, 30.0, max_step=dt / 4)
            assert tr.blowup_time is None
            g = tr.gamma + s0 / G + rng.normal(0.0, noise, t.size)
            recs.append(fit.FitRecord(f"s{s0}_d{delta}_f{freq}", t, h.sigma(t), g, 0.0,
                                      "creep" if delta == 0 else "modulated"))
    return m, recs


def test_fit_recovers_parameters_within_two_percent():
    m, recs = _records(noise=2e-6)
    res = fit.fit_records(recs, G0=1.5e4, sigma_D0=14.0)  # start 25-40 % off
    assert res.success
    for name, true in (("G", m.G), ("a", m.a), ("r", m.r), ("sigma_D", m.sigma_D)):
        got = getattr(res, name)
        assert abs(got / true - 1) < 0.02, (name, got, true)
        # the reported error is honest: the truth lies within 4 standard errors
        assert abs(got - true) < 4 * res.stderr[name] + 1e-12 * true, (name, got, true, res.stderr[name])
    assert all(f == pytest.approx(30.0, rel=0.05) for f in res.f0.values())
    assert max(res.rms_residual.values()) < 3e-6


def test_fitted_curve_matches_the_record():
    _, recs = _records(noise=0.0)
    res = fit.fit_records(recs[:3], G0=2.2e4, sigma_D0=9.0)
    t, gm = fit.fitted_curve(res, recs[2])
    assert np.max(np.abs(gm - recs[2].gamma)) < 1e-3 * np.ptp(recs[2].gamma)


def test_elastic_modulus_guess_from_the_oscillation():
    m, recs = _records(noise=0.0)
    rec = recs[2]
    g0 = fit.elastic_modulus_guess(rec.t, rec.sigma, rec.gamma, 0.05, 0.01)
    assert g0 == pytest.approx(m.G, rel=0.3)


# --------------------------------------------------------------------------
# the Jacobian: a column that cannot be computed is never a column of zeros


def _fail_models_above(monkeypatch, limit):
    """Make every record's model evaluation raise for sigma_D above ``limit()`` Pa (None: never)."""
    real = fit.Prepared.solve

    def solve(self, model, f0):
        bound = limit()
        if bound is not None and model.sigma_D > bound:
            raise FloatingPointError("forced failure of a perturbed model")
        return real(self, model, f0)

    monkeypatch.setattr(fit.Prepared, "solve", solve)


def test_normal_fit_has_available_uncertainties():
    _, recs = _records(noise=2e-6)
    res = fit.fit_records(recs[:4], G0=1.8e4, sigma_D0=12.0)
    assert res.uncertainty == "available"
    assert all(math.isfinite(v) and v > 0 for v in res.stderr.values()), res.stderr
    assert np.all(np.isfinite(res.cov_log_full)) and np.all(np.isfinite(res.cov_log))
    assert all(math.isfinite(v) for v in res.f0_stderr_rel.values())


def test_a_column_failing_at_the_optimum_makes_the_uncertainties_unavailable(monkeypatch):
    _, recs = _records(noise=2e-6)
    normal = fit.fit_records(recs[:4], G0=1.8e4, sigma_D0=12.0)
    # the optimiser runs untouched; once it has returned, any model with sigma_D above the optimum's fails, as it
    # would at the edge of its valid range: only the +1e-5 step of ln sigma_D in the covariance's Jacobian hits it
    armed = {}
    real_least_squares = fit.least_squares

    def least_squares(*args, **kwargs):
        sol = real_least_squares(*args, **kwargs)
        armed["sigma_D"] = math.exp(sol.x[2]) * (1 + 1e-7)
        return sol

    monkeypatch.setattr(fit, "least_squares", least_squares)
    _fail_models_above(monkeypatch, lambda: armed.get("sigma_D"))
    res = fit.fit_records(recs[:4], G0=1.8e4, sigma_D0=12.0)
    assert res.uncertainty.startswith("unavailable"), res.uncertainty
    assert "column of ln sigma_D" in res.uncertainty and "forced failure" in res.uncertainty, res.uncertainty
    assert "ln G" not in res.uncertainty and "ln f0" not in res.uncertainty  # only the failed column is named
    assert all(math.isnan(v) for v in res.stderr.values()), res.stderr
    assert np.all(np.isnan(res.cov_log)) and np.all(np.isnan(res.cov_log_full))
    assert all(math.isnan(v) for v in res.f0_stderr_rel.values())
    # the optimum itself is the normal fit's
    assert (res.G, res.a, res.r, res.sigma_D, res.cost) == (normal.G, normal.a, normal.r, normal.sigma_D, normal.cost)


def test_a_column_failing_during_the_optimisation_fails_the_start(monkeypatch):
    _, recs = _records(noise=2e-6)
    _fail_models_above(monkeypatch, lambda: 200.0)  # a start at sigma_D = 500 Pa cannot build its first Jacobian
    with pytest.raises(fit.JacobianError, match="column of ln sigma_D") as err:
        fit.fit_records(recs[:4], G0=1.8e4, sigma_D0=500.0)
    assert set(err.value.failures) == {"ln G", "ln a", "ln sigma_D"} | {f"ln f0[{r.name}]" for r in recs[:4]}
    # fit_multistart leaves the failed start out and keeps the other
    res = fit.fit_multistart(recs[:4], G0=1.8e4, sigma_D0s=(12.0, 500.0))
    assert res.n_starts == 1 and res.start.sigma_D == 12.0
    assert res.uncertainty == "available"


def test_fit_with_G_fixed_recovers_a_and_sigma_D_and_says_G_was_fixed():
    m, recs = _records(noise=2e-6)
    free = fit.fit_records(recs, G0=1.5e4, sigma_D0=14.0)
    res = fit.fit_records(recs, G0=m.G, sigma_D0=14.0, fix_G=True)  # G known: the independent modulus
    assert res.success and res.fixed == ("G",) and free.fixed == ()
    assert res.G == pytest.approx(m.G, rel=1e-12) and res.stderr["G"] == 0.0
    assert res.dof == free.dof + 1  # one parameter fewer
    for name, true in (("a", m.a), ("r", m.r), ("sigma_D", m.sigma_D)):
        got = getattr(res, name)
        assert abs(got / true - 1) < 0.02, (name, got, true)
        assert 0 < res.stderr[name] and abs(got - true) < 4 * res.stderr[name] + 1e-12 * true
        # knowing G can only narrow the others' errors (the conditional covariance)
        assert res.stderr[name] <= free.stderr[name] * (1 + 1e-6)
    assert math.isnan(res.corr_G_a_sigmaD[0, 1]) and math.isfinite(res.corr_G_a_sigmaD[1, 2])


def test_fit_with_a_wrong_fixed_G_is_worse_and_shifts_sigma_D():
    m, recs = _records(noise=2e-6)
    right = fit.fit_records(recs, G0=m.G, sigma_D0=14.0, fix_G=True)
    wrong = fit.fit_records(recs, G0=1.3 * m.G, sigma_D0=14.0, fix_G=True)
    assert wrong.G == pytest.approx(1.3 * m.G) and wrong.cost > 10 * right.cost
    with pytest.raises(ValueError, match="fixed modulus"):
        fit.FixedModulus(fit.Problem(*fit.prepare_records(recs[:1], None, None)), -1.0)


def test_cost_profile_in_sigma_D_has_its_minimum_at_the_fixed_G_optimum():
    m, recs = _records(noise=2e-6)
    res = fit.fit_records(recs, G0=m.G, sigma_D0=14.0, fix_G=True)
    grid = res.sigma_D * np.array([0.8, 0.9, 0.97, 1.0, 1.03, 1.1, 1.25])
    cost = fit.cost_profile(recs, G=m.G, sigma_Ds=grid, sigma_D=res.sigma_D, a0=res.a, f0_groups=res.f0_groups)
    assert np.all(np.isfinite(cost))
    assert int(np.argmin(cost)) == 3 and cost[3] == pytest.approx(res.cost, rel=1e-3)
    # convex around the optimum: each step away costs more
    assert np.all(np.diff(cost[3:]) > 0) and np.all(np.diff(cost[:4]) < 0)
