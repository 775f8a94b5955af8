"""The contact model of a scene as the LAMMPS variables ``common.in`` and ``contact.in`` read.

Two formulations (``grains.pair_style``):

* ``granular``: ``hertz/material E e nu`` normally, ``coeff_restitution``
  damping, and ``grains.tangential``: ``mindlin``, ``mindlin/force``,
  ``mindlin_rescale`` or ``mindlin_rescale/force`` (k_t from the normal
  model) or ``linear_history`` with Mindlin's no-slip stiffness at the
  vane-depth load, :attr:`vane_dem.scene.HertzLinearisation.k_tangential`
  (``linear_history`` takes a number where the mindlin family takes ``NULL``);
* ``gran/hertz/history``: coefficients from
  :func:`vane_dem.scene.hertz_history_coeffs`; its one tangential model is
  Mindlin's no-slip spring (a scene naming another ``grains.tangential`` or
  ``run_contact.tangential`` is refused when it is loaded).

The wall (``fix wall/gran/region``) uses the same model as grain pairs.  A
run uses ``[run_contact]``'s tangential model, friction and restitution where
they are set (``run=True``); the preparation always uses ``[grains]``'.
"""

from __future__ import annotations

import numpy as np

from ..scene import Scene, hertz_history_coeffs, hertz_linearisation, timestep


def contact_variables(sc: Scene, box_height: float, *, run: bool = False) -> dict[str, str | float | int]:
    """The LAMMPS variables of the contact model, walls, gravity, integration and threads (SI).

    Parameters
    ----------
    sc : Scene
    box_height : float
        Height of the cylinder region of the wall, m (the box height).
    run : bool
        The contact law, time step and skin of a run (``[run_contact]``,
        ``numerics.run_dt_fraction`` and ``numerics.run_skin`` where set)
        rather than the preparation's (``[grains]``,
        ``numerics.dt_fraction``, ``numerics.skin``).

    Returns
    -------
    dict
        ``pairstyle``, ``paircoeff``, ``wallmodel`` (LAMMPS argument strings),
        ``omp`` (OpenMP threads, 0: none), ``R`` (m), ``Hbox`` (m), ``g``
        (m/s^2), ``dt`` (s), ``skin`` (m), ``neigh_one``, ``neigh_page``, in
        the order they are set.
    """
    g, rc = sc.grains, sc.run_contact
    tangential, friction, restitution = g.tangential, float(g.friction), float(g.restitution)
    if run:
        tangential = rc.tangential or tangential
        friction = run_friction(sc)
        restitution = float(g.restitution if rc.restitution is None else rc.restitution)
    if g.pair_style == "granular":
        if tangential == "linear_history":
            tang = f"linear_history {hertz_linearisation(sc).k_tangential!r}"
        else:  # the mindlin family takes k_t from the normal model
            tang = f"{tangential} NULL"
        model = (f"hertz/material {float(g.youngs_modulus)!r} {restitution!r} {float(g.poisson_ratio)!r} "
                 f"tangential {tang} 1.0 {friction!r} damping coeff_restitution")
        pair, coeff, wall = "granular", f"* * {model}", f"granular {model}"
    else:
        c = hertz_history_coeffs(sc, restitution)
        args = f"{c['kn']!r} {c['kt']!r} {c['gamma_n']!r} {c['gamma_t']!r} {friction!r} 1"
        pair, coeff, wall = f"gran/hertz/history {args}", "* *", f"hertz/history {args}"
    return {
        "pairstyle": pair,
        "paircoeff": coeff,
        "wallmodel": wall,
        "omp": int(sc.numerics.omp_threads),
        "R": float(sc.cell.R),
        "Hbox": float(box_height),
        "g": float(sc.gravity.g),
        "dt": float(timestep(sc, run=run)),
        "skin": float(sc.numerics.run_skin if run and sc.numerics.run_skin is not None else sc.numerics.skin),
        "neigh_one": int(sc.numerics.neigh_one),
        # a neighbour page must hold at least ten grains' worth of the most neighbours
        "neigh_page": max(100_000, 10 * int(sc.numerics.neigh_one)),
    }


def run_friction(sc: Scene) -> float:
    """The friction coefficient of a run's contacts: ``[run_contact] friction`` where set, else ``grains.friction``."""
    rc = sc.run_contact
    return float(sc.grains.friction if rc.friction is None else rc.friction)


#: the pair contacts' normal and tangential force magnitudes (N), one row per contact (the ``sliding`` compute)
SLIDING_COMPUTE = "compute slide all pair/local force p4 cutoff radius"


def sliding_fraction(forces: np.ndarray, friction: float, rtol: float = 1e-6) -> float:
    """Fraction of loaded pair contacts at the Coulomb limit, |F_t| >= mu |F_n|.

    Parameters
    ----------
    forces : ndarray, shape (n, 2)
        Per contact, the normal force magnitude and the tangential force
        magnitude, N (:data:`SLIDING_COMPUTE`: ``force`` and the pair
        style's 4th extra quantity, |F_t|, for ``granular`` and
        ``gran/hertz/history`` alike).  Both styles cap |F_t| at mu times the
        normal force LAMMPS reports, damping included, so a sliding contact
        sits on the limit to rounding.
    friction : float
        mu.
    rtol : float
        Relative tolerance of "on the limit".

    Returns
    -------
    float
        Sliding contacts over contacts with a positive normal force; 0 without one (nothing slides).
    """
    f = np.asarray(forces, dtype=float).reshape(-1, 2)
    loaded = f[:, 0] > 0
    if not loaded.any():
        return 0.0
    return float(np.mean(f[loaded, 1] >= (1 - rtol) * friction * f[loaded, 0]))
