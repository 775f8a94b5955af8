"""Speed against error of the scaled-down DEM: one numerical choice at a time.

The pieces behind ``analysis/dem_accuracy.py`` (report: ``analysis/DEM_ACCURACY.md``).

A *variant* is the base scene with one numerical choice changed (grain
stiffness, timestep, system size, modulation period, polydispersity, vane
roughness, contact formulation, tangential model, seed).  :func:`measure`
runs the three probes of one variant and returns

* ``sigma_Y``: static threshold of a stress ramp
  (:func:`vane_dem.measure.threshold.threshold_stress`);
* ``c1``: the log-creep slope of the hold at ``sigma0`` (strain per e-fold,
  :func:`vane_dem.measure.creep.log_creep`);
* ``eta``: sigma0 / gamma_dot_inf of the modulated part of the same run
  (:func:`vane_dem.measure.creep.drift_rate`), and ``eta_fd = eta f delta``, the
  letter's invariant (eq. 4: eta proportional to 1/(omega delta)), which is
  what is compared when the modulation period changes;
* the wall time of the runs (and of the packing preparation, when it was
  done in this invocation), and ms per step.

:func:`comparison_table` puts each variant next to the reference of its
factor (the most accurate setting afforded), measured in the same
invocation; :func:`choose_defaults` picks, per factor, the cheapest setting
within the tolerance (5 %) of the reference on the three quantities, or says
why none could be chosen (off, or not resolvable against the seed noise).

Scales
------
* Rayleigh time: :func:`vane_dem.scene.rayleigh_time` (smallest grain);
* inertial time ``t_i = d sqrt(rho / P)``, ``P = rho phi g h`` at the vane
  depth (:func:`inertial_time`);
* stiffness number ``kappa = (E / P)^(2/3)`` (Hertz: typical overlap / d ~
  1/kappa), so ``E = P kappa^(3/2)`` (:func:`youngs_for_stiffness`).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from vane_dem import dem, storage
from vane_dem.dem import drive
from vane_dem.measure import creep
from vane_dem.measure import threshold as dem_analysis
from vane_dem.scene import Scene, lithostatic_pressure, timestep, with_overrides

QUANTITIES = ("sigma_Y", "c1", "eta_fd")
QUANTITY_LABEL = {"sigma_Y": "sigma_Y", "c1": "log-creep slope c1", "eta_fd": "eta (as eta f delta)"}


# --------------------------------------------------------------------------
# scales


def inertial_time(sc: Scene) -> float:
    """Inertial time d sqrt(rho / P) at the vane depth (s), P = :func:`vane_dem.scene.lithostatic_pressure`."""
    return sc.grains.diameter * math.sqrt(sc.grains.density / lithostatic_pressure(sc))


def stiffness_number(sc: Scene) -> float:
    """kappa = (E / P)^(2/3) at the vane depth (dimensionless)."""
    return (sc.grains.youngs_modulus / lithostatic_pressure(sc)) ** (2.0 / 3.0)


def youngs_for_stiffness(sc: Scene, kappa: float) -> float:
    """Young's modulus (Pa) giving the stiffness number ``kappa`` at the vane depth of ``sc``."""
    if not (math.isfinite(kappa) and kappa > 0):
        raise ValueError(f"stiffness number must be finite and > 0, got {kappa!r}")
    return lithostatic_pressure(sc) * kappa**1.5


def stiffness_scan(sc: Scene, kappas: Iterable[float]) -> list[float]:
    """Young's moduli (Pa) of a scan over stiffness numbers (P is independent of E)."""
    return [youngs_for_stiffness(sc, k) for k in kappas]


def frequency_for_period(sc: Scene, period_over_ti: float) -> float:
    """Modulation frequency (Hz) whose period is ``period_over_ti`` inertial times."""
    return 1.0 / (period_over_ti * inertial_time(sc))


# --------------------------------------------------------------------------
# variants and probes


@dataclass(frozen=True)
class Probe:
    """The short protocols that measure the three quantities (SI)."""

    sigma0: float = 6.0  #: creep / modulation mean stress, Pa
    t_w: float = 0.04  #: hold before the modulation (log-creep window), s
    delta: float = 1.0  #: modulation amplitude, Pa
    modulation_time: float = 0.2  #: s
    ramp_rate: float = 1000.0  #: threshold ramp, Pa/s
    sigma_max: float = 40.0  #: ramp target (never reached: the ramp stops at yield), Pa
    threshold_strain: float = 0.01  #: yield criterion on gamma
    creep_from: float = 0.002  #: log-creep fit from this time after the load, s
    cost_steps_time: float = 0.01  #: hold length of a cost-only run, s


