"""The study's products: summary.json, study.h5, report.md, figures and per-run CSVs.

Everything is written through :mod:`vane_dem.storage` (atomic).  Figures:

* ``fig2_strain.png`` -- strain versus time at each sigma0, the creep hold and
  the modulated runs, modulation shaded (the letter's Fig. 2);
* ``fig3_rate.png`` -- gamma_dot_inf versus R_sigma = 2 omega delta / pi with
  a weighted straight line per sigma0 (Fig. 3), and its inset
  eta* = eta / sqrt(1 - sigma0^2/sigma_D^2) versus R_sigma with the
  secular-drift prediction;
* ``fig_fit.png`` -- every fitted record with the fitted model drawn over it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__, storage
from ..analysis import fit
from ..fluidity import theory

CSV_UNITS = {"time": "s", "torque": "N m", "angle": "rad", "shear_stress": "Pa", "shear_strain": "1",
             "shear_rate": "1/s"}


def _fmt(v: dict | None, digits: int = 3) -> str:
    if not v or v.get("value") is None:
        return f"n/a ({v.get('reason', 'not determined')})" if v else "n/a"
    s = f"{v['value']:.{digits}g}"
    if v.get("stderr") is not None:
        s += f" ± {v['stderr']:.2g}"
    return s + (f" {v['units']}" if v.get("units") not in (None, "1") else "")


def _g(x, d=3):
    return "—" if x is None else f"{x:.{d}g}"


def _json_point(p: dict) -> dict:
    keep = ("name", "sigma0", "delta", "freq", "waveform", "R_sigma", "status", "sigma_dot_rms", "delta_recorded",
            "gamma_dot_inf", "gamma_dot_inf_stderr", "gamma_dot_inf_ci", "resolved", "linear", "resolution",
            "eta_dem", "eta_dem_stderr", "eta_dem_ci", "eta_dem_lower_bound", "eta_dem_reason", "eta_pred",
            "eta_pred_stderr", "eta_pred_reason", "gamma_dot_inf_pred", "regime_pred", "ratio", "ratio_stderr",
            "ratio_reason", "eta_star", "creep_baseline", "note", "reason", "drift")
    out = {k: p[k] for k in keep if k in p}
    for k in ("gamma_dot_inf", "gamma_dot_inf_ci", "eta_dem", "eta_pred", "ratio"):
        out.setdefault(k, None)
    if out["ratio"] is None and "ratio_reason" not in out:
        out["ratio_reason"] = p.get("reason") or p.get("eta_dem_reason") or "not determined"
    out["units"] = {"sigma0": "Pa", "delta": "Pa", "freq": "Hz", "R_sigma": "Pa/s", "gamma_dot_inf": "1/s",
                    "eta_dem": "Pa s", "eta_pred": "Pa s", "ratio": "1", "sigma_dot_rms": "Pa/s"}
    return out


def _finite_or_none(obj: Any) -> Any:
    """Belt and braces: any non-finite float left becomes None (JSON never holds NaN)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, (np.floating,)):
        return float(obj) if np.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_or_none(v) for v in obj]
    return obj


