"""Work-precision benchmark of the fluidity engine against scipy's own solvers.

Problem: the simple model (G = 1e4 Pa, a = 1, sigma_D = 1000 Pa) under a sine
of sigma0 = 0.7 sigma_D, epsilon = delta/sigma_D = 0.01, f_sigma = 1 Hz, from
f0 = 1 1/s, for 1e4 periods.  Measured quantity: the mean fluidity over the
last period.  Reference: the period map with 4096 Magnus steps per period
(its own convergence is printed, and it agrees with the tightest DOP853).

Methods, all run side by side in this one process:

* ``floquet``: vane_dem's period map (one period of Magnus steps, then M^n in
  closed form), at several steps per period;
* ``magnus-scan``: vane_dem's step-by-step integrator over all 1e4 periods;
* ``envelope``: the averaged (saddle-node) equation, closed form;
* ``closed form``: f* of the letter (steady state only);
* scipy ``solve_ivp`` LSODA, DOP853 and Radau on (f, int f dt) at several tolerances.

Times are medians of repeats (``--repeats``); the machine is shared, so the
ratios matter more than the seconds.  Also timed: ``steady_state`` to 1e-8.

Run: ``python analysis/bench_fluidity.py [--quick]``; writes
``analysis/out/bench_fluidity.md``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from vane_dem import storage
from vane_dem.fluidity import steady, stress, theory
from vane_dem.fluidity.models import SimpleModel
from vane_dem.fluidity.riccati import PeriodMap, integrate_simple

MODEL = SimpleModel.from_threshold(G=1e4, a=1.0, sigma_D=1000.0)
HIST = stress.Sine(700.0, 10.0, 1.0)
F0 = 1.0
N_PERIODS = 10_000
T_END = N_PERIODS * HIST.period


def timed(fn, repeats):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def floquet(steps):
    pm = PeriodMap(MODEL, HIST, steps)
    return pm.period_means(pm.after([N_PERIODS - 1], F0))[0][0]


def magnus_scan(steps):
    t = np.array([T_END - HIST.period, T_END])
    tr = integrate_simple(MODEL, HIST, t, F0, max_step=HIST.period / steps, t_start=0.0)
    # the strain gained over the last period holds int f sigma dt / G; f itself is
    # recovered through the mean strain rate, which is what a user measures
    dg = (tr.gamma[1] - tr.gamma[0]) / HIST.period
    return dg, tr


def scipy_run(method, rtol):
    def rhs(t, y):
        s, sd = HIST.sigma(t), HIST.rate(t)
        return [MODEL.fdot(y[0], s, sd), y[0]]
    sol = solve_ivp(rhs, (0.0, T_END), [F0, 0.0], method=method, rtol=rtol, atol=[rtol * 1e-3, rtol * 1e-3],
                    t_eval=[T_END - HIST.period, T_END])
    return (sol.y[1, 1] - sol.y[1, 0]) / HIST.period


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer scipy tolerances (about a minute)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default=str(Path(__file__).parent / "out" / "bench_fluidity.md"))
    args = ap.parse_args(argv)

    ref = floquet(4096)
    ref2 = floquet(2048)
    rows = []  # (method, setting, seconds, rel error)
    for steps in (8, 16, 32, 64, 128, 256):
        sec, val = timed(lambda: floquet(steps), args.repeats)
        rows.append(("floquet (vane_dem)", f"{steps} steps/period", sec, abs(val / ref - 1)))
    # the scan integrates every period: compare its last-period mean strain rate with the reference's
    pm = PeriodMap(MODEL, HIST, 4096)
    ref_gd = pm.period_means(pm.after([N_PERIODS - 1], F0))[1][0]
    for steps in (16, 32, 64):
        sec, (val, _) = timed(lambda: magnus_scan(steps), max(1, args.repeats // 2))
        rows.append(("magnus-scan (vane_dem)", f"{steps} steps/period, mean strain rate", sec, abs(val / ref_gd - 1)))
    sd = HIST.rms_rate()
    sec, val = timed(lambda: theory.envelope_solution([T_END - HIST.period / 2], F0, MODEL.a, MODEL.sigma_D, 700.0, sd)[0],
                     args.repeats)
    rows.append(("envelope equation", "closed form", sec, abs(val / ref - 1)))
    sec, val = timed(lambda: theory.predict(MODEL.G, MODEL.sigma_D, 700.0, sd).f_star, args.repeats)
    rows.append(("closed form f*", "leading order", sec, abs(val / ref - 1)))
    tols = {"LSODA": [1e-6, 1e-8, 1e-10], "DOP853": [1e-6, 1e-8, 1e-10], "Radau": [1e-6, 1e-8]}
    if args.quick:
        tols = {"LSODA": [1e-6, 1e-8], "DOP853": [1e-8], "Radau": [1e-6]}
    for method, rts in tols.items():
        for rtol in rts:
            sec, val = timed(lambda: scipy_run(method, rtol), 1)
            rows.append((f"scipy {method}", f"rtol {rtol:g}", sec, abs(val / ref - 1)))
            print(f"  {method} rtol={rtol:g}: {sec:.2f} s, error {abs(val / ref - 1):.2e}", file=sys.stderr)

    # speed-up against LSODA at the same error: interpolate LSODA's cost (log-log) at 1e-6
    ls = sorted((r[3], r[2]) for r in rows if r[0] == "scipy LSODA" and r[3] > 0)
    target = 1e-6
    fl = [r for r in rows if r[0].startswith("floquet") and r[3] <= target]
    best_fl = min(fl, key=lambda r: r[2]) if fl else None
    lsoda_at = None
    if len(ls) >= 2:
        e, c = np.log10([x[0] for x in ls]), np.log10([x[1] for x in ls])
        order = np.argsort(e)
        lsoda_at = 10 ** np.interp(math.log10(target), e[order], c[order])
    sec_st, st = timed(lambda: steady.steady_state(MODEL, HIST, tol=1e-8), 21)
    exact = steady.steady_state(MODEL, HIST, tol=1e-13)

    lines = ["# Fluidity engine: work against precision", "",
             f"Simple model G = {MODEL.G:g} Pa, a = {MODEL.a:g}, sigma_D = {MODEL.sigma_D:g} Pa; sine sigma0 = 700 Pa, "
             f"delta = 10 Pa (epsilon = 0.01), 1 Hz; f0 = {F0:g} 1/s; {N_PERIODS} periods. "
             f"Error: relative, of the mean fluidity over the last period (magnus-scan: of the mean strain rate), "
             f"against the period map at 4096 steps/period (which differs from 2048 steps by {abs(ref2 / ref - 1):.1e}). "
             "Times: medians, same process.", "",
             "| method | setting | time (s) | relative error |", "|---|---|---:|---:|"]
    for m, s, sec, err in rows:
        lines.append(f"| {m} | {s} | {sec:.3g} | {err:.2e} |")
    lines.append("")
    if best_fl and lsoda_at:
        lines.append(f"At {target:g} relative error: floquet {best_fl[2] * 1e3:.3g} ms ({best_fl[1]}), "
                     f"LSODA about {lsoda_at:.3g} s (interpolated): **{lsoda_at / best_fl[2]:.0f}x** faster (target >= 50x).")
    lines.append(f"`steady_state(tol=1e-8)`: median {sec_st * 1e3:.2f} ms over 21 calls, relative error "
                 f"{abs(st.f_mean / exact.f_mean - 1):.1e} against tol=1e-13 (target: 1e-8 in <= 10 ms).")
    text = "\n".join(lines) + "\n"
    storage.write_text(args.out, text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
