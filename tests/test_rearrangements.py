"""Tests of vane_dem.measure.trajectory, .d2min, .rearrangements, .event_maps and .fluidity_correlation."""

from __future__ import annotations

import ctypes
import importlib.metadata
import math
import tracemalloc

import MDAnalysis as mda
import numpy as np
import pytest
from MDAnalysis.coordinates.memory import MemoryReader

from vane_dem.measure.d2min import d2min, neighbour_pairs
from vane_dem.measure.event_maps import plot_event_maps
from vane_dem.measure.fluidity_correlation import correlate_with_fluidity
from vane_dem.measure.rearrangements import Rearrangements, Shell
from vane_dem.measure.trajectory import (d2min_noise_bound, dump_command, index_dump, open_dump, position_resolution,
                                          positions_si)
from vane_dem.errors import InputError

D = 1e-3  # grain diameter and lattice spacing of the synthetic packings, m


# --------------------------------------------------------------------------
# helpers


def lattice(n=(8, 8, 6), a=D, jitter=0.05, seed=0, z0=0.0):
    """Jittered simple-cubic block centred on the axis x = y = 0, bottom at z0 (m)."""
    rng = np.random.default_rng(seed)
    idx = np.stack(np.meshgrid(*[np.arange(k) for k in n], indexing="ij"), -1).reshape(-1, 3).astype(float)
    x = a * (idx + jitter * rng.uniform(-1, 1, idx.shape))
    x[:, 0] -= a * (n[0] - 1) / 2
    x[:, 1] -= a * (n[1] - 1) / 2
    x[:, 2] += z0
    return x


def affine_map(gamma=0.07, theta=0.3, shift=(2e-4, -1e-4, 3e-4)):
    """Simple shear in x-z followed by a rotation about z and a translation."""
    shear = np.eye(3)
    shear[0, 2] = gamma
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    A = rot @ shear
    return lambda x: x @ A.T + np.asarray(shift)


def write_dump(path, frames, steps, box_lo, box_hi, fmt="%.10g", extra_header=""):
    """A LAMMPS custom dump (id type x y z) written by hand; ids written in reverse to test sorting."""
    with open(path, "w") as f:
        for x, step, lo, hi in zip(frames, steps, box_lo, box_hi):
            n = len(x)
            f.write(f"ITEM: TIMESTEP\n{step}\n{extra_header}ITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS ff ff ff\n")
            for a in range(3):
                f.write(f"{lo[a]:.16e} {hi[a]:.16e}\n")
            f.write("ITEM: ATOMS id type x y z\n")
            for k in reversed(range(n)):
                f.write(f"{k + 1} 1 {fmt % x[k, 0]} {fmt % x[k, 1]} {fmt % x[k, 2]}\n")


def memory_universe(frames, dt):
    u = mda.Universe.empty(len(frames[0]), trajectory=True)
    u.load_new(np.asarray(frames), format=MemoryReader, dt=dt)
    return u


def expected_single_displacement(x0, cutoff, moved, u):
    """Exact D2min when grain `moved` is displaced by u on top of an affine map.

    Derived independently of the implementation, grain by grain:
    for the moved grain, |u|^2 (n - s^T Y^-1 s) with s the sum of its
    neighbour vectors; for a neighbour k, |u|^2 (1 - d^T Y_k^-1 d) with d its
    vector to the moved grain; 0 elsewhere.
    """
    out = np.zeros(len(x0))
    u2 = float(u @ u)
    for k in range(len(x0)):
        dist = np.linalg.norm(x0 - x0[k], axis=1)
        nb = np.flatnonzero((dist < cutoff) & (dist > 0))
        vec = x0[nb] - x0[k]
        Y = vec.T @ vec
        if k == moved:
            s = vec.sum(axis=0)
            out[k] = u2 * (len(nb) - s @ np.linalg.solve(Y, s))
        elif moved in nb:
            d = x0[moved] - x0[k]
            out[k] = u2 * (1 - d @ np.linalg.solve(Y, d))
    return out


