"""The period-mean fit: bin means of the model against bin means of the record, on synthetic records of the model.

Known answers: a finely sampled triangle keeps its value with its corners
alone; the model's period means from 10 outputs a period differ from those
of every sample by one constant (the offset the fit projects out); and a fit
of noisy records of the model itself, G held at its true value, recovers a
and sigma_D and ends on its convergence criterion, not on its budget.
"""

import math

import numpy as np
import pytest

from vane_dem.errors import InputError
from vane_dem.fluidity import models, riccati, stress
from vane_dem.measure import fit, fit_data

G, SD, A = 1.5e4, 20.0, 0.3  # Pa, Pa, 1 -- the letter study's lock-in G and measured sigma_D
T_W, DT = 0.05, 3.125e-4     # s: the letter's hold and sampling interval


def _history(s0, delta, freq):
    mod = stress.Triangle(s0, delta, freq) if delta > 0 else stress.Constant(s0)
    return stress.letter_protocol(math.inf, s0, T_W, mod)


def _records(noise, seed=3, periods=16):
    """Creep and modulated records of the simple model (G, A, SD), strain noise ``noise``, binned as a study bins them."""
    m = models.SimpleModel.from_threshold(G, A, SD)
    rng = np.random.default_rng(seed)
    recs = []
    for s0 in (6.0, 12.0):
        for delta, freq in ((0.0, 0.0), (0.36, 40.0), (0.72, 40.0), (0.72, 80.0)):
            t1 = T_W + (periods / freq if freq else 0.4)
            t = np.arange(1, int(round(t1 / DT)) + 1) * DT
            h = _history(s0, delta, freq)
            tr = riccati.integrate_simple(m, h, t, 30.0, max_step=DT / 2)
            assert tr.blowup_time is None
            g = tr.gamma + s0 / G + rng.normal(0.0, noise, t.size)
            t0 = T_W / 4
            sel = t >= t0
            bins = fit.hold_and_period_bins(0.0, float(t[sel][0]), float(t[-1]), T_W if freq else t1, freq)
            recs.append(fit.FitRecord(f"s{s0}_d{delta}_f{freq}", t[sel], h.sigma(t[sel]), g[sel], 0.0,
                                      "modulated" if freq else "creep", f0_group=f"s{s0}", bins=bins))
    return m, recs


def test_a_triangle_keeps_its_values_with_its_corners_alone():
    t = np.arange(0, 4001) * DT / 2
    h = _history(10.0, 1.0, 40.0)
    fine = stress.Sampled(t, h.sigma(t))
    thin = fit_data.breakpoints(fine)
    assert len(thin.t) < len(t) / 20
    np.testing.assert_allclose(thin.sigma(t), fine.sigma(t), rtol=0, atol=1e-12)
    sine = stress.Sampled(t, 10.0 + np.sin(2 * np.pi * 40.0 * t))  # curved but at its inflections: kept
    thin = fit_data.breakpoints(sine)
    assert len(thin.t) > 0.95 * len(t)
    np.testing.assert_allclose(thin.sigma(t), sine.sigma(t), rtol=0, atol=1e-9)


def test_bin_means_average_each_bin_and_drop_empty_ones():
    t = np.arange(10.0)
    avg = fit_data.bin_means(t, [0.0, 2.0, 2.5, 2.9, 5.0, 20.0])  # [2.5, 2.9) holds no sample
    np.testing.assert_allclose(avg @ t, [0.5, 2.0, 3.5, 7.0])
    for bad in ([1.0], [0.0, 1.0, 1.0], [[0.0, 1.0]]):
        with pytest.raises(InputError, match="bins"):
            fit_data.bin_means(t, bad)


def test_hold_and_period_bins():
    e = fit.hold_and_period_bins(0.0, 0.0125, 0.45, 0.05, 40.0)
    hold, mod = e[e <= 0.05], e[e >= 0.05]
    assert hold[0] == pytest.approx(0.0125) and hold[-1] == pytest.approx(0.05)
    assert len(hold) - 1 == math.ceil(16 * math.log10(4))  # 16 a decade over a factor 4 in time
    np.testing.assert_allclose(np.diff(mod), 1 / 40.0)
    assert len(mod) - 1 == 16  # whole periods only
    creep = fit.hold_and_period_bins(0.0, 0.0125, 0.45, 0.45, 0.0)
    assert np.all(np.diff(np.log(creep)) == pytest.approx(np.log(0.45 / 0.0125) / (len(creep) - 1)))