def build_summary(sc, spec, res: dict) -> dict:
    """The plain-data summary (summary.json)."""
    fres: fit.FitResult | None = res.get("fit")
    summary = {
        "layout": "vane_dem_study_summary", "layout_version": "1.0", "vane_dem": __version__,
        "scene": sc.name, "units_system": "SI",
        "sigma_Y": res["sigma_Y"], "sigma_D": res["sigma_D"], "G": res["G"], "a": res["a"], "r": res["r"],
        "points": [_json_point(p) for p in res["points"]],
        "creep": res["creep"],
        "fig3_lines": res["fig3_lines"],
        "fit": None if fres is None else {
            "method": "scipy least_squares (trf, x_scale='jac', analytic-structure Jacobian: central differences "
                      "with the history sampled once per record and all initial fluidities of a record sharing one "
                      "propagator) in (ln G, ln a, ln sigma_D, ln f0 per sigma0); r = a (G/sigma_D)^2; strain offset "
                      "per record projected out; model driven by the applied stress (drive law on a grid 2x finer "
                      "than the record, checked equal to the recorded sigma at the samples); the first fit_skip after "
                      "the load (inertial ringing, outside the model) left out; several starts, lowest cost kept",
            "success": fres.success, "converged": fres.success, "message": fres.message, "nfev": fres.nfev,
            "njev": fres.njev, "wall_s": fres.wall_s,
            "n_starts": fres.n_starts, "nfev_all_starts": fres.nfev_all_starts,
            "wall_s_all_starts": fres.wall_s_all_starts,
            "analysis_fit_wall_s": res.get("fit_wall_s"),
            "n_samples": fres.n_samples, "dof": fres.dof, "chi2_red": fres.chi2_red,
            "stderr_inflation": fres.inflation, "residual_lag1_correlation": fres.rho_lag1,
            "f0": fres.f0, "f0_groups": fres.f0_groups, "rms_residual": fres.rms_residual,
            "noise_scale": fres.noise_scale, "start": res.get("fit_start"),
            "cov_log": fres.cov_log.tolist(),
            "corr_ln_G_a_r": np.asarray(fres.corr_G_a_r).tolist(),
            "corr_ln_G_a_sigmaD": np.asarray(fres.corr_G_a_sigmaD).tolist(),
            "cond_corr": fres.cond_corr,
            "local_minima": [m.as_dict() for m in fres.local_minima],
        },
        "fit_error": res.get("fit_error"),
        "study": spec.as_dict(),
        "runs": {k: {"reused": v.get("reused"), "ok": v.get("ok"), "wall_s": v.get("wall_s"), "error": v.get("error")}
                 for k, v in res.get("info", {}).items()},
        "timing": res.get("timing", {}),
    }
    rea = [{k: v for k, v in e.items() if not k.startswith("_")} for e in res.get("rearrangements") or []]
    for e in rea:
        if e.get("status") == "complete":
            e["maps_figure"] = f"fig_events_{e['name']}.png"
    summary["rearrangements"] = rea
    n_unres = sum(1 for p in res["points"] if p.get("status") == "complete" and not p.get("resolved"))
    summary["unresolved_points"] = n_unres
    return _finite_or_none(summary)


# --------------------------------------------------------------------------
# figures


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def fig_strain(res: dict, spec, path: Path) -> Path:
    plt = _plt()
    s0s = list(spec.sigma0)
    fig, axes = plt.subplots(1, len(s0s), figsize=(4.2 * len(s0s), 3.4), squeeze=False)
    recs = res["records"]
    for ax, s0 in zip(axes[0], s0s):
        t_m = None
        for r in res["runs"]:
            if r.sigma0 != s0 or r.name not in recs or r.role == "ramp":
                continue
            rec = recs[r.name]
            if r.role == "creep":
                ax.plot(rec["time"], rec["gamma"], color="tab:red", lw=1.2, label="hold (no modulation)")
            else:
                ax.plot(rec["time"], rec["gamma"], lw=0.8, label=f"δ={r.delta:g} Pa, f={r.freq:g} Hz")
                t_m = r.scene.ramp_time + spec.t_w
        if t_m is not None:
            ax.axvspan(t_m, t_m + spec.modulation_time, color="0.9", zorder=0)
        ax.set_title(f"σ0 = {s0:g} Pa")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("γ")
        ax.legend(fontsize=7)
    fig.tight_layout()
    storage.save_figure(fig, path, dpi=120)
    plt.close(fig)
    return path