# --------------------------------------------------------------------------
# the dump command


def test_dump_command_has_the_layout_the_reader_needs():
    cmd = dump_command("grains", 500, "out/traj.dump", dump_id="t")
    dump, modify = cmd.splitlines()
    assert dump.split() == ["dump", "t", "grains", "custom", "500", "out/traj.dump", "id", "type", "x", "y", "z"]
    assert "sort id" in modify and "format float %.10g" in modify
    assert "units" not in modify and "time" not in modify
    for bad in (dict(every=0), dict(every=2.5), dict(path="a b.dump"), dict(path="t.*.dump"), dict(group="a b")):
        with pytest.raises(InputError):
            dump_command(**{"group": "grains", "every": 10, "path": "t.dump", **bad})


# --------------------------------------------------------------------------
# D2min


def test_pure_affine_motion_has_zero_d2min():
    x0 = lattice()
    x1 = affine_map()(x0)
    d2, n = d2min(x0, x1, 1.5 * D)
    ok = np.isfinite(d2)
    assert ok.mean() > 0.99 and n.min() >= 6
    assert np.nanmax(d2) < 1e-24 * D**2  # round-off only; a shear of 0.07 d per d gives 5e-3 d^2 if not removed


def test_single_displaced_grain_gives_the_exact_d2min():
    x0 = lattice(seed=3)
    moved = int(np.argmin(np.linalg.norm(x0 - x0.mean(0), axis=1)))
    u = np.array([0.11, -0.07, 0.05]) * D
    x1 = affine_map()(x0)
    x1[moved] += u
    d2, n = d2min(x0, x1, 1.5 * D)
    want = expected_single_displacement(x0, 1.5 * D, moved, u)
    assert n[moved] >= 14
    ok = np.isfinite(d2)
    assert ok.mean() > 0.99 and np.all(ok[want > 0])  # only a few corner grains lack neighbours
    np.testing.assert_allclose(d2[ok], want[ok], rtol=1e-9, atol=1e-24 * D**2)
    assert d2[moved] > 10 * u @ u  # the moved grain dominates ...
    assert np.count_nonzero(want > 0) == n[moved] + 1  # ... and only it and its neighbours see it

    d2n, _ = d2min(x0, x1, pairs=neighbour_pairs(x0, 1.5 * D), per_neighbour=True)
    np.testing.assert_allclose(d2n[ok], want[ok] / n[ok], rtol=1e-9, atol=1e-24 * D**2)


def test_degenerate_neighbourhoods_are_nan():
    sheet = lattice(n=(7, 7, 1), jitter=0.0)  # every neighbour in one plane
    d2, n = d2min(sheet, sheet * 1.01, 1.5 * D)
    assert np.all(np.isnan(d2)) and n.max() == 8
    pair = np.array([[0, 0, 0], [D, 0, 0.0]])
    d2, n = d2min(pair, pair, 1.5 * D)
    assert np.all(np.isnan(d2)) and list(n) == [1, 1]
    with pytest.raises(InputError):
        d2min(pair, pair[:1], 1.5 * D)


# --------------------------------------------------------------------------
# reading dumps: origin shift and float32


