"""Known answers of the fluidity model: closed-form limits, independent references, the letter's theory."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vane_dem.fluidity import steady, stress, theory
from vane_dem.fluidity.general import integrate_general
from vane_dem.fluidity.models import GeneralModel, SimpleModel
from vane_dem.fluidity.riccati import PeriodMap, integrate_simple

MODEL = SimpleModel.from_threshold(G=1e4, a=1.0, sigma_D=1000.0)


def reference(model, history, t_eval, f0, rtol=1e-12):
    """Direct integration of (f, gamma) by scipy's DOP853: an independent reference."""
    def rhs(t, y):
        s, sd = history.sigma(t), history.rate(t)
        return [model.fdot(y[0], s, sd), (sd + y[0] * s) / model.G]
    sol = solve_ivp(rhs, (t_eval[0], t_eval[-1]), [f0, 0.0], t_eval=t_eval, method="DOP853",
                    rtol=rtol, atol=[1e-14, 1e-14], max_step=0.02)
    return sol.y


def test_constant_stress_creep_is_logarithmic():
    """Below threshold f -> 1/(a (1 - s^2) t) and the strain grows as ln t, from f = 1e3 to 1e-10 1/s."""
    s, f0 = 0.7, 1e3
    t = np.concatenate([[0.0], np.geomspace(1e-6, 2e10, 1200)])
    tr = integrate_simple(MODEL, stress.Constant(s * MODEL.sigma_D), t, f0)
    assert tr.f[-1] < 1e-10
    f_exact = theory.creep_fluidity(t, f0, MODEL.a, s)
    assert np.max(np.abs(tr.f / f_exact - 1)) < 1e-12
    late = t > 1e5
    assert np.allclose(tr.f[late] * MODEL.a * (1 - s * s) * t[late], 1.0, rtol=1e-7)
    g_exact = theory.creep_strain(t, f0, MODEL.a, s, MODEL.gamma_c)
    assert np.max(np.abs(tr.gamma[1:] / g_exact[1:] - 1)) < 1e-6
    # logarithmic: equal strain increments per decade at late times
    dec = np.interp([1e7, 1e8, 1e9], t, tr.gamma)
    assert np.diff(dec)[1] == pytest.approx(np.diff(dec)[0], rel=1e-3)


def test_above_threshold_fluidity_diverges_in_finite_time():
    """sigma0 > sigma_D: f = f0 / (1 - |b| f0 t), divergent at t_c = 1/(|b| f0)."""
    s, f0 = 1.2, 0.5
    b = MODEL.a * (s * s - 1)
    t_c = 1.0 / (b * f0)
    t = np.linspace(0.0, 2 * t_c, 4001)
    tr = integrate_simple(MODEL, stress.Constant(s * MODEL.sigma_D), t, f0)
    assert tr.blowup_time == pytest.approx(t_c, abs=t[1] - t[0])
    early = tr.t < 0.9 * t_c
    assert np.allclose(tr.f[early], f0 / (1 - b * f0 * tr.t[early]), rtol=1e-10)
    assert theory.predict(MODEL.G, MODEL.sigma_D, s * MODEL.sigma_D, 1.0).regime == theory.FLOW
    assert steady.steady_state(MODEL, stress.Sine(s * MODEL.sigma_D, 10.0, 1.0)).regime == theory.FLOW


def test_vanishing_modulation_recovers_creep():
    s, f0 = 0.6, 1.0
    t = np.linspace(0.0, 50.0, 501)
    tr = integrate_simple(MODEL, stress.Sine(s * MODEL.sigma_D, 1e-9, 1.0), t, f0, max_step=1 / 64)
    assert np.allclose(tr.f, theory.creep_fluidity(t, f0, MODEL.a, s), rtol=1e-9)


@pytest.mark.parametrize("hist", [stress.Sine(700.0, 50.0, 1.0), stress.Triangle(600.0, 80.0, 0.5)])
def test_integrator_matches_dop853_reference(hist):
    t = np.linspace(0.0, 12.0, 241)
    tr = integrate_simple(MODEL, hist, t, 0.05, max_step=hist.period / 128)
    f_ref, g_ref = reference(MODEL, hist, t, 0.05)
    assert np.max(np.abs(tr.f / f_ref - 1)) < 1e-8
    assert np.max(np.abs(tr.gamma - g_ref)) < 1e-9 * np.max(np.abs(g_ref))


