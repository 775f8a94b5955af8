"""Known answers of the tangential laws, in real LAMMPS: one contact, a held tangential displacement, a cycling load.

Two grains of the tiny scene (``lammps_inputs/two_grains.in``, stage
:data:`vane_dem.dem.templates.TWO_GRAINS`) with the package's own ``pair_coeff``
(:func:`vane_dem.dem.contact_variables`: hertz/material, the scene's
``coeff_restitution`` damping, the law under test): a tangential displacement
``s`` is imposed once at the overlap ``dn0`` and then held, and the overlap
cycles as ``dn0 (1 + eps sin wt)``.  The tangential force is read where each
cycle starts (overlap back at ``dn0``).  Hertz's contact radius is
``a = sqrt(R* dn)``, so over a cycle ``a_min / a_max = sqrt((1 - eps) / (1 + eps))``.

The rules (LAMMPS manual, ``granular_tangential_models``; source
``src/GRANULAR/gran_sub_mod_tangential.cpp``): ``mindlin`` F = -k_t a xi with
the displacement xi as history; ``mindlin/force`` keeps the force itself as
history; the ``_rescale`` forms multiply the history by ``a / a_prev``
whenever ``a`` falls.  Per cycle, at the same phase:

* ``mindlin``, ``mindlin/force``, ``linear_history``: the force comes back (loss 0);
* ``mindlin_rescale/force``: loses ``1 - a_min / a_max``;
* ``mindlin_rescale``: also loses ``1 - a_min / a_max`` per cycle, not the
  ``1 - (a_min / a_max)^2`` that "rescales twice" suggests: the square holds
  on the unloading branch only (xi shrinks as ``a`` and F = k_t a xi as ``a^2``);
  on reloading xi is kept and F grows with ``a`` again, which gives one factor
  back.  Measured: 0.00995 / 0.0955 per cycle at eps 0.01 / 0.1, the /force
  form's to 2e-15 and ``1 - a_min / a_max`` to 1e-9 (relative).  The doubled
  rescaling is checked where it shows, F at the overlap's minimum over F at
  its maximum:
  ``(a_min / a_max)^2`` for ``mindlin_rescale``, ``a_min / a_max`` for
  ``mindlin_rescale/force`` and ``mindlin``, 1 for ``mindlin/force`` and
  ``linear_history``.

Damping is the package's: the relative tangential velocity is zero once the
displacement is held, so the tangential damping force is zero where forces are
read; the normal damping (the overlap's rate) only moves the Coulomb limit,
which stays far (|F_t| < 0.36 mu F_n at every step).
"""

import math

import numpy as np
import pytest

from vane_dem import dem, scene
from vane_dem.dem import profile, templates

pytestmark = pytest.mark.lammps

LAWS = ["mindlin", "mindlin/force", "mindlin_rescale", "mindlin_rescale/force", "linear_history"]
EPS = [0.01, 0.1]
NRAMP = 100     # steps of the tangential displacement, then as many held still
NCYCLE = 1000   # steps per load cycle (a multiple of 4: the extremes fall on steps)
CYCLES = 3
#: |F_t| / (mu F_n) at the reference overlap (mindlin's stiffness): well below sliding
LOAD = 0.3


def _k_mindlin(g) -> float:
    """LAMMPS's mindlin k_t with NULL for two grains of one material: 8 G*, G* = E / (4 (2 - nu) (1 + nu))."""
    return 8 * g.youngs_modulus / (4 * (2 - g.poisson_ratio) * (1 + g.poisson_ratio))