@dataclass(frozen=True)
class Variant:
    """The base scene with one numerical choice changed.

    ``packing``: ``"own"`` prepares the variant's packing (the choice shapes
    it: stiffness, size, polydispersity, vane, seed); ``"base"`` runs on the
    base packing (timestep, period, contact formulation, tangential model:
    the same grains, so only the choice differs).  ``ranks`` > 1 runs under
    ``mpiexec``.  ``cost_only`` variants are timed on a short hold and not
    measured (parallel layouts change round-off only).
    """

    factor: str
    label: str
    value: float
    overrides: Mapping[str, Any] = field(default_factory=dict)
    packing: str = "own"
    reference: bool = False
    base: bool = False
    ranks: int = 1
    cost_only: bool = False

    @property
    def name(self) -> str:
        safe = "".join(c if c.isalnum() or c in "._-" else "_" for c in self.label)
        return f"{self.factor}__{safe}"


def variant_scene(base: Scene, v: Variant) -> Scene:
    """The base scene with the variant's overrides (validated)."""
    return with_overrides(base, dict(v.overrides)) if v.overrides else base


def probe_scenes(sc: Scene, probe: Probe) -> dict[str, Scene]:
    """The ramp scene and the creep + modulation scene of one variant."""
    ramp = with_overrides(sc, {
        "protocol.sigma0": probe.sigma_max, "protocol.ramp_rate": probe.ramp_rate, "protocol.t_w": 0.0,
        "protocol.modulation_time": 0.0, "protocol.stop_strain": probe.threshold_strain, "atwood.amplitude": 0.0,
        "protocol.below_threshold": False})
    mod = with_overrides(sc, {
        "protocol.sigma0": probe.sigma0, "protocol.ramp_rate": math.inf, "protocol.t_w": probe.t_w,
        "protocol.modulation_time": probe.modulation_time, "protocol.stop_strain": 0.0,
        "atwood.amplitude": drive.tank_amplitude(sc, probe.delta), "protocol.below_threshold": False})
    return {"ramp": ramp, "mod": mod}


def cost_scene(sc: Scene, probe: Probe) -> Scene:
    """A short hold at sigma0 for cost-only variants."""
    return with_overrides(sc, {"protocol.sigma0": probe.sigma0, "protocol.ramp_rate": math.inf,
                               "protocol.t_w": probe.cost_steps_time, "protocol.modulation_time": 0.0,
                               "atwood.amplitude": 0.0, "protocol.stop_strain": 0.0,
                               "numerics.checkpoint_interval": math.inf})


def _ms_per_step(rec: storage.Record) -> float:
    steps = rec["step"]
    if len(steps) < 2 or steps[-1] == steps[0]:
        return float("nan")
    return 1e3 * float(rec["wall_time"][-1] - rec["wall_time"][0]) / float(steps[-1] - steps[0])


def read_probes(ramp: storage.Record | None, mod: storage.Record, sc_mod: Scene, probe: Probe) -> dict[str, Any]:
    """The three quantities from the records of one variant (NaN where a probe failed)."""
    out: dict[str, Any] = {"sigma_Y": float("nan") if ramp is None else dem_analysis.threshold_stress(
        ramp, probe.threshold_strain)}
    t, g = mod["time"], mod["gamma"]
    t_m = drive.modulation_start(sc_mod)
    hold = t <= t_m
    try:
        lc = creep.log_creep(t[hold], g[hold], sc_mod.ramp_time, t_from=sc_mod.ramp_time + probe.creep_from)
        out.update(c1=lc.c1, c1_stderr=lc.c1_stderr, r2_log=lc.r2_log)
    except Exception as exc:  # too few samples
        out.update(c1=float("nan"), c1_stderr=float("nan"), c1_note=str(exc))
    f = sc_mod.atwood.frequency
    try:
        de = creep.drift_rate(t, g, t_m, 1.0 / f, seed=sc_mod.seed)
        out["drift"] = de.as_dict()
        if de.gamma_dot_inf > 0:
            out["eta"] = probe.sigma0 / de.gamma_dot_inf
            out["eta_rel_err"] = de.stderr / de.gamma_dot_inf
        else:
            out["eta"], out["eta_rel_err"] = float("nan"), float("nan")
        out["eta_resolved"] = de.resolved
    except Exception as exc:
        out.update(eta=float("nan"), eta_rel_err=float("nan"), eta_resolved=False, drift={"note": str(exc)})
    out["eta_fd"] = out["eta"] * f * sc_mod.delta
    out["frequency"] = f
    out["delta"] = sc_mod.delta
    return out