def test_fluidity_never_negative_from_zero():
    t = np.linspace(0.0, 30.0, 3001)
    tr = integrate_simple(MODEL, stress.Triangle(900.0, 5.0, 2.0), t, 0.0, max_step=1 / 128)
    assert tr.f[0] == 0.0 and np.all(tr.f >= 0.0) and tr.f[-1] > 0


def test_period_map_powers_match_step_by_step_integration():
    h = stress.Sine(800.0, 20.0, 2.0)
    pm = PeriodMap(MODEL, h, 256)
    n = np.array([0, 1, 7, 40])
    tr = integrate_simple(MODEL, h, n * h.period, 3.0, max_step=h.period / 256)
    assert np.allclose(pm.after(n, 3.0), tr.f, rtol=1e-12)


def test_general_model_with_letter_exponents_is_the_simple_model():
    g = GeneralModel(MODEL.G, MODEL.a, MODEL.r, 2.0, 0.0, 2.0)
    h = stress.Sine(700.0, 50.0, 1.0)
    t = np.linspace(0.0, 8.0, 81)
    a = integrate_simple(MODEL, h, t, 0.1, max_step=1 / 256)
    b = integrate_general(g, h, t, 0.1, rtol=1e-11, max_step=0.05)
    assert np.allclose(a.f, b.f, rtol=1e-7)
    assert np.allclose(a.gamma, b.gamma, rtol=1e-7, atol=1e-12)


def test_exact_steady_state_agrees_with_independent_general_path():
    """Moebius fixed point (simple path) against Brent on an LSODA period map (general path)."""
    h = stress.Sine(700.0, 50.0, 1.0)
    a = steady.steady_state(MODEL, h, tol=1e-10)
    b = steady._steady_general(GeneralModel(MODEL.G, MODEL.a, MODEL.r), h, 0.0, 1e-10)
    assert a.f_mean == pytest.approx(b.f_mean, rel=1e-8)
    assert a.gamma_dot_mean == pytest.approx(b.gamma_dot_mean, rel=1e-8)
    assert a.eta == pytest.approx(700.0 / a.gamma_dot_mean)


@pytest.mark.parametrize("s", [0.0, 0.5, 0.9])
def test_steady_state_tends_to_closed_form_with_order_epsilon_error(s):
    """The leading-order f* is within O(epsilon) of the exact period mean.

    Measured, the error is in fact O(epsilon^2) for a sine: the first-order
    correction f^(1) is a pure oscillation whose period mean vanishes.
    """
    errs = []
    epss = np.array([1e-2, 1e-3, 1e-4])
    for eps in epss:
        h = stress.Sine(max(s, 1e-3) * MODEL.sigma_D, eps * MODEL.sigma_D, 1.0)
        st = steady.steady_state(MODEL, h, tol=1e-11)
        pred = theory.predict(MODEL.G, MODEL.sigma_D, h.mean, h.rms_rate())
        errs.append(abs(st.f_mean / pred.f_star - 1))
    slope = np.polyfit(np.log10(epss), np.log10(errs), 1)[0]
    assert all(e < eps for e, eps in zip(errs, epss)), errs
    assert 1.8 < slope < 2.2, (errs, slope)


def test_sine_and_triangle_with_equal_rms_rate_give_the_same_f_star():
    sd = stress.Sine(600.0, 1.0, 1.0).rms_rate()
    tri = stress.Triangle(600.0, sd / 4.0, 1.0)  # 4 delta f = Sigma_dot
    a = steady.steady_state(MODEL, stress.Sine(600.0, 1.0, 1.0))
    b = steady.steady_state(MODEL, tri)
    assert tri.rms_rate() == pytest.approx(sd)
    assert a.f_mean == pytest.approx(b.f_mean, rel=3e-3)  # O(epsilon) with epsilon = 1e-3


