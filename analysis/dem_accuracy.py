"""Speed against error of the scaled-down DEM, and the contact-model check (issue 5).

Usage::

    python analysis/dem_accuracy.py [--out DIR] [--scene demo] [--budget SECONDS] [--only FACTOR ...]
    python analysis/dem_accuracy.py --report DIR      # rebuild report.md / figures from DIR/results.json

Base scene: the bundled ``demo`` scene (460 grains, R = 4.5 d, 2 d vane,
E = 1e7 Pa, dt = 0.25 t_R).  Each variant changes ONE numerical choice; its
reference (the most accurate setting afforded) is measured in the same
invocation, so wall times share the machine's load.  Per variant: a stress
ramp (sigma_Y), then a step to sigma0 = 6 Pa held 0.04 s (log-creep slope c1)
followed by 0.2 s of triangular modulation delta = 1 Pa (eta, compared as
eta f delta).  Factors, in the order they run (the budget cuts the tail):

seed (noise level), tangential (the contact-model check: mindlin vs
linear_history), contact (granular vs gran/hertz/history), period (1.5, 3,
6 t_i), timestep (0.1 ... 0.3 t_R), vane (touching vs overlapping spheres),
polydispersity (0, 0.05, 0.15), size (R = 4.5 d vs 6.5 d), stiffness
(kappa = 1e3 ... 1e5), parallel (cost only: serial, OpenMP threads, MPI
ranks).

Writes into DIR (default ``dem_accuracy_out``): ``results.json`` (after
every variant; a re-run continues, skipping variants already there),
``report.md`` (table, noise, chosen defaults), ``deviations.png`` and
``cost.png``; the HDF5 records under ``runs/`` and a private packing cache
under ``cache/`` (preparation is timed in this invocation).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import accuracy as acc
import outputs
from vane_dem import dem, scene, storage


def variants(base: scene.Scene) -> list[acc.Variant]:
    V = acc.Variant
    ti = acc.inertial_time(base)
    f0 = base.atwood.frequency
    kap0 = acc.stiffness_number(base)
    out = [
        V("seed", f"seed {base.seed}", base.seed, {}, "own", reference=True, base=True),
        V("seed", "seed 1001", 1001, {"seed": 1001}, "own"),
        V("seed", "seed 1002", 1002, {"seed": 1002}, "own"),
        V("tangential", base.grains.tangential, 0, {}, "base", reference=True, base=True),
        *[V("tangential", law, i, {"grains.tangential": law}, "base")
          for i, law in enumerate((x for x in ("mindlin", "linear_history") if x != base.grains.tangential), 1)],
        V("contact", f"granular (hertz/material + {base.grains.tangential})", 0, {}, "base", reference=True, base=True),
        V("contact", "gran/hertz/history", 1, {"grains.pair_style": "gran/hertz/history", "grains.tangential": "mindlin"}, "base"),
        V("period", f"{1 / (f0 * ti):.2g} t_i ({f0:g} Hz)", 1 / (f0 * ti), {}, "base", base=True),
        V("period", f"{1 / (2 * f0 * ti):.2g} t_i ({2 * f0:g} Hz)", 1 / (2 * f0 * ti), {"atwood.frequency": 2 * f0}, "base"),
        V("period", f"{2 / (f0 * ti):.2g} t_i ({f0 / 2:g} Hz)", 2 / (f0 * ti), {"atwood.frequency": f0 / 2}, "base",
          reference=True),
        V("timestep", f"dt = {base.numerics.dt_fraction:g} t_R", base.numerics.dt_fraction, {}, "base", base=True),
        V("timestep", "dt = 0.1 t_R", 0.1, {"numerics.dt_fraction": 0.1}, "base", reference=True),
        V("timestep", "dt = 0.3 t_R", 0.3, {"numerics.dt_fraction": 0.3}, "base"),
        V("timestep", "dt = 0.15 t_R", 0.15, {"numerics.dt_fraction": 0.15}, "base"),
        V("vane", "touching spheres (spacing 1)", 1.0, {}, "own", base=True),
        V("vane", "overlapping spheres (spacing 0.5)", 0.5, {"vane.spacing": 0.5}, "own", reference=True),
        V("polydispersity", f"+-{base.grains.polydispersity:g} (letter)", base.grains.polydispersity, {}, "own",
          reference=True, base=True),
        V("polydispersity", "+-0.05", 0.05, {"grains.polydispersity": 0.05}, "own"),
        V("polydispersity", "monodisperse", 0.0, {"grains.polydispersity": 0.0}, "own"),
        V("size", f"R = {base.cell.R / base.grains.diameter:g} d", base.cell.R / base.grains.diameter, {}, "own",
          base=True),
        V("size", "R = 6.5 d", 6.5, {"cell.R": "6.5 d", "grains.fill_height": "7 d"}, "own", reference=True),
        V("stiffness", f"kappa = {kap0:.3g} (E = {base.grains.youngs_modulus:.3g} Pa)", kap0, {}, "own", base=True),
        V("stiffness", "kappa = 1e3", 1e3, {"grains.youngs_modulus": acc.youngs_for_stiffness(base, 1e3)}, "own"),
        V("stiffness", "kappa = 1e5", 1e5, {"grains.youngs_modulus": acc.youngs_for_stiffness(base, 1e5)}, "own",
          reference=True),
        V("stiffness", "kappa = 3e4", 3e4, {"grains.youngs_modulus": acc.youngs_for_stiffness(base, 3e4)}, "own"),
    ]
    hh = {"grains.pair_style": "gran/hertz/history", "grains.tangential": "mindlin"}
    out += [
        V("parallel", "granular, 1 rank", 0, {}, "base", cost_only=True),
        V("parallel", "granular, 2 MPI ranks", 1, {}, "base", ranks=2, cost_only=True),
        V("parallel", "gran/hertz/history, 1 rank", 2, hh, "base", cost_only=True),
        V("parallel", "gran/hertz/history/omp, 1 thread", 3, {**hh, "numerics.omp_threads": 1}, "base", cost_only=True),
        V("parallel", "gran/hertz/history/omp, 2 threads", 4, {**hh, "numerics.omp_threads": 2}, "base", cost_only=True),
        V("parallel", "gran/hertz/history, 2 MPI ranks", 5, hh, "base", ranks=2, cost_only=True),
    ]
    return out


# --------------------------------------------------------------------------
# MPI launcher: a child process runs dem.run on every rank


def _mpi_runner(ranks: int, base_name: str, overrides: dict):
    mpiexec = Path(sys.executable).parent / "mpiexec"

    def run(sc: scene.Scene, out: Path, packing) -> None:
        spec = {"scene": sc.to_dict(), "name": sc.name, "data": str(packing.data_file), "stats": packing.stats,
                "key": packing.key}
        with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as fh:
            fh.write(storage.to_json(spec))
        try:
            subprocess.run([str(mpiexec), "-n", str(ranks), sys.executable, __file__, "--child", fh.name, str(out)],
                           check=True, env=os.environ.copy())
        finally:
            os.unlink(fh.name)

    return run


def _child(spec_path: str, out: str) -> None:
    spec = json.loads(Path(spec_path).read_text())
    raw = spec["scene"]
    for sec in raw.values():
        if isinstance(sec, dict):
            for k, v in list(sec.items()):
                if v in ("inf", "-inf"):
                    sec[k] = float(v)
    raw["grains"]["fill_height"] = None
    raw["atwood"]["mass"] = None
    sc = scene.build_scene(raw, name=spec["name"])
    pk = dem.Packing(spec["key"], Path(spec["data"]), spec["stats"])
    dem.run(sc, out, packing=pk, overwrite=True)


# --------------------------------------------------------------------------


def run_all(out: Path, scene_name: str, budget: float, only: list[str] | None) -> None:
    out.mkdir(parents=True, exist_ok=True)
    os.environ["VANE_DEM_CACHE"] = str(out / "cache")
    (out / "runs").mkdir(exist_ok=True)
    base = scene.load_scene(scene_name)
    probe = acc.Probe()
    res_path = out / "results.json"
    results = json.loads(res_path.read_text())["results"] if res_path.exists() else []
    done = {r["name"] for r in results}
    t_start = time.perf_counter()
    packings: dict[str, tuple[dem.Packing, float]] = {}
    memo: dict[str, dict] = {}  # identical scene + packing + layout: measured once per invocation

    def packing_for(sc):
        key = scene.packing_key(sc)
        if key not in packings:
            t0 = time.perf_counter()
            pk = dem.prepare(sc)
            packings[key] = (pk, time.perf_counter() - t0)
        return packings[key]

    for v in variants(base):
        if v.name in done or (only and v.factor not in only):
            continue
        spent = time.perf_counter() - t_start
        if spent > budget:
            print(f"budget of {budget:.0f} s spent: skipping {v.name}", flush=True)
            continue
        sc = acc.variant_scene(base, v)
        pk, t_prep = packing_for(sc if v.packing == "own" else base)
        runner = _mpi_runner(v.ranks, scene_name, dict(v.overrides)) if v.ranks > 1 else None
        mkey = json.dumps([sc.to_dict(), pk.key, v.ranks, v.cost_only], sort_keys=True, default=str)
        print(f"[{spent:6.0f} s] {v.name} ...", flush=True)
        if mkey in memo:
            res = {**memo[mkey], "same_run_as": memo[mkey]["name"]}
        elif v.cost_only:
            res = acc.measure_cost(sc, pk, out / "runs", probe, tag=v.name, runner=runner)
        else:
            res = acc.measure(sc, pk, out / "runs", probe, tag=v.name, runner=runner)
        memo.setdefault(mkey, {**res, "name": v.name})
        res.pop("name", None)
        res["prep_wall"] = t_prep if v.packing == "own" else 0.0
        res["kappa"] = acc.stiffness_number(sc)
        res["period_over_ti"] = 1.0 / (sc.atwood.frequency * acc.inertial_time(sc))
        res["dt_over_tR"] = sc.numerics.dt_fraction
        results.append(acc.result_record(v, res))
        storage.write_json(res_path, acc.jsonable({"scene": scene_name, "probe": acc.asdict(probe), "results": results}))
        print(f"    wall {res['wall']:.1f} s  sigma_Y {res.get('sigma_Y', float('nan')):.4g}  "
              f"c1 {res.get('c1', float('nan')):.3g}  eta {res.get('eta', float('nan')):.3g}  "
              f"ms/step {res.get('ms_per_step', float('nan')):.3f}  {res.get('errors') or ''}", flush=True)
    report(out)


def _figures(out: Path, rows, noise) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    facs = [f for f in dict.fromkeys(r["factor"] for r in rows) if f != "seed"]
    if not facs:
        return
    fig, axes = plt.subplots(1, len(facs), figsize=(2.6 * len(facs), 3.2), sharey=True, squeeze=False)
    for ax, fac in zip(axes[0], facs):
        rs = [r for r in rows if r["factor"] == fac]
        xs = range(len(rs))
        for q, m in zip(acc.QUANTITIES, ("o", "s", "^")):
            ax.plot(xs, [100 * acc.as_number(r[f"dev_{q}"]) for r in rs], m,
                    label=acc.QUANTITY_LABEL[q])
        ax.axhspan(-5, 5, color="0.85", zorder=0)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xticks(list(xs))
        ax.set_xticklabels([r["label"][:18] + (" (ref)" if r["reference"] else "") for r in rs], rotation=60,
                           ha="right", fontsize=6)
        ax.set_title(fac, fontsize=8)
    axes[0][0].set_ylabel("deviation from reference (%)")
    axes[0][0].legend(fontsize=6)
    fig.tight_layout()
    storage.save_figure(fig, out / "deviations.png", dpi=130)
    plt.close(fig)


def _cost_figure(out: Path, results) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rs = [r for r in results if math.isfinite(acc.as_number(r.get("ms_per_step")))]
    if not rs:
        return
    fig, ax = plt.subplots(figsize=(6, 0.22 * len(rs) + 1))
    ax.barh(range(len(rs)), [r["ms_per_step"] for r in rs], color=["C1" if r.get("cost_only") else "C0" for r in rs])
    ax.set_yticks(range(len(rs)))
    ax.set_yticklabels([f"{r['factor']}: {r['label']}"[:48] for r in rs], fontsize=6)
    ax.set_xlabel("wall ms per step (this machine, shared)")
    ax.invert_yaxis()
    fig.tight_layout()
    storage.save_figure(fig, out / "cost.png", dpi=130)
    plt.close(fig)


def report(out: Path) -> str:
    data = json.loads((out / "results.json").read_text())
    results = data["results"]
    noise = acc.noise_levels(results)
    rows = acc.comparison_table(results, noise=noise)
    defaults = acc.choose_defaults(rows)
    cost = [r for r in results if r.get("cost_only")]
    lines = [f"# DEM accuracy sweep ({data['scene']} scene)", "",
             f"Probe: {json.dumps(data['probe'])}", "",
             "Deviations from each factor's reference (same invocation); marks: `~` beyond 5 % but within "
             "2 sqrt(2) x seed noise (not resolvable), `!` off, `?` not measured.", "",
             acc.markdown_table(rows), "",
             "Seed noise (relative std over replicas, n = %d): " % noise["n_replicas"]
             + ", ".join(f"{q} {100 * noise[q]:.1f} %" if math.isfinite(noise[q]) else f"{q} -" for q in acc.QUANTITIES),
             "", "## Chosen defaults (cheapest within 5 % of the reference)", ""]
    for fac, d in defaults.items():
        if fac == "seed":
            continue
        if d["verdict"] == "ref":
            why = "reference kept: no cheaper setting within 5 % or within noise"
        elif d["resolved"]:
            why = "within 5 % on all three quantities"
        else:
            why = "not resolvable at 5 %: deviations beyond 5 % but within the seed noise"
        lines.append(f"- {fac}: **{d['label']}** ({why}; speed-up {acc.format_value(d['speedup'], '.2f')} vs reference)")
    if cost:
        lines += ["", "## Cost of the contact formulation and of the parallel layout (short hold)", "",
                  "| layout | ms / step | ns / atom-step | wall (s) |", "|---|---|---|---|"]
        for r in cost:
            lines.append(f"| {r['label']} | {acc.format_value(r['ms_per_step'], '.3f')} | {acc.format_value(r['ns_per_atom_step'], '.0f')} "
                         f"| {acc.format_value(r['wall'], '.1f')} |")
    tang = [r for r in results if r["factor"] == "tangential"]
    if tang:
        lines += ["", "## Contact-model check: drift under modulation", "",
                  "| tangential | gamma_dot_inf (1/s) | 95 % CI | eta (Pa s) | resolved |", "|---|---|---|---|---|"]
        for r in tang:
            d = r.get("drift", {})
            ci = d.get("ci", [math.nan, math.nan])
            lines.append(f"| {r['label']} | {acc.format_value(d.get('gamma_dot_inf'))} | [{acc.format_value(ci[0])}, {acc.format_value(ci[1])}] "
                         f"| {acc.format_value(r.get('eta'))} | {d.get('resolved')} |")
    text = "\n".join(lines) + "\n"
    storage.write_text(out / "report.md", text)
    storage.write_json(out / "table.json", acc.jsonable({"rows": rows, "noise": noise, "defaults": defaults}))
    _figures(out, rows, noise)
    _cost_figure(out, results)
    print(text)
    return text


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="dem_accuracy_out")
    p.add_argument("--scene", default="demo")
    p.add_argument("--budget", type=float, default=1500.0, help="stop starting variants after this many wall s")
    p.add_argument("--only", nargs="*", help="factors to run")
    p.add_argument("--report", metavar="DIR", help="rebuild the report from DIR/results.json")
    p.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    a = p.parse_args()
    if a.child:
        _child(*a.child)
    elif a.report:
        report(Path(a.report))
    else:
        run_all(Path(a.out), a.scene, a.budget, a.only)
        outputs.write_statepoint(Path(a.out), vars(a), a.scene)


if __name__ == "__main__":
    main()
