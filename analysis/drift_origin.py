"""Secular drift or contact ratcheting: the drift of the vane under each contact law, size, stiffness and time step.

Usage::

    python analysis/drift_origin.py [--groups models,size,...] [--only NAME,...]
                                    [--replicas N] [--workers N | --scheduler ADDRESS]
                                    [--out DIR] [--set KEY=VALUE ...] [--table-only] [--keep DEST]

Every *variant* is one replicated study of the ``letter`` scene (its cell, its
replica seeds, its threshold ramp per replica) at one stress level,
sigma0 = 0.45 sigma_Y, with four amplitudes delta/sigma0 = 0.03-0.24 at 40 Hz
and three frequencies 20-80 Hz at delta/sigma0 = 0.06 (:data:`POINTS`): what the
fraction drifting, the strain per cycle against delta and omega, and the
exponents q and p need, and no more.  The groups, in the order that informs
most per core-hour:

* ``models``: the tangential models ``mindlin`` (the default),
  ``mindlin/force``, ``mindlin_rescale``, ``mindlin_rescale/force``,
  ``linear_history``, ``no_sliding`` (``run_contact.friction = 1000``),
  ``restitution_0.9`` (the damping's part: ``run_contact.restitution`` 0.9
  against the grains' 0.5, 6.4x less damping under the same law) and
  ``run_dt_0.1`` (the runs at 0.10 t_R, ``numerics.run_dt_fraction``, on the
  packings prepared at 0.25).  They change the runs only (``[run_contact]``,
  the runs' time step), so all run on the *same* prepared packings, replica
  by replica (paired): each replica's packing strength cancels;
* ``size``: vane radius R0 = 2, 3 and 4 d, with the cell, blade height, depth
  and fill height scaled alike (460, ~1,550 and ~3,700 grains);
* ``stiffness``: Young's modulus 1e6, 1e7 (the default) and 1e8 Pa (stiffness
  number ~2e3, 1e4, 5e4 at the vane; the time step follows);
* ``timestep``: ``numerics.dt_fraction`` 0.10, 0.15 and 0.25 (the default),
  packings and runs alike (each step its own packings: unpaired);
* ``rescale_size``: ``mindlin_rescale`` (the law whose drift looks like the
  letter's) at R0 = 2 d (the ``models`` group's study) and 3 d, on the ``size``
  group's packings: its size trend, and paired against ``mindlin`` at 3 d;
* ``mechanism``: what goes with the drift (``analysis/drift_mechanism.py``
  reads them): ``mindlin_dumps``, the default law's amplitudes at 40 Hz with
  the grains dumped once a period (a dump does not change the run: the same
  records as ``models/mindlin``), ``rescale_dumps``, the same for
  ``mindlin_rescale`` (the law whose drift looks like the letter's), and
  ``hertz_history``, the same with
  ``pair_style gran/hertz/history`` (its own packings) and the share of
  sliding contacts recorded, which this LAMMPS can observe only with that
  pair style (``sampling.sliding``).

Each study goes to ``OUT/<group>/<variant>/`` through
:func:`vane_dem.study.run_study`: locally on ``--workers`` processes or on a Dask
cluster (``--scheduler``), and resumable -- rerunning the script reuses every
finished run and packing, so an interrupted sweep goes on where it stopped.
The fits of the fluidity model, which this comparison does not read, run at a
token budget (``study.fit_evaluations = 20``).  After every study the script
rewrites ``OUT/table.md`` and ``OUT/table.json`` from the summaries written so
far: per variant the verdict's q, p and no_threshold entries, per point the
fraction drifting (Wilson interval) and the strain per cycle over the drifting
replicas (median, interval from their scatter), and the run core-hours; per
replica the local exponent of the drift between neighbouring amplitudes
(:func:`amplitude_steps`); and each model of the ``models`` group paired
against ``mindlin`` run by run on the same packings (:func:`paired`).
``--keep DEST`` copies the table and each variant's summaries and reports
(not its records) into the repository.  What a study folder is read back
into, and the Markdown, is in ``analysis/drift_tables.py``.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import outputs
from drift_tables import (amplitude_steps, amplitude_threshold, beyond_hold, core_seconds, dt_fraction, paired_table,
                          replica_runs, row, steps_table, stiffness_number, table, trend_table, vane_size)
import vane_dem
from vane_dem import study
from vane_dem.measure import replicas as rp
from vane_dem.scene import parse_override

HERE = Path(__file__).resolve().parent
POINTS = [[0.03, 40.0], [0.06, 40.0], [0.12, 40.0], [0.24, 40.0], [0.06, 20.0], [0.06, 80.0]]
#: the sweep as it was run (analysis/drift_origin/): packings under mindlin, the default law until the letter
#: scene switched to mindlin_rescale/force, segments of 0.4 s judged at their ends, no sigma_D probes
BASE = {"study.sigma0_fraction": [0.45], "study.points": POINTS, "study.delta_fraction": True,
        "study.fit_evaluations": 20, "study.fit_samples": 100, "grains.tangential": "mindlin",
        "study.segment_periods": 0, "study.decide_every": 0, "study.sigma_D_probes": 0}


@dataclass(frozen=True)
class Variant:
    """One study of the sweep: its group, name and scene overrides."""

    group: str
    name: str
    overrides: dict[str, Any] = field(default_factory=dict)


def _scaled(s: float) -> dict[str, Any]:
    """The letter cell with the vane radius 2 d x s and everything else scaled alike.

    The tank's area grows as the torque per unit stress, 2 pi R0^2 H0 ~ s^3,
    so that a stress modulation needs the same immersion amplitude.
    """
    return {"cell.R": f"{4.5 * s:g} d", "cell.H": f"{14 * s:g} d", "vane.R0": f"{2 * s:g} d",
            "vane.H0": f"{2 * s:g} d", "vane.depth": f"{3 * s:g} d", "grains.fill_height": f"{7 * s:g} d",
            "atwood.area": 1.0e-7 * s**3}


#: the ``mechanism`` group's additions: the amplitudes at 40 Hz, the grains dumped once a period (stroboscopic D2min)
EVENTS = {"study.points": [p for p in POINTS if p[1] == 40.0], "sampling.dump_interval": 1 / 40.0,
          "study.events_lag": 1}

VARIANTS = (
    [Variant("models", m.replace("/", "_"), {"run_contact.tangential": m})
     for m in ("mindlin", "mindlin/force", "mindlin_rescale", "mindlin_rescale/force", "linear_history")]
    + [Variant("models", "no_sliding", {"run_contact.friction": 1000.0}),
       Variant("models", "restitution_0.9", {"run_contact.restitution": 0.9}),
       Variant("models", "run_dt_0.1", {"numerics.run_dt_fraction": 0.10})]
    + [Variant("size", f"R0_{r}d", _scaled(r / 2)) for r in (2, 3, 4)]
    + [Variant("rescale_size", f"R0_{r}d", {**_scaled(r / 2), "run_contact.tangential": "mindlin_rescale"})
       for r in (2, 3)]
    + [Variant("stiffness", f"E_{e:.0e}", {"grains.youngs_modulus": e}) for e in (1e6, 1e7, 1e8)]
    + [Variant("timestep", f"dt_{f:g}", {"numerics.dt_fraction": f}) for f in (0.10, 0.15, 0.25)]
    + [Variant("mechanism", "mindlin_dumps", {**EVENTS}),
       Variant("mechanism", "rescale_dumps", {**EVENTS, "run_contact.tangential": "mindlin_rescale"}),
       Variant("mechanism", "hertz_history", {**EVENTS, "grains.pair_style": "gran/hertz/history",
                                              "sampling.sliding": True})]
)
GROUPS = ("models", "size", "stiffness", "timestep", "rescale_size", "mechanism")


def folder(out: Path, v: Variant) -> Path:
    """Where variant ``v``'s study writes."""
    return out / v.group / v.name