def test_reader_shift_and_float32_are_undone(tmp_path):
    x_true = lattice(n=(4, 4, 4), seed=5) + np.array([0.3712345678, -0.2, 1.5])
    lo = [np.array([0.36, -0.21, 1.49]), np.array([0.365, -0.205, 1.495])]  # shrink-wrapped: lower corner moves
    hi = [np.array([0.39, -0.18, 1.51]), np.array([0.385, -0.185, 1.505])]
    frames = [x_true, x_true + 1e-5]
    path = tmp_path / "synthetic.dump"
    write_dump(path, frames, [0, 100], lo, hi)

    index = index_dump(path)
    assert index.n_frames == 2 and index.n_atoms == 64 and list(index.steps) == [0, 100]
    np.testing.assert_array_equal(index.box_lo, np.array(lo))
    u = open_dump(path, timestep=2e-6)
    for f, ts in enumerate(u.trajectory):
        assert ts.positions.dtype == np.float32
        # MDAnalysis puts the box corner at the origin (the behaviour this module undoes)
        np.testing.assert_allclose(ts.positions, frames[f] - lo[f], atol=1e-6)
        assert ts.time == pytest.approx(index.steps[f] * 2e-6)
        x = positions_si(ts.positions, index.box_lo[f])
        err = np.abs(x - frames[f])
        res = position_resolution(index.box_lo[f], index.box_hi[f])
        assert np.all(err <= res)
        assert err.max() > 1e-9  # float32 really is there: %.10g alone would be 1e-10
    assert u.atoms.ids[0] == 1  # written in reverse, read sorted


def test_index_refuses_headers_mdanalysis_cannot_read(tmp_path):
    x = lattice(n=(2, 2, 2))
    bad = tmp_path / "units.dump"
    write_dump(bad, [x], [0], [x.min(0) - D], [x.max(0) + D], extra_header="ITEM: UNITS\nsi\n")
    with pytest.raises(InputError, match="9 header lines"):
        index_dump(bad)
    cut = tmp_path / "cut.dump"
    write_dump(cut, [x, x], [0, 10], [x.min(0) - D] * 2, [x.max(0) + D] * 2)
    cut.write_text("".join(cut.read_text().splitlines(keepends=True)[:-2]))
    with pytest.raises(InputError, match="cut short"):
        index_dump(cut)


def test_float32_does_not_limit_d2min_on_the_experimental_cell(tmp_path):
    """A 200 um packing in the far corner of an R = 5 cm, H = 10 cm cell, where float32 is coarsest."""
    d = 2e-4
    lo, hi = np.array([-0.05, -0.05, 0.0]), np.array([0.05, 0.05, 0.1])
    x0 = lattice(n=(6, 6, 6), a=d, seed=7) + np.array([0.048, 0.048, 0.098])
    moved = int(np.argmin(np.linalg.norm(x0 - x0.mean(0), axis=1)))
    u = np.array([0.01, 0.0, 0.0]) * d  # a small non-affine kick: D2min ~ 1e-3 d^2
    x1 = affine_map(gamma=1e-3, theta=1e-3, shift=(1e-6, 0, 0))(x0 - x0.mean(0)) + x0.mean(0)
    x1[moved] += u
    path = tmp_path / "cell.dump"
    write_dump(path, [x0, x1], [0, 1000], [lo, lo], [hi, hi])

    index = index_dump(path)
    uni = open_dump(path, timestep=1e-6)
    read = [positions_si(ts.positions, index.box_lo[ts.frame]) for ts in uni.trajectory]
    d2, n = d2min(read[0], read[1], 1.5 * d)
    exact = expected_single_displacement(x0, 1.5 * d, moved, u)
    delta = position_resolution(lo, hi).max()
    assert delta < 1e-8  # the documented 7.5e-9 m
    floor = d2min_noise_bound(delta, n)
    untouched = exact == 0
    assert np.all(d2[untouched] <= floor[untouched])
    assert np.nanmax(d2[untouched]) < 1e-6 * d**2
    assert d2[moved] == pytest.approx(exact[moved], rel=1e-2)
    assert exact[moved] > 1e3 * floor[moved]


# --------------------------------------------------------------------------
# events and their rate


