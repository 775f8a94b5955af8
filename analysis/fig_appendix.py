"""Regenerate the appendix figures of the letter as PNG.

* ``appendix_exponents.png`` -- fluidity against time for four exponent sets
  (alpha, lambda, nu) of Eq. (Ap4), sigma0 = 0.7, delta = 0.05, a = 1
  (reduced units: G = sigma_D = 1 Pa, so r = 1; omega = 1 rad/s).  The
  fluidity stays finite iff nu != lambda; (2, 1, 1) creeps logarithmically.
* ``appendix_random_forcing.png`` -- the random-forcing collapse: steady
  strain rate divided by the RMS stress rate, G gamma_dot_inf / Sigma_dot,
  against sigma0/sigma_D for band noise of several amplitudes and cut-offs
  (a = 0.1, f0 = 10 1/s), against the analytic s / sqrt(1 - s^2).

Run: ``python analysis/fig_appendix.py [--out DIR] [--quick]``.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from vane_dem import storage  # noqa: E402
from vane_dem.fluidity import steady, stress  # noqa: E402
from vane_dem.fluidity.general import integrate_general  # noqa: E402
from vane_dem.fluidity.models import GeneralModel, SimpleModel  # noqa: E402
from vane_dem.fluidity.riccati import integrate_simple  # noqa: E402

EXPONENTS = [(2.0, 0.0, 2.0), (2.0, 1.0, 1.0), (2.0, 1.0, 2.0), (1.0, 0.0, 1.0)]
OMEGA = 1.0  # rad/s


def exponent_curves(t_end: float = 2e4, n_out: int = 200, f0: float = 1.0) -> dict:
    """f(t) for each exponent set under sigma = 0.7 + 0.05 sin(t) (reduced units)."""
    h = stress.Sine(0.7, 0.05, OMEGA / (2 * math.pi))
    t = np.concatenate([[0.0], np.geomspace(1e-2, t_end, n_out)])
    out = {}
    for ex in EXPONENTS:
        m = GeneralModel(1.0, 1.0, 1.0, *ex)
        if m.is_simple:
            tr = integrate_simple(SimpleModel(1.0, 1.0, 1.0), h, t, f0, max_step=h.period / 64)
        else:
            tr = integrate_general(m, h, t, f0, rtol=1e-8, max_step=h.period / 8)
        out[ex] = (tr.t, tr.f)
    return out


def random_forcing(a: float = 0.1, quick: bool = False) -> dict:
    """G gamma_dot_inf / Sigma_dot against s for band noise of several (std, f_c)."""
    s_values = np.linspace(0.05, 0.95, 7 if quick else 19)
    model = SimpleModel.from_threshold(1.0, a, 1.0)
    series = {}
    for std, fc in [(0.002, 1.0), (0.005, 0.5), (0.01, 2.0)]:
        y = []
        for s in s_values:
            noise = stress.BandNoise(s, std, fc, seed=11, n_modes=32)
            st = steady.steady_state(model, noise, f0=10.0, tol=1e-9)
            y.append(model.G * st.gamma_dot_mean / noise.rms_rate())
        series[(std, fc)] = (s_values, np.array(y))
    return series


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).parent / "out"))
    ap.add_argument("--quick", action="store_true", help="shorter runs, fewer points")
    args = ap.parse_args(argv)
    out = Path(args.out)

    curves = exponent_curves(t_end=2e3 if args.quick else 2e4)
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for (al, la, nu), (t, f) in curves.items():
        ax.loglog(t[1:], f[1:], label=rf"$(\alpha,\lambda,\nu)=({al:g},{la:g},{nu:g})$")
    ax.set_xlabel(r"$t\,\omega$")
    ax.set_ylabel(r"fluidity $f/\omega$")
    ax.set_title(r"Eq. (Ap4), $\sigma_0=0.7$, $\delta=0.05$, $a=1$")
    ax.legend(fontsize=8)
    fig.tight_layout()
    storage.save_figure(fig, out / "appendix_exponents.png", dpi=120)
    plt.close(fig)

    series = random_forcing(quick=args.quick)
    fig, ax = plt.subplots(figsize=(5.5, 4))
    s = np.linspace(0.0, 0.97, 200)
    ax.plot(s, s / np.sqrt(1 - s**2), "k-", label=r"$s/\sqrt{1-s^2}$")
    for (std, fc), (x, y) in series.items():
        ax.plot(x, y, "o", ms=4, label=rf"noise std {std:g} $\sigma_D$, $f_c$ = {fc:g} Hz")
    ax.set_xlabel(r"$\sigma_0/\sigma_D$")
    ax.set_ylabel(r"$G\,\dot\gamma_\infty / \sigma(\dot\sigma)$")
    ax.set_title(r"random forcing, $a=0.1$, $f_0=10\,$s$^{-1}$")
    ax.legend(fontsize=8)
    fig.tight_layout()
    storage.save_figure(fig, out / "appendix_random_forcing.png", dpi=120)
    plt.close(fig)
    print(f"figures written to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