def fig_rate(res: dict, spec, path: Path) -> Path:
    plt = _plt()
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(9, 3.6))
    sD = res["sigma_D"]["value"]
    G = res["G"]["value"]
    for i, s0 in enumerate(spec.sigma0):
        c = f"C{i}"
        ps = [p for p in res["points"] if p["sigma0"] == s0 and p.get("status") == "complete"]
        if not ps:
            continue
        x = np.array([p["R_sigma"] for p in ps])
        y = np.array([p["gamma_dot_inf"] for p in ps])
        lo = np.array([p["gamma_dot_inf_ci"][0] for p in ps])
        hi = np.array([p["gamma_dot_inf_ci"][1] for p in ps])
        res_ = np.array([bool(p["resolved"]) for p in ps])
        ax.errorbar(x, y, yerr=[y - lo, hi - y], fmt="none", ecolor=c, capsize=3)
        ax.plot(x[res_], y[res_], "o", color=c, label=f"σ0 = {s0:g} Pa")
        ax.plot(x[~res_], y[~res_], "o", mfc="none", color=c, label=f"σ0 = {s0:g} Pa (unresolved)" if (~res_).any() else None)
        line = res["fig3_lines"].get(f"{s0:g}")
        if line:
            xx = np.linspace(0, x.max() * 1.1, 20)
            ax.plot(xx, line["slope"] * xx + line["intercept"], "-", color=c, lw=1)
        for p in ps:
            if p.get("eta_star") is not None:
                ax2.plot(p["R_sigma"], p["eta_star"], "o", color=c)
        if G and sD:
            xx = np.linspace(max(x.min() * 0.8, 1e-12), x.max() * 1.2, 50)
            pr = [p.get("gamma_dot_inf_pred") for p in ps]
            if all(v is not None for v in pr):
                ax.plot(x, pr, "x", color=c, ms=7, label=f"model, σ0 = {s0:g} Pa")
    if G and sD:
        allx = np.array([p["R_sigma"] for p in res["points"]])
        xx = np.linspace(allx.min() * 0.8, allx.max() * 1.2, 50)
        # eta* = G sigma_D / Sigma_dot with Sigma_dot = R_sigma for a triangle, pi R_sigma / (2 sqrt 2) for a sine
        fac = 1.0 if spec and res["points"] and res["points"][0].get("waveform") == "triangle" else math.pi / (2 * math.sqrt(2))
        ax2.plot(xx, G * sD / (fac * xx), "k--", lw=1, label="secular drift, fitted G, σ_D")
        ax2.legend(fontsize=7)
    ax.axhline(0, color="0.6", lw=0.5)
    ax.set_xlabel("R_σ = 2ωδ/π (Pa/s)")
    ax.set_ylabel("γ̇∞ (1/s)")
    ax.legend(fontsize=7)
    ax.set_title("Fig. 3: mean strain rate")
    ax2.set_xlabel("R_σ (Pa/s)")
    ax2.set_ylabel("η* = η / sqrt(1 - σ0²/σ_D²) (Pa s)")
    ax2.set_title("inset: normalised viscosity")
    ax2.set_xscale("log")
    ax2.set_yscale("log")
    fig.tight_layout()
    storage.save_figure(fig, path, dpi=120)
    plt.close(fig)
    return path


def fig_fit(res: dict, path: Path) -> Path:
    plt = _plt()
    frecs = res.get("fit_records") or []
    fres = res.get("fit")
    n = max(1, len(frecs))
    cols = min(4, n)
    rows = int(math.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.3 * cols, 2.6 * rows), squeeze=False)
    for ax in axes.flat[n:]:
        ax.axis("off")
    for ax, fr in zip(axes.flat, frecs):
        ax.plot(fr.t, fr.gamma, color="0.5", lw=0.8, label="DEM")
        if fres is not None:
            t, gm = fit.fitted_curve(fres, fr)
            ax.plot(t, gm, color="tab:blue", lw=0.8, label="fit")
        ax.set_title(fr.name, fontsize=8)
        ax.tick_params(labelsize=7)
    axes.flat[0].legend(fontsize=7)
    fig.tight_layout()
    storage.save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------