def run_variant(v: Variant, out: Path, *, extra: dict[str, Any], runner=None, workers: int | None = None,
                scheduler: str | None = None, progress: bool = True) -> dict:
    """Run (or resume) one variant's study; its summary."""
    sc, spec = study.load_study("letter", {**BASE, **v.overrides, **extra})
    return study.run_study(sc, spec, folder(out, v), runner=runner, workers=workers, scheduler=scheduler,
                           progress=progress, figure_formats=())


def paired(out: Path, ref_v: Variant, variants: list[Variant]) -> list[dict]:
    """Each variant against a reference on the same packings: per point, the paired change of the strain per cycle.

    The variants change the runs only (``[run_contact]``, the runs' time
    step), so their packings are the reference's, replica by replica, and the difference of one run's strain
    per cycle and its twin's cancels the packing's own strength; its mean
    over replicas has Student's t interval (95 %, >= 3 replicas).  Also the
    paired ratio of sigma_Y and both runs' states.
    """
    if not (folder(out, ref_v) / "summary.json").is_file():
        return []
    ref = replica_runs(folder(out, ref_v))
    rows = []
    for v in variants:
        if v == ref_v or not (folder(out, v) / "summary.json").is_file():
            continue
        runs = replica_runs(folder(out, v))
        both = sorted(set(runs) & set(ref))
        sy = {k[0]: runs[k]["sigma_Y"] / ref[k]["sigma_Y"] for k in both if runs[k]["sigma_Y"] and ref[k]["sigma_Y"]}
        same = ref_v.group == v.group  # names are unique within a group only
        row_ = {"variant": v.name if same else f"{v.group}/{v.name}",
                "reference": ref_v.name if same else f"{ref_v.group}/{ref_v.name}",
                "sigma_Y_ratio": rp.replica_mean(sy.values(), what="sigma_Y ratio").as_dict(), "points": []}
        for point in sorted({k[1:] for k in both}, key=lambda x: (x[1], x[0])):
            keys = [k for k in both if k[1:] == point]
            diffs = [runs[k]["strain_per_cycle"] - ref[k]["strain_per_cycle"] for k in keys
                     if runs[k]["strain_per_cycle"] is not None and ref[k]["strain_per_cycle"] is not None]
            # where the reference's excess over its hold is resolved, the variant's is at most this share of it
            bounds = [max(runs[k]["excess"][2], 0.0) / ref[k]["excess"][1] for k in keys
                      if ref[k]["excess"] and runs[k]["excess"] and None not in ref[k]["excess"] + runs[k]["excess"]
                      and ref[k]["excess"][1] > 0]
            # the drifts' ratio run by run, where both drift forward: a geometric mean over replicas
            ratios = [runs[k]["strain_per_cycle"] / ref[k]["strain_per_cycle"] for k in keys
                      if (runs[k]["strain_per_cycle"] or 0) > 0 and (ref[k]["strain_per_cycle"] or 0) > 0]
            row_["points"].append({
                "delta_level": point[0], "freq": point[1], "n_pairs": len(diffs), "excess_ratio_bounds": bounds,
                "drift_ratio": rp.geometric_mean(ratios).as_dict() if ratios else None,
                "states": [runs[k]["state"] for k in keys], "reference_states": [ref[k]["state"] for k in keys],
                "strain_per_cycle_change": rp.replica_mean(diffs, what="paired change").as_dict(),
                "reference_strain_per_cycle": rp.replica_mean(
                    [ref[k]["strain_per_cycle"] for k in keys if ref[k]["strain_per_cycle"] is not None],
                    what="strain per cycle").as_dict()})
        rows.append(row_)
    return rows