def kicked_trajectory(n_frames=8, seed=1):
    """A lattice creeping affinely; at frame f, kicks[f] grains jump by 0.3 d and stay there."""
    x = lattice(n=(14, 14, 8), seed=seed)
    shell = Shell(r_in=1.5 * D, r_out=5.5 * D, z_lo=1.5 * D, z_hi=5.5 * D)
    rng = np.random.default_rng(seed)
    r = shell.radius(x)
    inside = np.flatnonzero(shell.contains(x) & (r > shell.r_in + 0.6 * D) & (r < shell.r_out - 0.6 * D)
                            & (x[:, 2] > shell.z_lo + 0.6 * D) & (x[:, 2] < shell.z_hi - 0.6 * D))
    outside = np.flatnonzero(~shell.contains(x) & (r > shell.r_out + 1.2 * D) & (x[:, 2] > D) & (x[:, 2] < 6 * D))
    # kicked grains are not neighbours of one another, so each kick stands alone
    chosen = []
    for k in rng.permutation(inside):
        if all(np.linalg.norm(x[k] - x[c]) > 1.6 * D for c in chosen):
            chosen.append(k)
    kicks = [0, 3, 0, 5, 1, 0, 2, 4][:n_frames]
    assert len(chosen) >= sum(kicks)
    frames, pos, start = [], x.copy(), 0
    for f in range(n_frames):
        pos = affine_map(gamma=2e-3, theta=1e-3, shift=(0, 0, 0))(pos)
        for k in chosen[start:start + kicks[f]]:
            pos[k] += 0.3 * D * np.array([1.0, 0.0, 0.0])
        start += kicks[f]
        if f == 2:  # a kick outside the shell must not count
            pos[outside[0]] += 0.3 * D
        frames.append(pos.copy())
    return frames, np.array(kicks, dtype=float), shell


def test_event_rate_is_counted_per_window_and_volume():
    frames, kicks, shell = kicked_trajectory()
    dt = 0.02
    u = memory_universe(frames, dt)
    # per-neighbour D2min: a kicked grain ~ (0.3 d)^2 = 0.09 d^2, its neighbours ~ 0.09 d^2 / 17
    run = Rearrangements(u.atoms, diameter=D, shell=shell, lag=1, threshold=0.03, per_neighbour=True).run()
    res = run.results
    assert np.isnan(res.rate[0]) and np.isnan(res.n_events[0])
    np.testing.assert_array_equal(res.n_events[1:], kicks[1:])
    assert shell.volume == pytest.approx(math.pi * (5.5**2 - 1.5**2) * 4.0 * D**3)
    np.testing.assert_allclose(res.rate[1:], kicks[1:] / (shell.volume * dt), rtol=1e-12)
    np.testing.assert_allclose(res.times, dt * np.arange(len(frames)))
    assert res.window == pytest.approx(dt)
    # the maps hold the same events: rate density x bin volume x tau sums to the count
    r_vol = math.pi * np.diff(res.r_edges**2) * (shell.z_hi - shell.z_lo)
    np.testing.assert_allclose((res.map_rt[1:] * r_vol * dt).sum(axis=1), kicks[1:], rtol=1e-9)
    z_vol = math.pi * (shell.r_out**2 - shell.r_in**2) * np.diff(res.z_edges)
    np.testing.assert_allclose((res.map_zt[1:] * z_vol * dt).sum(axis=1), kicks[1:], rtol=1e-9)
    assert np.all(res.n_grains[1:] > 50)

    # a window of two frames counts each kick twice as long, over twice the time
    run2 = Rearrangements(u.atoms, diameter=D, shell=shell, lag_time=2 * dt, threshold=0.03, per_neighbour=True).run()
    assert run2.lag == 2
    want2 = kicks[1:] + kicks[:-1]
    np.testing.assert_array_equal(run2.results.n_events[2:], want2[1:])
    np.testing.assert_allclose(run2.results.rate[2:], want2[1:] / (shell.volume * 2 * dt), rtol=1e-12)
    summary = run2.summary()
    assert summary["lag_frames"] == 2 and summary["events_total"] == want2[1:].sum()


def test_lag_must_fit_the_frames():
    frames, _, shell = kicked_trajectory(n_frames=4)
    u = memory_universe(frames, 0.02)
    with pytest.raises(InputError):
        Rearrangements(u.atoms, diameter=D, shell=shell, lag_time=0.03).run()
    with pytest.raises(InputError):
        Rearrangements(u.atoms, diameter=D, shell=shell, lag=3).run(step=2)
    with pytest.raises(InputError):
        Rearrangements(u.atoms, diameter=D, shell=shell)
    with pytest.raises(InputError):
        Shell(r_in=2 * D, r_out=D, z_lo=0, z_hi=D)