def measure(sc: Scene, packing: dem.Packing, workdir: str | Path, probe: Probe = Probe(), *,
            tag: str = "run", runner=None) -> dict[str, Any]:
    """Run the ramp and the creep + modulation probe of one variant scene.

    Parameters
    ----------
    sc : Scene
        The variant scene (before the probe overrides).
    packing : dem.Packing
        The packing to run on.
    workdir : path
        Folder for the two HDF5 records (``<tag>_ramp.h5``, ``<tag>_mod.h5``).
    runner : callable, optional
        ``runner(scene, out, packing)`` replacing :func:`vane_dem.dem.run`
        (e.g. an ``mpiexec`` launcher).

    Returns
    -------
    dict
        The quantities of :func:`read_probes` plus ``wall_ramp``, ``wall_mod``,
        ``wall`` (s), ``sim_time`` (simulated s), ``wall_per_sim_s``,
        ``ms_per_step``, ``dt``, ``n_atoms``, ``status`` and any ``error``.
    """
    workdir = Path(workdir)
    run = runner or (lambda s, o, p: dem.run(s, o, packing=p, overwrite=True))
    scenes = probe_scenes(sc, probe)
    res: dict[str, Any] = {"dt": timestep(sc, run=True), "n_atoms": packing.stats["n_grains"] + packing.stats["vane_spheres"],
                           "n_grains": packing.stats["n_grains"], "errors": []}
    recs: dict[str, storage.Record | None] = {}
    sim = 0.0
    for k in ("ramp", "mod"):
        out = workdir / f"{tag}_{k}.h5"
        t0 = time.perf_counter()
        try:
            run(scenes[k], out, packing)
        except Exception as exc:
            res["errors"].append(f"{k}: {exc}")
        res[f"wall_{k}"] = time.perf_counter() - t0
        try:
            recs[k] = storage.read_record(out)
            sim += float(recs[k]["time"][-1]) if len(recs[k]) else 0.0
            res[f"status_{k}"] = recs[k].status
            res[f"ms_per_step_{k}"] = _ms_per_step(recs[k])
        except Exception as exc:
            recs[k] = None
            res["errors"].append(f"{k} record: {exc}")
    res["wall"] = res["wall_ramp"] + res["wall_mod"]
    res["sim_time"] = sim
    res["wall_per_sim_s"] = res["wall"] / sim if sim > 0 else float("nan")
    res["ms_per_step"] = res.get("ms_per_step_mod", float("nan"))
    if recs.get("mod") is not None and len(recs["mod"]) > 4:
        res.update(read_probes(recs.get("ramp"), recs["mod"], scenes["mod"], probe))
    else:
        res.update({q: float("nan") for q in ("sigma_Y", "c1", "eta", "eta_fd")})
    return res


def measure_cost(sc: Scene, packing: dem.Packing, workdir: str | Path, probe: Probe = Probe(), *,
                 tag: str = "cost", runner=None) -> dict[str, Any]:
    """Wall time per step of a short hold (cost-only variants)."""
    run = runner or (lambda s, o, p: dem.run(s, o, packing=p, overwrite=True))
    out = Path(workdir) / f"{tag}.h5"
    s = cost_scene(sc, probe)
    t0 = time.perf_counter()
    res: dict[str, Any] = {"errors": []}
    try:
        run(s, out, packing)
    except Exception as exc:
        res["errors"].append(str(exc))
    res["wall"] = time.perf_counter() - t0
    rec = storage.read_record(out)
    res["ms_per_step"] = _ms_per_step(rec)
    res["sim_time"] = float(rec["time"][-1])
    res["wall_per_sim_s"] = res["wall"] / res["sim_time"]
    res["n_atoms"] = packing.stats["n_grains"] + packing.stats["vane_spheres"]
    res["ns_per_atom_step"] = 1e6 * res["ms_per_step"] / res["n_atoms"]
    return res