#: per trend group, its variant that is a ``models`` study already: the base scene's cell under that study's law
BASE_STUDY = {"stiffness": ("E_1e+07", "mindlin"), "size": ("R0_2d", "mindlin"), "timestep": ("dt_0.25", "mindlin"),
              "rescale_size": ("R0_2d", "mindlin_rescale")}


def study_of(out: Path, v: Variant) -> Path | None:
    """The folder holding variant ``v``'s study (a base-scene variant reads its ``models`` study), None if not run."""
    d = folder(out, v)
    base = BASE_STUDY.get(v.group)
    if not (d / "summary.json").is_file() and base and v.name == base[0]:
        d = out / "models" / base[1]
    return d if (d / "summary.json").is_file() else None


def pairs(out: Path) -> list[dict]:
    """The paired comparisons: each model against ``mindlin`` (base cell); ``mindlin_rescale`` against it at 3 d."""
    by = {(v.group, v.name): v for v in VARIANTS}
    return (paired(out, by["models", "mindlin"], [v for v in VARIANTS if v.group == "models"])
            + paired(out, by["size", "R0_3d"], [by["rescale_size", "R0_3d"]]))


#: per trend group: the setting's name and how it is read, where the letter sits on it (for the time step:
#: the finest step, the converged end; an exponent consistent with 0 is a converged drift), and the point
#: (delta/sigma0, Hz) compared: the largest amplitude, where every law drifts; for mindlin_rescale the
#: smallest, where its drift is the letter's and the default law's is not resolved
TRENDS = {"stiffness": ("kappa", stiffness_number, 2e5, (0.24, 40.0)),
          "size": ("R0/d", vane_size, 60.0, (0.24, 40.0)),
          "timestep": ("dt/t_R", dt_fraction, 0.10, (0.24, 40.0)),
          "rescale_size": ("R0/d", vane_size, 60.0, (0.03, 40.0))}