# study.h5 and the report


def _tree(sc, spec, res: dict, summary: dict) -> dict:
    tree: dict[str, Any] = {"spec": {"@attrs": {"scene": sc.to_dict(), "study": spec.as_dict()}},
                            "summary": {"@attrs": {"json": storage.to_json(summary, indent=None)}}}
    runs: dict[str, Any] = {}
    for r in res["runs"]:
        rec = res["records"].get(r.name)
        node: dict[str, Any] = {"@attrs": {"role": r.role, "sigma0": r.sigma0, "delta": r.delta, "freq": r.freq,
                                           "status": rec.status if rec else "missing or incomplete"}}
        if rec is not None:
            node["timeseries"] = {k: (v, rec.units[k]) for k, v in rec.timeseries.items()}
            node["meta"] = {"@attrs": rec.meta}
        runs[r.name] = node
    tree["runs"] = runs
    pts = res["points"]
    cols = {"sigma0": "Pa", "delta": "Pa", "freq": "Hz", "R_sigma": "Pa/s", "gamma_dot_inf": "1/s",
            "gamma_dot_inf_stderr": "1/s", "eta_dem": "Pa s", "eta_pred": "Pa s", "ratio": "1"}
    pnode: dict[str, Any] = {k: (np.array([np.nan if p.get(k) is None else p[k] for p in pts], dtype=float), u)
                             for k, u in cols.items()}
    pnode["ci_lo"] = (np.array([p["gamma_dot_inf_ci"][0] if p.get("gamma_dot_inf_ci") else np.nan for p in pts]), "1/s")
    pnode["ci_hi"] = (np.array([p["gamma_dot_inf_ci"][1] if p.get("gamma_dot_inf_ci") else np.nan for p in pts]), "1/s")
    pnode["@attrs"] = {"names": [p["name"] for p in pts],
                       "null_reason": {p["name"]: p.get("ratio_reason") for p in pts if p.get("ratio") is None}}
    tree["analysis"] = {"points": pnode}
    fres = res.get("fit")
    if fres is not None:
        fnode: dict[str, Any] = {"@attrs": {"G": fres.G, "a": fres.a, "r": fres.r, "sigma_D": fres.sigma_D,
                                            **{f"{k}_stderr": v for k, v in fres.stderr.items()},
                                            "units": {"G": "Pa", "a": "1", "r": "1", "sigma_D": "Pa"},
                                            "f0": fres.f0, "success": int(fres.success), "message": fres.message}}
        fnode["cov_log"] = (fres.cov_log, "1")
        curves = {}
        for fr in res.get("fit_records") or []:
            t, gm = fit.fitted_curve(fres, fr)
            curves[fr.name] = {"time": (t, "s"), "gamma_model": (gm, "1")}
        fnode["curves"] = curves
        tree["fit"] = fnode
    return tree


def write_csvs(res: dict, out: Path) -> list[Path]:
    paths = []
    for name, rec in res["records"].items():
        cols = {"time": rec["time"], "torque": rec["torque_applied"], "angle": rec["alpha"],
                "shear_stress": rec["sigma"], "shear_strain": rec["gamma"], "shear_rate": rec["gamma_dot"]}
        paths.append(storage.write_csv(out / "csv" / f"{name}.csv", cols, CSV_UNITS))
    return paths