def test_memory_is_bounded_by_the_lag():
    x = lattice(n=(10, 10, 10))
    step = affine_map(gamma=1e-3, theta=0.0, shift=(0, 0, 0))
    frames = [x]
    for _ in range(59):
        frames.append(step(frames[-1]))
    shell = Shell(r_in=D, r_out=4 * D, z_lo=D, z_hi=8 * D)
    short, long_ = memory_universe(frames[:15], 0.1), memory_universe(frames, 0.1)

    def peak(u, **kw):
        tracemalloc.start()
        a = Rearrangements(u.atoms, diameter=D, shell=shell, lag=3).run(**kw)
        p = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        return a, p

    a_short, p_short = peak(short)
    a_long, p_long = peak(long_)
    assert a_long.results.max_buffered == 4  # lag + 1
    assert a_short.results.max_buffered == 4
    # 45 more frames would add 45 x 24 kB if they were kept; allow the noise of a few
    assert p_long - p_short < 10 * x.nbytes
    a_step, _ = peak(long_, step=3)
    assert a_step.results.max_buffered == 2 and a_step.results.window == pytest.approx(0.3)


# --------------------------------------------------------------------------
# correlation with the fluidity


def ar1(n, rho, sigma, rng):
    e = np.empty(n)
    e[0] = rng.normal(0, sigma / math.sqrt(1 - rho**2))
    for i in range(1, n):
        e[i] = rho * e[i - 1] + rng.normal(0, sigma)
    return e


def test_correlation_recovers_k_with_honest_errors():
    rng = np.random.default_rng(11)
    k_true = 3e-9  # m^3
    t = np.linspace(0, 20, 200)
    rate = 1e9 * (2 + np.sin(0.7 * t) + 0.3 * rng.random(t.size))  # events m^-3 s^-1
    hits, hits_iid, trials = 0, 0, 300
    for _ in range(trials):
        f = k_true * rate + ar1(t.size, 0.8, 0.3, rng)  # s^-1
        c = correlate_with_fluidity(t, rate, t, f)
        hits += abs(c.k - k_true) < c.k_stderr
        hits_iid += abs(c.k - k_true) < c.k_stderr_iid
    assert 0.58 < hits / trials < 0.78  # about 68 %
    assert hits_iid / trials < 0.5  # ignoring the autocorrelation would overstate the precision
    assert c.pearson_r > 0.8 and c.n == t.size and c.n_effective < 0.2 * c.n
    assert c.k == pytest.approx(k_true, rel=0.1)

    unrelated = correlate_with_fluidity(t, rate, t, 5 + rng.normal(0, 1, t.size))
    assert abs(unrelated.pearson_r) < 0.25


def test_correlation_averages_the_fluidity_over_the_window():
    t_f = np.linspace(0, 10, 10001)
    f = np.where(t_f < 5, 1.0, 3.0)  # s^-1
    t_rate = np.array([4.0, 5.5, 6.0, 8.0, np.nan])
    tau = 1.0
    f_window = np.array([1.0, 2.0, 3.0, 3.0])  # mean of f over (t - 1, t]
    rate = np.append(f_window / 2e-9, 1.0)
    c = correlate_with_fluidity(t_rate, rate, t_f, f, window=tau)
    assert c.n == 4 and c.k == pytest.approx(2e-9, rel=1e-3) and c.pearson_r == pytest.approx(1.0, abs=1e-6)
    plain = correlate_with_fluidity(t_rate, rate, t_f, f)  # point values: f(5.5) = 3, not 2
    assert plain.pearson_r < 0.999
    with pytest.raises(InputError):
        correlate_with_fluidity(t_rate[:2], rate[:2], t_f, f)