def trend(out: Path, group: str) -> dict | None:
    """The drift at the group's point across its settings: a power law over replicas, and its value at the letter's.

    Per setting (the base scene's is its ``models`` study, :data:`BASE_STUDY`),
    the replicas whose run at the group's point (:data:`TRENDS`) is drifting or undecided
    (neither arrested nor flowing: those are other populations) with a
    positive drift give a strain per cycle (gamma_dot_inf / f) and an
    eta = sigma0 / gamma_dot_inf (Pa s).  Undecided runs are kept because at
    the few replicas afforded the largest drifts are often the least steady
    ones; how many creep beyond their hold (the interval of the excess above
    zero) is counted alongside.
    :func:`vane_dem.measure.replicas.power_law` fits y = A x^b across the
    settings, with intervals from each one's replica scatter (another E or
    size is another packing: unpaired), and gives its value at the letter's
    setting (:data:`TRENDS`: glass beads at the letter's depth, kappa ~ 2e5;
    a vane of R0 ~ 60 d).  Also sigma_Y, the states and each setting's q.
    """
    label, x_of, at, point = TRENDS[group]
    studies = {v.name: d for v in VARIANTS if v.group == group and (d := study_of(out, v)) is not None}
    if len(studies) < 2:
        return None
    fraction = BASE["study.sigma0_fraction"][0]
    strain, eta, sigma_Y, rows = {}, {}, {}, []
    for name, d in studies.items():
        x = x_of(d)
        runs = {k[0]: r for k, r in replica_runs(d).items() if k[1:] == point}
        moving = {rep: r for rep, r in runs.items()
                  if r["state"] in ("drifting", "undecided") and (r["strain_per_cycle"] or 0) > 0}
        beyond = [r for r in runs.values() if beyond_hold(r)]
        strain[x] = [r["strain_per_cycle"] for r in moving.values()]
        eta[x] = [fraction * r["sigma_Y"] / (r["strain_per_cycle"] * point[1]) for r in moving.values()]
        sigma_Y[x] = [r["sigma_Y"] for r in runs.values() if r["sigma_Y"]]
        claim = vane_dem.read_study(d).verdict.get("delta_exponent")
        q = {} if claim is None else claim.model_dump(mode="json")
        rows.append({"variant": name, "study": str(d.relative_to(out)), "x": x, "n_replicas": len(runs),
                     "n_used": len(moving), "n_beyond_hold": len(beyond), "states": [runs[k]["state"] for k in sorted(runs)],
                     "strain_per_cycle": rp.replica_median(strain[x]).as_dict(),
                     "sigma_Y": rp.replica_median(sigma_Y[x]).as_dict(),
                     "q": {k: q.get(k) for k in ("estimate", "ci", "status")}})
    return {"group": group, "x": label, "point": list(point), "at": at, "settings": sorted(rows, key=lambda r: r["x"]),
            "strain_per_cycle": rp.power_law(strain, at=at).as_dict(), "eta": rp.power_law(eta, at=at).as_dict(),
            "sigma_Y": rp.power_law(sigma_Y, at=at).as_dict()}


def collect(out: Path, variants: list[Variant]) -> list[dict]:
    """The rows of every variant whose summary exists."""
    rows = []
    for v in variants:
        f = folder(out, v) / "summary.json"
        if f.is_file():
            rows.append(row(v, vane_dem.read_study(f.parent)) | {"core_seconds": core_seconds(folder(out, v)),
                                                             "amplitude_threshold": amplitude_threshold(folder(out, v))})
    return rows