def _fit_section(f: dict, summary: dict) -> list[str]:
    """The fluidity fit: how it ran, how well conditioned it is, whether the model describes the records."""
    L = []
    st = f.get("start") or {}
    L.append(f"Fit: {f['n_samples']} strain samples from {len(f['f0'])} records (creep holds and modulated runs "
             f"together), from {st.get('fit_skip_s', 0):g} s after the load on; converged: **{f['converged']}** "
             f"({f['message']}); best start {f['nfev']} evaluations, {f.get('n_starts', 1)} starts "
             f"{f.get('nfev_all_starts')} evaluations in {_g(f.get('wall_s_all_starts'), 2)} s. One initial "
             "fluidity per σ0 (the runs at one σ0 are loaded alike and agree until the modulation starts). "
             f"Standard errors from the Jacobian and the residual scale, inflated ×{f['stderr_inflation']:.2g} for "
             f"the residuals' lag-1 correlation {f['residual_lag1_correlation']:.2f}. The errors are statistical "
             "only: they do not cover the model's own inadequacy for this DEM.")
    L.append("")
    L.append("The first part of each hold is left out because a step load rings the vane and the packing "
             "(inertia, elastic waves) for a few ms, and the fluidity model has no inertia: fitted through it, "
             "that transient dominates the residuals and G, a and r become degenerate (G·a ≈ const).")
    L.append("")
    cr = f.get("corr_ln_G_a_r")
    if cr:
        L.append("Correlation matrix of the fitted (ln G, ln a, ln r) "
                 f"(condition number {_g((f.get('cond_corr') or {}).get('G_a_r'), 3)}; in (ln G, ln a, ln σ_D) "
                 f"{_g((f.get('cond_corr') or {}).get('G_a_sigmaD'), 3)}):")
        L.append("")
        L.append("| | ln G | ln a | ln r |")
        L.append("|---|---|---|---|")
        for name, row in zip(("ln G", "ln a", "ln r"), cr):
            L.append(f"| {name} | " + " | ".join(f"{v:+.3f}" for v in row) + " |")
        L.append("")
        pairs = []
        for names, c in ((("ln G", "ln a", "ln r"), cr), (("ln G", "ln a", "ln σ_D"), f.get("corr_ln_G_a_sigmaD"))):
            if c:
                pairs += [(abs(c[i][j]), c[i][j], names[i], names[j]) for i in range(3) for j in range(i + 1, 3)]
        _, worst, n1, n2 = max(pairs)
        cond = max([math.inf if v is None else v for v in (f.get("cond_corr") or {}).values()] or [0.0])
        if abs(worst) > 0.95 or cond > 1e3:
            L.append(f"**Identifiability.** The largest parameter correlation is {worst:+.4f} ({n1}, {n2}) and the "
                     f"condition number of the correlation matrix reaches {cond:.2g}: the records constrain a "
                     "combination of the parameters much better than each one; the individual standard errors are "
                     "those of a nearly degenerate fit.")
            L.append("")
    mins = f.get("local_minima") or []
    if len(mins) > 1:
        L.append("The cost has several minima (each a converged fit from a different start); the lowest is kept:")
        L.append("")
        L.append("| G (Pa) | a | r | σ_D (Pa) | cost | reduced χ² | converged |")
        L.append("|---|---|---|---|---|---|---|")
        for m in mins:
            se = m.get("stderr") or {}
            L.append(f"| {m['G']:.3g} ± {_g(se.get('G'), 2)} | {m['a']:.3g} ± {_g(se.get('a'), 2)} | "
                     f"{m['r']:.3g} ± {_g(se.get('r'), 2)} | {m['sigma_D']:.3g} ± {_g(se.get('sigma_D'), 2)} | "
                     f"{m['cost']:.4g} | {m['chi2_red']:.3g} | {m['converged']} |")
        L.append("")
    G0 = st.get("G0")
    G = (summary.get("G") or {}).get("value")
    if G0 and G and (G / G0 > 2.0 or G0 / G > 2.0):
        L.append(f"**Modulus.** The fitted G = {G:.3g} Pa differs from the elastic modulus of the in-phase response "
                 f"to the modulation, {G0:.3g} Pa, by a factor {max(G / G0, G0 / G):.2g}: the best fit buys the drift "
                 "at the expense of the elastic response, so one parameter set of the simple model does not "
                 "describe both in this DEM.")
        L.append("")
    chi2 = f.get("chi2_red")
    if chi2 is not None:
        noise = f.get("noise_scale") or {}
        per = ", ".join(f"{k} {v / noise[k]:.2g}" if noise.get(k) else f"{k} {v:.2g}"
                        for k, v in (f.get("rms_residual") or {}).items())
        verdict = ("the model describes the records to within their noise" if chi2 < 2 else
                   "the model does **not** describe the DEM records to within their noise (a systematic mismatch, "
                   "not noise)")
        L.append(f"**Adequacy.** Reduced χ² = {chi2:.3g}: {verdict}. RMS residual per record in units of its "
                 f"sample noise: {per}.")
        L.append("")
    return L