def test_the_model_period_means_from_ten_outputs_are_those_of_every_sample_half_a_sample_later():
    _, recs = _records(noise=0.0)
    rec = recs[2]  # 12 % of sigma0 at 40 Hz
    m = models.SimpleModel.from_threshold(G, A, SD)
    (d,), _ = fit_data.prepare_records([rec])
    assert d.n >= 16 and len(d.t) < 0.2 * len(rec.window()[0])
    thin = d.observe(d.prepared.solve(m, [30.0])[0])[0]
    t, _, _ = rec.window()
    full, _ = fit.model_strain(m, t, rec.history(), 30.0)
    exact = fit_data.bin_means(t, rec.bins) @ full
    # The 10 outputs of a period's 80 samples are centred half a sample after the 80's centre (integer
    # picks of an even count): the mean is the full one shifted by DT / 2, i.e. off by DT / 2 x the drift rate,
    # the only error left (the periodic part averages out exactly).
    n_hold = int(np.sum(rec.bins < T_W + 1e-12)) - 1
    per = slice(n_hold, None)
    rate = np.gradient(exact[per]) * 40.0  # the drift rate, 1/s, from period to period
    few = (fit_data.bin_means(t, rec.bins) > 0).sum(axis=1) <= fit_data.BIN_OUTPUTS  # bins kept whole: exact
    assert few[:3].all()
    np.testing.assert_allclose(thin[few], exact[few], rtol=0, atol=1e-15)
    assert np.all(np.abs(thin[per] - exact[per] - 0.5 * DT * rate) < 0.1 * 0.5 * DT * np.abs(rate))


def test_period_mean_fit_with_G_held_recovers_a_and_sigma_D_and_converges():
    m, recs = _records(noise=2e-6)
    res = fit.fit_multistart(recs, G0=G, sigma_D0s=(14.0, 40.0), a0s=(None, 3.0), screen=15, max_nfev=100,
                             fix_G=True, tol=1e-6)
    assert res.success and res.nfev < 100, res.message
    assert res.sigma_D == pytest.approx(m.sigma_D, rel=0.05)
    assert res.a == pytest.approx(m.a, rel=0.10)
    assert res.fixed == ("G",) and res.G == pytest.approx(G, rel=1e-12)
    assert res.n_starts == 4 and res.nfev_all_starts <= 4 * 15 + 100


def test_a_start_at_another_fits_optimum_ends_no_higher():
    _, recs = _records(noise=2e-6)
    held = fit.fit_multistart(recs, G0=G, sigma_D0s=(14.0,), screen=15, max_nfev=100, fix_G=True, tol=1e-6)
    x = np.log([held.G, held.a, held.sigma_D] + list(held.f0_groups.values()))
    # the free fit from far starts, and from the held optimum
    free = fit.fit_multistart(recs, G0=3 * G, sigma_D0s=(60.0,), screen=5, max_nfev=100, tol=1e-6, x_starts=(x,))
    assert free.cost <= held.cost * (1 + 1e-9)
    assert free.n_starts == 2


def test_late_increment_ratio_says_a_hold_arrests_faster_than_the_logarithm():
    from vane_dem.study.products.report import late_increment_ratio

    t = np.linspace(0.01, 1.0, 400)
    model = 1e-3 * np.log(t / 0.01)                      # the model's logarithmic creep
    assert late_increment_ratio(t, 2 * model, model) == pytest.approx(2.0)
    arrested = 1e-3 * np.log(np.minimum(t, 0.3) / 0.01)  # the DEM stops at 0.3 s
    assert late_increment_ratio(t, arrested, model) < 0.5
    assert late_increment_ratio(t, model, np.zeros_like(t)) is None


def test_a_bounded_fit_ends_on_its_bound_and_names_it():
    m, recs = _records(noise=2e-6)
    res = fit.fit_records(recs, G0=G, sigma_D0=14.0, a0=3.0, max_nfev=100, fix_G=True, tol=1e-6, sigma_D_max=15.0)
    assert res.at_bound == ("ln sigma_D",)
    assert res.sigma_D == pytest.approx(15.0, rel=1e-5)
    free = fit.fit_records(recs, G0=G, sigma_D0=14.0, a0=3.0, max_nfev=100, fix_G=True, tol=1e-6, sigma_D_max=1e3)
    assert free.at_bound == () and free.sigma_D == pytest.approx(m.sigma_D, rel=0.05)