def test_band_noise_statistics_and_rms_rate():
    n = stress.BandNoise(500.0, 7.0, 5.0, seed=3, n_modes=32)
    t = np.linspace(0.0, n.period, 20001)[:-1]
    assert np.std(n.sigma(t)) == pytest.approx(7.0, rel=1e-9)
    assert np.mean(n.sigma(t)) == pytest.approx(500.0, rel=1e-12)
    assert np.std(n.rate(t)) == pytest.approx(n.rms_rate(), rel=1e-9)
    # a flat band 0..f_c has <(2 pi f)^2> -> (2 pi f_c)^2 / 3 as the lines fill it
    assert n.rms_rate() == pytest.approx(2 * math.pi * 5.0 * 7.0 / math.sqrt(3), rel=0.05)
    assert not np.allclose(n.sigma(t), stress.BandNoise(500.0, 7.0, 5.0, seed=4, n_modes=32).sigma(t))


def test_noise_steady_state_follows_rms_rate_prediction():
    n = stress.BandNoise(500.0, 1.0, 2.0, seed=1, n_modes=16)
    st = steady.steady_state(MODEL, n, tol=1e-9)
    pred = theory.predict(MODEL.G, MODEL.sigma_D, 500.0, n.rms_rate())
    assert st.gamma_dot_mean == pytest.approx(pred.gamma_dot_inf, rel=5e-3)


def test_envelope_solution_solves_the_envelope_equation():
    args = dict(a=0.7, sigma_D=1000.0, sigma0=600.0, sigma_dot=30.0)
    t = np.linspace(0.0, 200.0, 2001)
    for f_init in (0.0, 0.01, 5.0):
        f = theory.envelope_solution(t, f_init, **args)
        ref = solve_ivp(lambda _, y: theory.envelope_rate(y, **args), (0, 200.0), [f_init], t_eval=t,
                        method="DOP853", rtol=1e-12, atol=1e-15).y[0]
        assert np.allclose(f, ref, rtol=1e-9, atol=1e-13)
    fs = theory.predict(1e4, 1000.0, 600.0, 30.0).f_star
    assert theory.envelope_solution([1e6], 0.0, **args)[0] == pytest.approx(fs, rel=1e-12)


def test_envelope_tracks_the_full_model_transient():
    eps = 1e-3
    h = stress.Sine(500.0, eps * MODEL.sigma_D, 1.0)
    pm = PeriodMap(MODEL, h, 128)
    n = np.arange(0, 20000, 500)
    env = theory.envelope_solution(n * h.period, 0.0, MODEL.a, MODEL.sigma_D, 500.0, h.rms_rate())
    full = pm.period_means(pm.after(n, 0.0))[0]
    assert np.allclose(full[1:], env[1:], rtol=0.02)


def test_appendix_finite_fluidity_iff_nu_differs_from_lambda():
    h = stress.Sine(0.7, 0.05, 1 / (2 * math.pi))
    finite = GeneralModel(1.0, 1.0, 1.0, 2.0, 0.0, 1.0)
    st = steady.steady_state(finite, h)
    assert st.regime == theory.SUBTHRESHOLD and st.f_mean > 0
    same = GeneralModel(1.0, 1.0, 1.0, 2.0, 1.0, 1.0)
    assert steady.steady_state(same, h).regime == "no_steady_state"


def test_predict_matches_letter_formula():
    G, sD, s0, delta, fs = 2e5, 1240.0, 1100.0, 7.5, 0.02
    omega = 2 * math.pi * fs
    p = theory.predict(G, sD, s0, theory.sigma_dot_sine(delta, fs))
    f_letter = omega * (delta / sD) / math.sqrt(2 * (1 - s0**2 / sD**2))
    assert p.f_star == pytest.approx(f_letter, rel=1e-14)
    assert p.eta == pytest.approx(G / f_letter)
    assert p.gamma_dot_inf == pytest.approx(f_letter * s0 / G)
    assert theory.sigma_dot_triangle(delta, fs) == pytest.approx(theory.r_sigma(delta, fs))