def render_markdown(sc, spec, res: dict, summary: dict) -> str:
    L = [f"# vane_dem study: scene `{sc.name}`", ""]
    L.append("Granular vane rheometer driven as an Atwood machine (LAMMPS DEM, "
             f"{sc.n_grains} grains), compared with the secular-drift scenario of the fluidity model.")
    L.append("")
    L.append("## Parameters (value ± standard error)")
    L.append("")
    L.append("| quantity | value | how |")
    L.append("|---|---|---|")
    L.append(f"| σ_Y (static threshold) | {_fmt(summary['sigma_Y'], 4)} | {summary['sigma_Y'].get('method', '')} |")
    L.append(f"| G | {_fmt(summary['G'])} | fluidity fit |")
    L.append(f"| a | {_fmt(summary['a'])} | fluidity fit |")
    L.append(f"| r | {_fmt(summary['r'])} | fluidity fit |")
    L.append(f"| σ_D = G sqrt(a/r) | {_fmt(summary['sigma_D'])} | fluidity fit |")
    L.append("")
    f = summary.get("fit")
    if f:
        L.extend(_fit_section(f, summary))
    elif summary.get("fit_error"):
        L.append(f"Fit failed: {summary['fit_error']}")
    L.append("")
    L.append("## Creep holds (no modulation)")
    L.append("")
    L.append("| σ0 (Pa) | log-creep coefficient dγ/d ln t | R² log law | R² straight line | γ at end |")
    L.append("|---|---|---|---|---|")
    for c in summary["creep"]:
        lc = c["log_creep"]
        L.append(f"| {c['sigma0']:g} | {_g(lc['c1'])} ± {_g(lc['c1_stderr'], 2)} | {_g(lc['r2_log'])} | "
                 f"{_g(lc['r2_lin'])} | {_g(c['gamma_end'])} |")
    L.append("")
    L.append("## Modulated points")
    L.append("")
    L.append("γ̇∞ is the slope of the per-period mean strain over the automatically detected linear-creep window; "
             "the interval is a 95 % circular-block-bootstrap interval over whole periods. η_DEM = σ0/γ̇∞; "
             "η_pred = G/f* with the fitted G, σ_D and the RMS stress rate of the recorded modulation.")
    L.append("")
    L.append("| σ0 (Pa) | δ (Pa) | f (Hz) | R_σ (Pa/s) | γ̇∞ (1/s) | 95 % CI | hold alone (1/s) | η_DEM (Pa s) | η_pred (Pa s) | ratio |")
    L.append("|---|---|---|---|---|---|---|---|---|---|")
    for p in summary["points"]:
        if p.get("status") != "complete":
            L.append(f"| {p['sigma0']:g} | {p['delta']:g} | {p['freq']:g} | {p['R_sigma']:.3g} | {p.get('reason', 'failed')} | | | | | |")
            continue
        ci = p["gamma_dot_inf_ci"]
        base = p.get("creep_baseline")
        eta_d = (f"{p['eta_dem']:.3g} ± {p['eta_dem_stderr']:.2g}" if p.get("eta_dem") is not None else
                 ("> " + f"{p['eta_dem_lower_bound']:.3g}" if p.get("eta_dem_lower_bound") else "unresolved"))
        eta_p = (f"{p['eta_pred']:.3g} ± {p['eta_pred_stderr']:.2g}" if p.get("eta_pred") is not None and p.get("eta_pred_stderr") is not None
                 else _g(p.get("eta_pred")) if p.get("eta_pred") is not None else "flow" if p.get("regime_pred") == "flow" else "—")
        ratio = f"{p['ratio']:.3g} ± {p['ratio_stderr']:.2g}" if p.get("ratio") is not None else "—"
        L.append(f"| {p['sigma0']:g} | {p['delta']:g} | {p['freq']:g} | {p['R_sigma']:.3g} | "
                 f"{p['gamma_dot_inf']:.3g} ± {p['gamma_dot_inf_stderr']:.2g} | [{ci[0]:.3g}, {ci[1]:.3g}] | "
                 f"{_g(base['gamma_dot']) if base else '—'} | {eta_d} | {eta_p} | {ratio} |")
    L.append("")
    unres = [p for p in summary["points"] if p.get("status") == "complete" and not p.get("resolved")]
    if unres:
        L.append("**Resolution.** " + " ".join(
            f"At σ0 = {p['sigma0']:g} Pa, δ = {p['delta']:g} Pa, f = {p['freq']:g} Hz the measured drift "
            f"{p['gamma_dot_inf']:.3g} 1/s is below what the run length can resolve (±{p['resolution']:.2g} 1/s): "
            "no viscosity is given for it." for p in unres))
    else:
        L.append("**Resolution.** Every measured drift is resolved: each 95 % interval excludes zero.")
    L.append("")
    nonlin = [p for p in summary["points"] if p.get("status") == "complete" and not p.get("linear")]
    for p in nonlin:
        L.append(f"- {p['name']}: {p['note']}.")
    if nonlin:
        L.append("")
    if summary["fig3_lines"]:
        L.append("Linear fits γ̇∞ = k R_σ + c (weighted by the drift errors):")
        L.append("")
        for k, v in summary["fig3_lines"].items():
            L.append(f"- σ0 = {v['sigma0']:g} Pa: k = {v['slope']:.3g} ± {v['slope_stderr']:.2g} 1/Pa, "
                     f"c = {v['intercept']:.3g} ± {v['intercept_stderr']:.2g} 1/s")
        L.append("")
    L.append("## Figures")
    L.append("")
    L.append("![strain versus time](fig2_strain.png)")
    L.append("")
    L.append("Strain versus time (as the letter's Fig. 2): the hold without modulation (red) and the modulated runs; "
             "the modulation is shaded.")
    L.append("")
    L.append("![Fig. 3](fig3_rate.png)")
    L.append("")
    L.append("Left: γ̇∞ versus R_σ with a straight line per σ0 (open symbols: unresolved; crosses: the fitted "
             "model's prediction). Right: η* = η/sqrt(1 − σ0²/σ_D²) versus R_σ, with the secular-drift law "
             "η* = G σ_D / Σ̇ for the fitted parameters.")
    L.append("")
    L.append("![fit](fig_fit.png)")
    L.append("")
    L.append("Each record fitted (grey: DEM, blue: the fluidity model under the same stress).")
    L.append("")
    L.extend(_events_section(summary))
    L.append("## Files")
    L.append("")
    L.append("`study.h5` (all runs and fits, layout in `vane_dem.storage`), `summary.json`, `runs/*.h5` (raw records), "
             "`csv/*.csv` (time, torque, angle, shear stress, shear strain, shear rate).")
    L.append("")
    return "\n".join(L)