def write_table(out: Path, variants: list[Variant]) -> list[dict]:
    rows = collect(out, variants)
    paired_rows = pairs(out)
    out.mkdir(parents=True, exist_ok=True)
    steps = {f"{v.group}/{v.name}": amplitude_steps(folder(out, v)) for v in variants
             if (folder(out, v) / "summary.json").is_file()}
    trends = {g: trend(out, g) for g in TRENDS}
    (out / "table.json").write_text(json.dumps({"variants": rows, "paired": paired_rows, "amplitude_steps": steps,
                                                "trends": trends}, indent=1))
    (out / "table.md").write_text(table(rows) + paired_table(paired_rows)
                                  + "".join(steps_table(n, s_) for n, s_ in steps.items())
                                  + "".join(trend_table(t) for t in trends.values()))
    return rows


def select(groups: list[str], only: list[str] | None) -> list[Variant]:
    """The variants of the groups asked for (in the groups' order), or of the names in ``only``."""
    for g in groups:
        if g not in GROUPS:
            raise SystemExit(f"--groups: unknown group {g!r}; known: {', '.join(GROUPS)}")
    chosen = [v for g in groups for v in VARIANTS if v.group == g]
    if only:
        unknown = set(only) - {v.name for v in chosen}
        if unknown:
            raise SystemExit(f"--only: no variant {sorted(unknown)} in groups {groups}")
        chosen = [v for v in chosen if v.name in only]
    return chosen


def sweep(variants: list[Variant], out: Path, *, extra: dict[str, Any] | None = None, runner=None,
          workers: int | None = None, scheduler: str | None = None, progress: bool = True) -> list[dict]:
    """Run (or resume) every variant in order, rewriting the table after each; the table's rows."""
    for v in variants:
        if progress:
            sys.stderr.write(f"drift_origin: {v.group}/{v.name}\n")
        run_variant(v, out, extra=extra or {}, runner=runner, workers=workers, scheduler=scheduler,
                    progress=progress)
        write_table(out, variants)
    return write_table(out, variants)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--groups", default=",".join(GROUPS))
    ap.add_argument("--only", help="comma-separated variant names within the groups")
    ap.add_argument("--replicas", type=int, help="replicas per variant (default: the letter scene's 8)")
    ap.add_argument("--workers", type=int)
    ap.add_argument("--scheduler", help="Dask scheduler address")
    ap.add_argument("--out", default=str(HERE / "drift_origin"))
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scene or study.* override")
    ap.add_argument("--table-only", action="store_true", help="only rewrite the table from the summaries")
    ap.add_argument("--keep", metavar="DEST", help="copy the table and each variant's summaries and reports (not its "
                                                   "records) to DEST, e.g. analysis/drift_origin")
    a = ap.parse_args(argv)
    variants = select(a.groups.split(","), a.only.split(",") if a.only else None)
    extra = dict(parse_override(item) for item in a.set)  # the CLI's own --set syntax and refusal
    if a.replicas:
        extra["study.replicas"] = a.replicas
    out = Path(a.out)
    if a.table_only:
        write_table(out, variants)
    else:
        sweep(variants, out, extra=extra, workers=a.workers, scheduler=a.scheduler)
        outputs.write_statepoint(out, vars(a), "letter")
    if a.keep:
        keep_products(out, Path(a.keep), variants)
    sys.stdout.write((out / "table.md").read_text())
    return 0


def keep_products(out: Path, dest: Path, variants: list[Variant]) -> None:
    """Copy what the repository keeps of a sweep (as ``analysis/letter.py`` does for the letter study)."""
    import shutil

    from letter import keep

    dest.mkdir(parents=True, exist_ok=True)
    for name in ("table.md", "table.json"):
        shutil.copy2(out / name, dest / name)
    if (out / "statepoint.json").is_file():  # the sweep's own (a --table-only invocation writes none)
        shutil.copy2(out / "statepoint.json", dest / "statepoint.json")
    for v in variants:
        if (folder(out, v) / "summary.json").is_file():
            (folder(dest, v) / "replicas").mkdir(parents=True, exist_ok=True)
            keep(folder(out, v), folder(dest, v))


if __name__ == "__main__":
    sys.exit(main())
