"""The option groups of a ``[study]`` table, each validated on its own: replicas and verdict, holds at rest, thresholds.

:func:`vane_dem.study.specify.spec.build_spec` calls :func:`verdict_options`, which
gathers the others; each names the field, the value and what is allowed
when it refuses one.  SI units (Pa, s).
"""

from __future__ import annotations

from typing import Any, Mapping

from ...errors import InputError, require_int, require_positive

MAX_REPLICAS = 256
#: what ``sigma0_fraction`` is a fraction of: the ramp's threshold, or the dynamical one measured from flow
SIGMA_Y, SIGMA_D = "sigma_Y", "sigma_D"


def verdict_options(raw: Mapping[str, Any]) -> dict[str, Any]:
    """The replica and verdict fields of the table."""
    dfrac = flag(raw, "delta_fraction")
    tol = require_positive("study.ratio_tolerance", raw.get("ratio_tolerance", 2.0))
    if tol <= 1:
        raise InputError("study.ratio_tolerance", tol, "must be a factor > 1")
    bracket = raw.get("sigma_D_bracket", [0.25, 4.0])
    if (not isinstance(bracket, (list, tuple)) or len(bracket) != 2
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in bracket)
            or not 0 < bracket[0] < bracket[1] < 100):
        raise InputError("study.sigma_D_bracket", bracket, "must be [lo, hi], fractions of sigma_Y with 0 < lo < hi")
    return {"replicas": require_int("study.replicas", raw.get("replicas", 1), lo=1, hi=MAX_REPLICAS),
            "sigma_D_probes": require_int("study.sigma_D_probes", raw.get("sigma_D_probes", 0), lo=0, hi=16),
            "sigma_D_bracket": (float(bracket[0]), float(bracket[1])),
            "sigma_D_flow_strain": require_positive("study.sigma_D_flow_strain", raw.get("sigma_D_flow_strain", 2.0)),
            "delta_fraction": dfrac, "ratio_tolerance": tol,
            "max_periods": require_positive("study.max_periods", raw.get("max_periods", 0.0), allow_zero=True),
            "segment_periods": require_positive("study.segment_periods", raw.get("segment_periods", 0.0),
                                                allow_zero=True),
            "target_ci": require_positive("study.target_ci", raw.get("target_ci", 0.3)),
            "run_target_ci": (None if raw.get("run_target_ci") is None
                              else require_positive("study.run_target_ci", raw["run_target_ci"])),
            "decide_every": require_int("study.decide_every", raw.get("decide_every", 0), lo=0, hi=10_000),
            **rest_options(raw), **arrest_options(raw), "fork": flag(raw, "fork"),
            "exponent_tolerance": require_positive("study.exponent_tolerance", raw.get("exponent_tolerance", 0.3))}


def flag(raw: Mapping[str, Any], key: str) -> bool:
    """A true/false field of the table (default false)."""
    v = raw.get(key, False)
    if not isinstance(v, bool):
        raise InputError(f"study.{key}", v, "must be true or false")
    return v


def rest_options(raw: Mapping[str, Any]) -> dict[str, float | None]:
    """``rest_strain`` and ``rest_window``, then the probes' pair: each pair both or neither."""
    strain = require_positive("study.rest_strain", raw.get("rest_strain", 0.0), allow_zero=True)
    window = require_positive("study.rest_window", raw.get("rest_window", 0.0), allow_zero=True)
    if strain > 0 and not window > 0:
        raise InputError("study.rest_window", raw.get("rest_window"), "must be a window > 0 s with rest_strain > 0 "
                                                                      "(e.g. 0.2: the strain's range over the last 0.2 s)")
    if window > 0 and not strain > 0:
        raise InputError("study.rest_strain", raw.get("rest_strain"), "must be > 0 with rest_window (e.g. 2e-7); "
                                                                      "leave both out to run holds their whole length")
    opts: dict[str, float | None] = {"rest_strain": strain, "rest_window": window,
                                     "probe_rest_strain": None, "probe_rest_window": None}
    given = [k for k in ("probe_rest_strain", "probe_rest_window") if raw.get(k) is not None]
    if given and len(given) < 2:
        other = ({"probe_rest_strain", "probe_rest_window"} - set(given)).pop()
        raise InputError(f"study.{other}", None, f"must be given with study.{given[0]} (a probe's strain and "
                                                 f"window go together)")
    if given:
        if not strain > 0:
            raise InputError("study.probe_rest_strain", raw["probe_rest_strain"],
                             "needs rest_strain > 0 (holds and probes end at rest only under that rule)")
        opts["probe_rest_strain"] = require_positive("study.probe_rest_strain", raw["probe_rest_strain"])
        opts["probe_rest_window"] = require_positive("study.probe_rest_window", raw["probe_rest_window"])
    return opts