def fig_events(res: dict, out: Path) -> list[Path]:
    """Rearrangement figures: the event rate of every run against time (with k f(t) of the fitted model) and each run's space-time maps."""
    from ..analysis import rearrangements as rea

    entries = [e for e in res.get("rearrangements") or [] if e.get("status") == "complete"]
    if not entries:
        return []
    plt = _plt()
    paths = []
    fig, axes = plt.subplots(len(entries), 1, figsize=(7, 1.9 * len(entries) + 0.6), squeeze=False, sharex=True)
    for ax, e in zip(axes[:, 0], entries):
        ax.plot(e["times"], e["rate"], ".-", lw=0.8, color="0.3", label="event rate (DEM)")
        c = e.get("correlation")
        fl = e.get("fluidity")
        if c and fl and c.get("k"):
            ax.plot(fl["times"], np.asarray(fl["f"]) / c["k"], color="tab:blue", lw=0.8,
                    label=f"f(t) / k, fitted model (r = {c['pearson_r']:.2f})")
        ax.set_ylabel("m⁻³ s⁻¹", fontsize=7)
        ax.set_title(e["name"], fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6)
    axes[-1, 0].set_xlabel("t (s)")
    fig.tight_layout()
    storage.save_figure(fig, out / "fig_events_rate.png", dpi=110)
    plt.close(fig)
    paths.append(out / "fig_events_rate.png")
    for e in entries:
        paths.append(rea.plot_event_maps(e["_results"], out / f"fig_events_{e['name']}.png", title=e["name"]))
    return paths