# --------------------------------------------------------------------------
# comparison


def as_number(x: Any) -> float:
    """A float, NaN for None (JSON null) or anything not a number."""
    try:
        return float(x)
    except (TypeError, ValueError):
        return float("nan")


def jsonable(obj: Any) -> Any:
    """``obj`` with non-finite floats replaced by None (vane_dem JSON never holds NaN)."""
    if isinstance(obj, dict):
        return {k: jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def noise_levels(results: Sequence[Mapping[str, Any]], factor: str = "seed") -> dict[str, float]:
    """Relative standard deviation of each quantity over the seed replicas (NaN with < 2 replicas)."""
    reps = [r for r in results if r.get("factor") == factor]
    out = {}
    for q in QUANTITIES:
        x = np.array([as_number(r.get(q)) for r in reps], dtype=float)
        x = x[np.isfinite(x)]
        out[q] = float(np.std(x, ddof=1) / abs(np.mean(x))) if len(x) >= 2 and np.mean(x) != 0 else float("nan")
    out["n_replicas"] = len(reps)
    return out


def _verdict(dev: float, noise: float, tol: float) -> str:
    if not math.isfinite(dev):
        return "n/a"
    if abs(dev) <= tol:
        return "ok"
    # the difference of two runs with relative scatter `noise` each has scatter sqrt(2) noise
    if math.isfinite(noise) and abs(dev) <= 2 * math.sqrt(2) * noise:
        return "noise"
    return "off"


def comparison_table(results: Sequence[Mapping[str, Any]], *, tol: float = 0.05,
                     noise: Mapping[str, float] | None = None) -> list[dict[str, Any]]:
    """One row per measured variant: its deviation from its factor's reference.

    Parameters
    ----------
    results : sequence of dict
        Each with ``factor``, ``label``, ``value``, ``reference`` (bool),
        ``wall``, ``wall_per_sim_s`` and the quantities ``sigma_Y``, ``c1``,
        ``eta_fd`` (``cost_only`` rows are skipped).
    tol : float
        Relative tolerance of the defaults (0.05).
    noise : mapping, optional
        Relative run-to-run scatter per quantity (:func:`noise_levels`); a
        deviation beyond ``tol`` but within ``2 sqrt(2) noise`` is marked
        ``noise`` (not resolvable), beyond it ``off``.

    Returns
    -------
    list of dict
        ``factor, label, value, reference, wall, wall_per_sim_s, speedup``
        (reference wall per simulated second / this one) and, per quantity
        q, ``q`` (value), ``dev_q`` (relative deviation) and ``ok_q`` (verdict
        ``ok`` / ``noise`` / ``off`` / ``n/a``); ``ok_all`` is ``ok`` if all
        three are ``ok``, ``noise`` if none is ``off``, else ``off``.

    Raises
    ------
    ValueError
        A factor without exactly one reference.
    """
    noise = noise or {}
    rows: list[dict[str, Any]] = []
    factors: dict[str, list[Mapping[str, Any]]] = {}
    for r in results:
        if r.get("cost_only"):
            continue
        factors.setdefault(r["factor"], []).append(r)
    for fac, rs in factors.items():
        refs = [r for r in rs if r.get("reference")]
        if len(refs) != 1:
            raise ValueError(f"factor {fac!r} has {len(refs)} references; exactly one is needed")
        ref = refs[0]
        for r in rs:
            row = {k: r.get(k) for k in ("factor", "label", "value", "reference", "base", "wall", "wall_per_sim_s",
                                         "ms_per_step", "n_grains", "eta", "eta_rel_err")}
            rw, w = as_number(ref.get("wall_per_sim_s")), as_number(r.get("wall_per_sim_s"))
            row["speedup"] = rw / w if w and math.isfinite(w) and math.isfinite(rw) else float("nan")
            verdicts = []
            for q in QUANTITIES:
                x, x0 = as_number(r.get(q)), as_number(ref.get(q))
                dev = (x - x0) / abs(x0) if math.isfinite(x) and math.isfinite(x0) and x0 != 0 else float("nan")
                row[q] = x
                row[f"dev_{q}"] = 0.0 if r is ref else dev
                row[f"ok_{q}"] = "ref" if r is ref else _verdict(dev, float(noise.get(q, float("nan"))), tol)
                verdicts.append(row[f"ok_{q}"])
            if r is ref:
                row["ok_all"] = "ref"
            elif all(v == "ok" for v in verdicts):
                row["ok_all"] = "ok"
            elif any(v in ("off", "n/a") for v in verdicts):
                row["ok_all"] = "off" if "off" in verdicts else "n/a"
            else:
                row["ok_all"] = "noise"
            rows.append(row)
    return rows


def choose_defaults(rows: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per factor, the cheapest setting whose three quantities are within tolerance of the reference.

    A setting qualifies when every quantity is ``ok``; if none does, the
    cheapest setting with no ``off`` quantity is given with ``resolved =
    False`` (the deviation is within the run-to-run noise, 5 % is not
    resolvable); if every non-reference setting is ``off``, the reference
    itself is the default.
    """
    out: dict[str, dict[str, Any]] = {}
    by: dict[str, list[Mapping[str, Any]]] = {}
    for r in rows:
        by.setdefault(r["factor"], []).append(r)
    for fac, rs in by.items():
        def cost(r):
            w = as_number(r.get("wall_per_sim_s"))
            return w if math.isfinite(w) else math.inf
        ok = sorted([r for r in rs if r["ok_all"] in ("ok", "ref")], key=cost)
        noisy = sorted([r for r in rs if r["ok_all"] in ("ok", "ref", "noise")], key=cost)
        if ok and (not noisy or cost(ok[0]) <= cost(noisy[0])):
            pick, resolved = ok[0], True
        elif noisy:
            pick, resolved = noisy[0], False
        else:
            pick, resolved = next(r for r in rs if r["ok_all"] == "ref"), True
        out[fac] = {"label": pick["label"], "value": pick["value"], "resolved": resolved,
                    "verdict": pick["ok_all"], "speedup": pick.get("speedup")}
    return out


def _fmt_pct(x: Any) -> str:
    try:
        x = float(x)
    except (TypeError, ValueError):
        return "-"
    return "-" if not math.isfinite(x) else f"{100 * x:+.1f}%"


def format_value(x: Any, spec: str = ".3g") -> str:
    """``x`` formatted with ``spec``, or ``-`` when it is missing or not finite (tables)."""
    try:
        x = float(x)
    except (TypeError, ValueError):
        return "-"
    return "-" if not math.isfinite(x) else format(x, spec)


_MARK = {"ok": "", "noise": "~", "off": "!", "ref": "", "n/a": "?"}


def markdown_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """The comparison table as markdown (deviation marks: ``~`` within noise, ``!`` off, ``?`` not measured)."""
    head = ("| factor | setting | ref | wall (s) | wall / sim s | speed-up | sigma_Y (Pa) | d sigma_Y | c1 | d c1 "
            "| eta (Pa s) | d (eta f delta) | verdict |")
    lines = [head, "|" + "|".join(["---"] * (head.count("|") - 1)) + "|"]
    for r in rows:
        def dev(q):
            return _fmt_pct(r[f"dev_{q}"]) + _MARK.get(r[f"ok_{q}"], "")
        eta = format_value(r.get("eta"))
        if math.isfinite(as_number(r.get("eta_rel_err"))):
            eta += f" +-{100 * float(r['eta_rel_err']):.0f}%"
        lines.append(
            f"| {r['factor']} | {r['label']} | {'ref' if r['reference'] else ('base' if r.get('base') else '')} "
            f"| {format_value(r['wall'], '.1f')} | {format_value(r['wall_per_sim_s'], '.0f')} | {format_value(r['speedup'], '.2f')} "
            f"| {format_value(r['sigma_Y'], '.3g')} | {dev('sigma_Y')} | {format_value(r['c1'], '.3g')} | {dev('c1')} "
            f"| {eta} | {dev('eta_fd')} | {r['ok_all']} |")
    return "\n".join(lines)


def result_record(v: Variant, res: Mapping[str, Any]) -> dict[str, Any]:
    """A variant's description merged with its measurements (JSON-ready)."""
    d = asdict(v)
    d["overrides"] = dict(v.overrides)
    d["name"] = v.name
    d.update(res)
    return d