def arrest_options(raw: Mapping[str, Any]) -> dict[str, Any]:
    """The dynamical threshold's fields (:mod:`vane_dem.measure.arrest`) and what the levels are fractions of."""
    n = require_int("study.arrest_probes", raw.get("arrest_probes", 0), lo=0, hi=16)
    if n and not raw.get("sigma_D_probes"):  # absent or 0
        raise InputError("study.arrest_probes", n, "needs sigma_D_probes > 0: the lowest from-rest probe that flowed "
                                                   "sets the flow's load")
    load = require_positive("study.arrest_flow_load", raw.get("arrest_flow_load", 1.25))
    if load <= 1:
        raise InputError("study.arrest_flow_load", load, "must be a factor > 1 on the lowest load that flowed")
    times = raw.get("arrest_flow_times", [0.05])
    if not isinstance(times, list) or not times:
        raise InputError("study.arrest_flow_times", times, "must be a non-empty list of flow times in s")
    times = tuple(require_positive(f"study.arrest_flow_times[{i}]", t) for i, t in enumerate(times))
    if len(set(times)) != len(times):
        raise InputError("study.arrest_flow_times", list(times), "must not repeat a flow time")
    lo = require_positive("study.arrest_bracket", raw.get("arrest_bracket", 0.25))
    if lo >= 1:
        raise InputError("study.arrest_bracket", lo, "must be a fraction of the flow load in (0, 1)")
    ref = raw.get("sigma0_reference", SIGMA_Y)
    if ref not in (SIGMA_Y, SIGMA_D):
        raise InputError("study.sigma0_reference", ref, f"one of {SIGMA_Y!r} (the ramp's threshold) or {SIGMA_D!r} "
                                                        f"(each replica's sigma_D_arrest)")
    if ref == SIGMA_D and not (n and "sigma0_fraction" in raw):
        raise InputError("study.sigma0_reference", ref, "needs sigma0_fraction and arrest_probes > 0 (the levels are "
                                                        "fractions of each replica's measured sigma_D_arrest)")
    full = raw.get("full_length_point")
    if full is not None:
        if ref != SIGMA_D or not raw.get("delta_fraction") or not raw.get("segment_periods"):
            raise InputError("study.full_length_point", full, "needs sigma0_reference = \"sigma_D\", delta_fraction = "
                             "true and segment_periods: its length is counted in T_obs = sigma_D / delta periods")
        if not isinstance(full, list) or [float(x) for x in full] not in [[float(x) for x in p]
                                                                          for p in raw.get("points") or []]:
            raise InputError("study.full_length_point", full, "must be one of study.points ([delta, frequency])")
        full = (float(full[0]), float(full[1]))
    return {"full_length_point": full,
            "full_length_replicas": require_int("study.full_length_replicas", raw.get("full_length_replicas", 0), lo=0,
                                                hi=MAX_REPLICAS),
            "full_length_tobs": require_positive("study.full_length_tobs", raw.get("full_length_tobs", 3.0)),
            "arrest_probes": n, "arrest_flow_load": load, "arrest_flow_times": times, "arrest_bracket": lo,
            "arrest_hold": require_positive("study.arrest_hold", raw.get("arrest_hold", 0.3)),
            "arrest_flow_strain": require_positive("study.arrest_flow_strain", raw.get("arrest_flow_strain", 5.0)),
            "arrest_rest_strain": require_positive("study.arrest_rest_strain", raw.get("arrest_rest_strain", 1e-4)),
            "sigma0_reference": ref}