def _events_section(summary: dict) -> list[str]:
    rea = summary.get("rearrangements") or []
    if not rea:
        return []
    st = summary.get("study") or {}
    L = ["## Rearrangements", ""]
    L.append("D2min events (threshold "
             f"{st.get('events_threshold', 0.05):g} d², window {st.get('events_lag', 2)} dump frames) in the "
             "annulus R0 < r < R over the whole bed, from each run's grain dump; f(t) is the fitted model integrated "
             "under the run's recorded stress from the fit window's start with its fitted initial fluidity; "
             "k is the constant of f = k × rate (least squares through the origin, standard error for AR(1) "
             "residuals).")
    L.append("")
    L.append("| run | windows | events | mean rate (m⁻³ s⁻¹) | Pearson r (rate, f) | n_eff | k (m³) |")
    L.append("|---|---|---|---|---|---|---|")
    for e in rea:
        if e.get("status") != "complete":
            L.append(f"| {e['name']} | {e.get('reason', 'failed')} | | | | | |")
            continue
        a = e.get("analysis") or {}
        c = e.get("correlation")
        if c:
            k = f"{c['k']:.3g} ± {c['k_stderr']:.2g}" if c.get("k") is not None and c.get("k_stderr") is not None else "—"
            L.append(f"| {e['name']} | {a.get('n_windows')} | {_g(a.get('events_total'))} | "
                     f"{_g(a.get('mean_rate_per_m3_s'))} | {_g(c.get('pearson_r'))} | {_g(c.get('n_effective'), 2)} | {k} |")
        else:
            L.append(f"| {e['name']} | {a.get('n_windows')} | {_g(a.get('events_total'))} | "
                     f"{_g(a.get('mean_rate_per_m3_s'))} | — ({e.get('correlation_reason')}) | | |")
    L.append("")
    L.append("![event rate](fig_events_rate.png)")
    L.append("")
    L.append("Event rate against time for each run (grey) and the fitted model's fluidity divided by k (blue).")
    L.append("")
    for e in rea:
        if e.get("status") == "complete":
            L.append(f"![events {e['name']}]({e['maps_figure']})")
            L.append("")
    return L


def write_all(sc, spec, res: dict, out: Path) -> dict:
    """Write every product of a study into ``out``; return the summary."""
    out = Path(out)
    summary = build_summary(sc, spec, res)
    write_csvs(res, out)
    fig_strain(res, spec, out / "fig2_strain.png")
    fig_rate(res, spec, out / "fig3_rate.png")
    fig_fit(res, out / "fig_fit.png")
    fig_events(res, out)
    storage.write_tree(out / "study.h5", _tree(sc, spec, res, summary))
    storage.write_json(out / "summary.json", summary)
    storage.write_text(out / "report.md", render_markdown(sc, spec, res, summary))
    return summary