# --------------------------------------------------------------------------
# a real LAMMPS run, end to end


def _lammps():
    lammps = pytest.importorskip("lammps")
    for f in importlib.metadata.files("mpich") or []:
        if str(f).endswith("libmpi.so.12"):
            ctypes.CDLL(str(f.locate()), mode=ctypes.RTLD_GLOBAL)
            break
    return lammps.lammps(cmdargs=["-log", "none", "-screen", "none"])


@pytest.mark.lammps
def test_real_lammps_dump_end_to_end(tmp_path):
    d, dt, every = 2e-3, 1e-5, 500
    path = tmp_path / "grains.dump"
    lmp = _lammps()
    lmp.commands_string(f"""
        units si
        atom_style sphere
        boundary f f f
        region box block -0.01 0.01 -0.01 0.01 0.002 0.032 units box
        create_box 1 box
        region fill block -0.009 0.009 -0.009 0.009 0.003 0.031 units box
        create_atoms 1 random 300 4242 fill overlap {1.05 * d} units box
        set group all diameter {d}
        set group all density 2500
        group grains type 1
        pair_style gran/hooke/history 2000 NULL 50 NULL 0.5 1
        pair_coeff * *
        neighbor {0.2 * d} bin
        comm_modify vel yes
        fix g all gravity 9.81 vector 0 0 -1
        fix floor all wall/gran hooke/history 2000 NULL 50 NULL 0.5 1 zplane 0.002 NULL
        fix sx all wall/gran hooke/history 2000 NULL 50 NULL 0.5 1 xplane -0.01 0.01
        fix sy all wall/gran hooke/history 2000 NULL 50 NULL 0.5 1 yplane -0.01 0.01
        fix move all nve/sphere
        timestep {dt}
        {dump_command("grains", every, path)}
        run 4000
    """)
    assert lmp.get_natoms() == 300
    x_end = np.ctypeslib.as_array(lmp.gather_atoms("x", 1, 3)).reshape(-1, 3).copy()
    lmp.close()

    index = index_dump(path)
    assert index.n_frames == 9 and index.n_atoms == 300
    np.testing.assert_allclose(index.box_lo[0], [-0.01, -0.01, 0.002])
    shell = Shell(r_in=0.0, r_out=0.01, z_lo=0.002, z_hi=0.032)
    ana = Rearrangements.from_dump(path, timestep=dt, diameter=d, shell=shell, lag=2, threshold=0.05,
                                   cutoff=2.0, min_neighbours=4, r_bins=5, z_bins=6).run()
    res = ana.results

    # the reader shifted by the box corner; positions_si puts the grains back where LAMMPS had them
    u = ana.atomgroup.universe
    u.trajectory[-1]
    assert u.atoms.positions.min() >= 0.0  # MDAnalysis: corner at the origin
    back = positions_si(u.atoms.positions, index.box_lo[-1])
    assert np.abs(back - x_end).max() <= position_resolution(index.box_lo[-1], index.box_hi[-1]).max() + 1e-10 * 0.032
    assert back[:, 0].min() < 0 and back[:, 2].min() > 0.002

    np.testing.assert_allclose(res.times, dt * every * np.arange(9))
    assert res.window == pytest.approx(2 * every * dt)
    assert np.all(np.isnan(res.rate[:2])) and np.all(np.isfinite(res.rate[2:]))
    assert np.all(res.n_events[2:] <= res.n_grains[2:]) and np.all(res.n_grains[2:] > 100)
    np.testing.assert_allclose(res.rate[2:], res.n_events[2:] / (shell.volume * res.window))
    # grains settling under gravity from a random gas do rearrange
    assert np.nansum(res.n_events) > 0 and np.nanmax(res.d2min_mean) > 0

    fig = plot_event_maps(res, tmp_path / "maps.png", title="settling")
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from vane_dem.storage import to_json
    assert '"window_s"' in to_json(ana.summary())


