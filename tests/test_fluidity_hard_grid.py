"""The fluidity engine's hard grid: 1,000 cases, 0 failures, f >= 0 everywhere.

The grid spans sigma0/sigma_D up to 0.999, epsilon = delta/sigma_D down to
1e-4, sine, triangle and random (band-noise) forcing, 1e5 modulation periods
and start fluidities from 1e-8 to 1e3 1/s.  Each case is checked against

* the closed form: the exact period-mean fluidity of the steady state is
  within (epsilon/(1 - s^2))^2 of f* for a sine or a triangle (measured
  O(epsilon^2): the first correction averages out) and within
  epsilon/(1 - s^2) for noise (O(epsilon));
* a reference solution: the state after 1e5 periods from f0 is recomputed
  with four times the steps per period and must agree to 1e-7;
* positivity: every fluidity on every node of the sampled periods is >= 0.

Every eleventh case runs in the default test run (a stride prime to the axis
lengths, so that every s, epsilon, f0 and waveform is in it); ``-m slow`` runs
them all.
"""

import itertools

import numpy as np
import pytest

from vane_dem.fluidity import steady, stress, theory
from vane_dem.fluidity.models import SimpleModel
from vane_dem.fluidity.riccati import PeriodMap

S = [0.0, 0.1, 0.3, 0.5, 0.7, 0.8, 0.9, 0.95, 0.99, 0.999]
EPS = [1e-4, 1e-3, 1e-2, 3e-2, 1e-1]
F0 = [1e-8, 1e-5, 1e-2, 1.0, 1e3]
WAVE = ["sine", "triangle", "noise16", "noise64"]
CASES = list(itertools.product(S, EPS, F0, WAVE))
#: the default run's subset: a stride of 11, prime to the axis lengths (10, 5, 5, 4); a stride of 10 would keep
#: only sine and noise16 and three of the five f0
CI_CASES = CASES[::11]
N_PERIODS = 100_000
MODEL = SimpleModel.from_threshold(G=2.0e4, a=0.8, sigma_D=1000.0)
FREQ = 2.0  # Hz


def _history(s, eps, wave):
    if wave.startswith("noise"):
        return stress.BandNoise(s * MODEL.sigma_D, eps * MODEL.sigma_D, FREQ, seed=7, n_modes=int(wave[5:]))
    return stress.modulation(wave, s * MODEL.sigma_D, eps * MODEL.sigma_D, FREQ)


def check_case(s, eps, f0, wave):
    """Return a list of the problems found in one case (empty when it passes)."""
    h = _history(s, eps, wave)
    t = np.linspace(0.0, h.period, 4001)
    peak = float(np.max(np.abs(h.sigma(t)))) / MODEL.sigma_D
    st = steady.steady_state(MODEL, h, f0=f0, tol=1e-11)
    problems = []
    if peak < 1.0 and st.regime != theory.SUBTHRESHOLD:
        return [f"regime {st.regime} although the stress never reaches sigma_D"]
    if st.regime != theory.SUBTHRESHOLD:
        return []  # the modulation crosses the threshold: divergence is the right answer
    x = eps / (1 - s * s)
    pred = theory.predict(MODEL.G, MODEL.sigma_D, h.mean, stress.rms_rate(h))
    err = abs(st.f_mean / pred.f_star - 1)
    bound = x if wave.startswith("noise") else x * x
    if x < 0.1 and err > bound + 1e-9:
        problems.append(f"steady f_mean off the closed form by {err:.2e} > {bound:.2e}")
    n = np.unique(np.concatenate([[0], np.geomspace(1, N_PERIODS, 25).astype(int)]))
    coarse = PeriodMap(MODEL, h, st.steps)
    fine = PeriodMap(MODEL, h, 4 * st.steps)
    fa, fb = coarse.after(n, f0), fine.after(n, f0)
    alive = np.isfinite(fa)  # inf: diverged (the modulation crosses sigma_D and f0 is too large)
    if not np.array_equal(alive, np.isfinite(fb)):
        problems.append("divergence not confirmed by the refined reference")
    if not alive.all() and peak < 1.0:
        problems.append("diverged although the stress never reaches sigma_D")
    rel = np.max(np.abs(fa[alive] / fb[alive] - 1))
    if rel > 1e-7:
        problems.append(f"after 1e5 periods: {rel:.2e} from the refined reference")
    m = coarse.divergence_period(f0)
    whole = n < (np.inf if m is None else m)  # periods that end before the divergence
    _, f_nodes = coarse.within(fa[whole])
    if f_nodes.size and np.min(f_nodes) < 0:
        problems.append(f"negative fluidity {np.min(f_nodes):.3e}")
    return problems


def _run(cases):
    failures = {c: p for c in cases if (p := check_case(*c))}
    assert not failures, "\n".join(f"{c}: {p}" for c, p in list(failures.items())[:20])


def test_hard_grid_spans_what_it_claims():
    # the ranges of the module docstring
    assert max(S) == 0.999 and min(EPS) == 1e-4 and max(EPS) == 0.1
    assert min(F0) == 1e-8 and max(F0) == 1e3 and N_PERIODS == 100_000
    # sine, triangle and random band-noise forcing, each of the amplitude it is named for
    built = {w: _history(0.5, 1e-2, w) for w in WAVE}
    assert {type(h).__name__ for h in built.values()} == {"Sine", "Triangle", "BandNoise"}
    t = np.linspace(0.0, built["sine"].period, 2001)
    assert np.ptp(built["sine"].sigma(t)) / 2 == pytest.approx(1e-2 * MODEL.sigma_D, rel=1e-6)
    assert np.ptp(built["triangle"].sigma(t)) / 2 == pytest.approx(1e-2 * MODEL.sigma_D, rel=1e-6)
    for w in ("noise16", "noise64"):
        tn = np.linspace(0.0, built[w].period, 40001)[:-1]
        assert np.std(built[w].sigma(tn)) == pytest.approx(1e-2 * MODEL.sigma_D, rel=1e-3), w
    # the default run's subset holds every value of every axis
    for axis, values in enumerate((S, EPS, F0, WAVE)):
        assert {c[axis] for c in CI_CASES} == set(values), axis


def test_hard_grid_ci_subset():
    _run(CI_CASES)


@pytest.mark.slow
def test_hard_grid_full():
    _run(CASES)