def _cycle(law: str, eps: float):
    """Run the two grains: records (step, dn, F_n, F_t), one row a step; dn0; the law's k_t a0 s; mu."""
    sc = scene.load_scene("tiny", {"grains.tangential": law})
    g = sc.grains
    cv = dem.contact_variables(sc, sc.cell.H)
    assert cv["pairstyle"] == "granular" and f"tangential {law} " in cv["paircoeff"]
    h = scene.hertz_linearisation(sc)
    dn0 = h.overlap  # the vane-depth load's overlap, where linear_history's k_t is Mindlin's
    a0 = math.sqrt(h.r_star * dn0)
    # mindlin: F_t / F_n = 8 G* a s / (4/3 E* a dn0) = 3 (1 - nu) / (2 - nu) s / dn0
    s = LOAD * g.friction * dn0 * (2 - g.poisson_ratio) / (3 * (1 - g.poisson_ratio))
    ft0 = (h.k_tangential if law == "linear_history" else _k_mindlin(g) * a0) * s
    values = {"paircoeff": cv["paircoeff"], "d": float(g.diameter), "rho": float(g.density), "dt": cv["dt"],
              "dn0": dn0, "s": s, "eps": eps, "nramp": NRAMP, "ncycle": NCYCLE}
    nsteps = 2 * NRAMP + CYCLES * NCYCLE
    with profile.Lammps(sc) as lmp:
        templates.TWO_GRAINS.run(lmp, values)
        lmp.run(nsteps)
        from lammps import LMP_STYLE_GLOBAL, LMP_TYPE_ARRAY

        rec = np.array([[lmp.lmp.extract_fix("rec", LMP_STYLE_GLOBAL, LMP_TYPE_ARRAY, i, j) for j in range(4)]
                        for i in range(nsteps + 1)])
    assert np.array_equal(rec[:, 0], np.arange(nsteps + 1))  # one row a step, from step 0
    return rec, dn0, ft0, float(g.friction)


def _at(rec, steps):
    return rec[np.asarray(steps, dtype=int)]


def _check_fraction(measured, expected, what):
    """1 % of the expected loss where it is nonzero; 1e-3 (of the force) where it is zero."""
    loss, want = 1 - np.asarray(measured), 1 - expected
    if want == 0:
        assert np.all(np.abs(loss) <= 1e-3), f"{what}: loss {loss}, expected 0"
    else:
        assert np.all(np.abs(loss - want) <= 0.01 * want), f"{what}: loss {loss}, expected {want}"


#: F_t after a cycle over F_t before it, as a function of r = a_min / a_max
PER_CYCLE = {
    "mindlin": lambda r: 1.0,
    "mindlin/force": lambda r: 1.0,
    # differs from the "rescales twice" expectation, (1 - r^2): see the module docstring
    "mindlin_rescale": lambda r: r,
    "mindlin_rescale/force": lambda r: r,
    "linear_history": lambda r: 1.0,
}
#: F_t at the overlap's minimum over F_t at its maximum (the unloading branch), as a function of r
UNLOADING = {
    "mindlin": lambda r: r,             # the history is kept, F follows a
    "mindlin/force": lambda r: 1.0,     # the force is the history
    "mindlin_rescale": lambda r: r**2,  # xi rescaled as a and F = k_t a xi: twice
    "mindlin_rescale/force": lambda r: r,
    "linear_history": lambda r: 1.0,
}


@pytest.mark.parametrize("eps", EPS)
@pytest.mark.parametrize("law", LAWS)
def test_tangential_force_over_normal_load_cycles(law, eps):
    rec, dn0, ft0, mu = _cycle(law, eps)
    r = math.sqrt((1 - eps) / (1 + eps))
    starts = 2 * NRAMP + NCYCLE * np.arange(CYCLES + 1)
    # the geometry: the reads are at dn0, the extremes at dn0 (1 +- eps), the displacement was s exactly
    assert _at(rec, starts)[:, 1] == pytest.approx(dn0, rel=1e-8)
    assert rec[2 * NRAMP:, 1].min() == pytest.approx(dn0 * (1 - eps), rel=1e-8)
    assert rec[2 * NRAMP:, 1].max() == pytest.approx(dn0 * (1 + eps), rel=1e-8)
    ft = -_at(rec, starts)[:, 3]
    assert ft[0] == pytest.approx(ft0, rel=1e-6)
    # below sliding at every step (the Coulomb cap would put the ratio at 1)
    assert np.all(rec[:, 2] > 0)
    assert np.max(np.abs(rec[:, 3]) / (mu * rec[:, 2])) < 0.5
    # per cycle, at the cycle's start
    _check_fraction(ft[1:] / ft[:-1], PER_CYCLE[law](r), f"{law}, eps {eps}, per cycle")
    # within each cycle, from the maximum overlap (a quarter in) to the minimum (three quarters)
    peak, trough = -_at(rec, starts[:-1] + NCYCLE // 4)[:, 3], -_at(rec, starts[:-1] + 3 * NCYCLE // 4)[:, 3]
    _check_fraction(trough / peak, UNLOADING[law](r), f"{law}, eps {eps}, unloading")