def test_tail_threshold_is_the_reference_quantile_and_never_below_the_floor():
    from vane_dem.measure.d2min import tail_threshold

    rng = np.random.default_rng(3)
    # a hold: most grains still to the rounding, rattlers spread over decades
    ref = np.concatenate([np.full(17000, 1e-30), np.exp(rng.uniform(np.log(1e-15), np.log(1e-5), size=3000))])
    out = tail_threshold(np.concatenate([ref, [np.nan]]), p=1e-3, floor=1e-12)
    assert out["basis"] == "quantile" and out["n"] == 20000
    assert np.mean(ref > out["threshold"]) == pytest.approx(1e-3, abs=2e-4)  # the reference exceeds it 1 in 1000
    assert out["below_floor"] == pytest.approx(np.mean(ref <= 1e-12))
    # a run whose every grain moves far more than the hold's typical one but within the hold's tail: no event
    assert out["median"] < 1e-12 and np.count_nonzero(np.full(20000, 1e-8) > out["threshold"]) == 0
    # a reference at rest to the resolution: the floor is the threshold
    still = tail_threshold(np.full(10000, 1e-30), floor=1e-12)
    assert still["basis"] == "floor" and still["threshold"] == 1e-12


def test_tail_threshold_refuses_a_quantile_it_cannot_estimate():
    from vane_dem.measure.d2min import tail_threshold
    from vane_dem.errors import InputError

    with pytest.raises(InputError, match="at least 5000"):
        tail_threshold(np.ones(4999), p=1e-3)
    with pytest.raises(InputError, match="strictly between 0 and 1"):
        tail_threshold(np.ones(100), p=0.0)


def test_float64_reader_keeps_the_dump_digits_that_float32_loses(tmp_path):
    from vane_dem.measure.trajectory import read_positions64, text_resolution

    rng = np.random.default_rng(5)
    n = 30
    x0 = rng.uniform(-9e-4, 9e-4, size=(n, 3))
    shift = 3e-12  # m: far below float32's 1e-10 m on a 1 mm cell, far above the text's 5e-13 m
    frames = [x0, x0 + shift]
    path = tmp_path / "small.dump"
    with path.open("w") as f:
        for k, x in enumerate(frames):
            f.write(f"ITEM: TIMESTEP\n{k * 10}\nITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS ff ff ff\n"
                    "-9.0e-04 9.0e-04\n-9.0e-04 9.0e-04\n0.0 2.0e-03\nITEM: ATOMS id type x y z\n")
            for i in rng.permutation(n):  # any order: the reader sorts by id
                f.write(f"{i + 1} 1 {x[i, 0]:.10g} {x[i, 1]:.10g} {x[i, 2]:.10g}\n")
    index = index_dump(path)
    ids, pos = read_positions64(index)
    np.testing.assert_array_equal(ids, np.arange(1, n + 1))
    res = text_resolution(index.box_lo, index.box_hi)
    assert res == pytest.approx(1e-12)
    np.testing.assert_allclose(pos[0], x0, rtol=0, atol=res)
    np.testing.assert_allclose(pos[1] - pos[0], shift, rtol=0, atol=2 * res)  # the 3e-12 m step is seen
    # through MDAnalysis (float32) the same step is lost in the rounding
    u = open_dump(path, timestep=1.0)
    a, b = (positions_si(ts.positions, index.box_lo[ts.frame]).copy() for ts in u.trajectory)
    assert np.max(np.abs((b - a) - shift)) > 10 * shift


def _letter_cell_dump(tmp_path, frames, name="letter.dump"):
    """A dump of grains on the letter cell's scale (1 mm across, 200 um grains): float32's 1e-10 m is too coarse."""
    lo, hi = np.array([-1e-3, -1e-3, 0.0]), np.array([1e-3, 1e-3, 2.8e-3])
    path = tmp_path / name
    write_dump(path, frames, [1000 * k for k in range(len(frames))], [lo] * len(frames), [hi] * len(frames))
    return path, Shell(r_in=0.0, r_out=1e-3, z_lo=0.0, z_hi=2.8e-3)


