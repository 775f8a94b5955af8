"""Whole trajectories of the fluidity model under the letter's protocol, in bounded memory.

:func:`simulate` integrates ramp -> hold -> modulation for any duration and
yields the trajectory chunk by chunk, so that 1e5 modulation periods never
hold more than one chunk of integration nodes in memory and a writer can put
each chunk on disk as it comes.

Units: t in s, stresses in Pa, f in 1/s, strain dimensionless.
"""

from __future__ import annotations

import math
from typing import Iterator

import numpy as np

from ..errors import InputError
from .general import integrate_general
from .models import as_simple
from .riccati import Trajectory, integrate_simple

CHUNK_NODES = 200_000  # integration nodes per chunk: ~50 MB of temporaries


def simulate(
    model,
    history,
    t_end: float,
    f0: float,
    *,
    samples: int = 2000,
    steps_per_period: int = 64,
    t_eval=None,
) -> Iterator[Trajectory]:
    """Integrate ``model`` under ``history`` from t = 0 to ``t_end`` (s), yielding chunks.

    Parameters
    ----------
    model : SimpleModel or GeneralModel
    history : StressHistory
    t_end : float
        Final time, s.
    f0 : float
        Fluidity at t = 0, 1/s.
    samples : int
        Number of output samples, uniform in time (ignored with ``t_eval``).
    steps_per_period : int
        Integration steps per modulation period (the step limit is the
        shortest period of the history's pieces divided by this).
    t_eval : array, optional
        Output times in [0, t_end].

    Yields
    ------
    Trajectory
        Consecutive, non-overlapping pieces; the first starts at t = 0.
    """
    if not (math.isfinite(t_end) and t_end > 0):
        raise InputError("t_end", t_end, "must be finite and > 0")
    t_out = np.linspace(0.0, t_end, int(samples)) if t_eval is None else np.asarray(t_eval, dtype=float)
    period = _shortest_period(history)
    max_step = None if period is None else period / steps_per_period
    simple = as_simple(model)
    # output points are split so that each chunk holds about CHUNK_NODES integration nodes
    nodes_per_time = 0.0 if max_step is None else 1.0 / max_step
    span = t_end if nodes_per_time == 0 else CHUNK_NODES / nodes_per_time
    f, gamma, t_prev = f0, 0.0, 0.0
    first = True
    while t_out.size:
        take = t_out[t_out <= t_prev + span]
        if take.size == 0:
            take = t_out[:1]
        t_out = t_out[take.size :]
        te = take if first else take[take > t_prev]
        if te.size == 0:
            continue
        if simple is not None:
            tr = integrate_simple(simple, history, te, f, gamma0=gamma, max_step=max_step, t_start=t_prev)
        else:
            tr = integrate_general(model, history, te, f, gamma0=gamma, max_step=max_step or math.inf, t_start=t_prev)
        yield tr
        if tr.blowup_time is not None or tr.t.size < te.size:
            return
        f, gamma, t_prev = float(tr.f[-1]), float(tr.gamma[-1]), float(tr.t[-1])
        first = False


def _shortest_period(history) -> float | None:
    pieces = getattr(history, "pieces", None)
    if pieces is None:
        return history.period
    periods = [h.period for h, _ in pieces if h.period is not None]
    return min(periods) if periods else None