def test_the_analysis_of_a_dump_reads_its_text_in_float64(tmp_path):
    from vane_dem.measure.trajectory import text_resolution

    d = 2e-4
    x0 = lattice(n=(6, 6, 6), a=d, seed=11, z0=4e-4)
    moved = int(np.argmin(np.linalg.norm(x0 - x0.mean(0), axis=1)))
    u = np.array([5e-11, 0.0, 0.0])  # m: below float32's rounding at 1 mm, 40x the text's
    x1 = x0.copy()
    x1[moved] += u
    path, shell = _letter_cell_dump(tmp_path, [x0, x1])
    ana = Rearrangements.from_dump(path, timestep=1e-6, diameter=d, shell=shell, lag=1, threshold=1e-12,
                                   keep_values=True).run()
    got = ana.results.last_d2min  # per grain, the one window
    ok = np.isfinite(got)  # corner grains lack the neighbours for a fit
    np.testing.assert_array_equal(ana.results.d2min_values[1], got[ok])
    assert ana.results.d2min_values[0].size == 0 and ok.sum() > 200
    exact = expected_single_displacement(x0, 1.5 * d, moved, u)
    assert got[moved] == pytest.approx(exact[moved], rel=1e-3)
    floor = ana.results.noise_floor_m2
    assert floor == pytest.approx(d2min_noise_bound(text_resolution(ana.dump_index.box_lo, ana.dump_index.box_hi), 18))
    quiet = ok & (exact == 0)
    assert np.all(got[quiet] <= floor) and exact[moved] > 50 * floor
    # MDAnalysis's float32 positions of the same file (shifted by the box corner, 1 mm: ulp 1.2e-10 m) round the
    # 5e-11 m kick to 0 or one ulp: its D2min is then 0 or ~5x the true one
    index = index_dump(path)
    read = [positions_si(ts.positions, index.box_lo[ts.frame]) for ts in open_dump(path, timestep=1e-6).trajectory]
    d2_32, _ = d2min(read[0], read[1], 1.5 * d)
    assert abs(d2_32[moved] - exact[moved]) > 0.5 * exact[moved]


def test_reference_threshold_is_the_tail_of_the_reference_after_its_transient(tmp_path):
    from vane_dem.measure.rearrangements import reference_threshold

    d = 2e-4
    x0 = lattice(n=(6, 6, 6), a=d, seed=12, z0=4e-4)
    rng = np.random.default_rng(4)
    # a "load" that rearranges (frames 0-3), then a quiet hold of non-affine noise 3e-11 m
    frames = [x0 + rng.normal(scale=1e-6 if k < 3 else 3e-11, size=x0.shape) for k in range(10)]
    path, shell = _letter_cell_dump(tmp_path, frames)
    ana = Rearrangements.from_dump(path, timestep=1e-6, diameter=d, shell=shell, lag=1, keep_values=True).run()
    t_from = 3 * 1000 * 1e-6  # the windows starting at frame 3 or later
    thr = reference_threshold(ana.results, diameter=d, t_from=t_from, p=0.05)
    pooled = np.concatenate(ana.results.d2min_values[4:])
    assert thr["n_windows"] == 6 and thr["n"] == pooled.size > 6 * 200
    assert thr["threshold_m2"] == pytest.approx(thr["threshold"] * d**2)
    assert np.mean(pooled > thr["threshold_m2"]) == pytest.approx(0.05, abs=1 / pooled.size)
    assert thr["basis"] == "quantile" and 0 < thr["floor_d2"] < thr["median"] < thr["threshold"]
    # the load's windows, left out, sit far above: with them pooled the tail would be theirs
    assert np.min(ana.results.d2min_values[1]) > thr["threshold_m2"]
    with pytest.raises(InputError, match="keep_values"):
        reference_threshold(Rearrangements.from_dump(path, timestep=1e-6, diameter=d, shell=shell, lag=1).run().results,
                            diameter=d)
