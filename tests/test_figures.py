"""The study's figures: labelled axes with units, the panels and lines each should have, files that are valid.

One synthetic study (no LAMMPS, :mod:`synthetic_runner`) gives real
:class:`~vane_dem.study.StudyResults`; every figure function is drawn from it
and checked, and the products are written as PNG and SVG.
"""

import dataclasses
import math
import re
import xml.etree.ElementTree as ET
from functools import partial
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.figure import Figure

from vane_dem import cli, dem, study
from vane_dem.measure import creep, event_maps, replicas
from vane_dem.errors import InputError
from vane_dem.study.products import figure_index, figures, per_replica as products, report, run_figures
from vane_dem.study.per_replica.analyse import analyse
from vane_dem.study.per_replica.results import RunInfo
from synthetic_runner import DEMO_PLAIN, DEMO_PLAIN_SET, SyntheticRunner

# one packing at absolute stresses (the demo's own [study] is two replicas at relative ones)
OVERRIDES = {**DEMO_PLAIN, "study.sigma0": [4.0, 6.0], "study.points": [[0.5, 100.0], [1.0, 250.0]], "study.replicas": 1,
             "study.delta_fraction": False}
SET = [*DEMO_PLAIN_SET, "--set", "study.sigma0=[4.0, 6.0]", "--set", "study.points=[[0.5, 100.0], [1.0, 250.0]]",
       "--set", "study.replicas=1", "--set", "study.delta_fraction=false"]

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
#: what may stand in an axis label's brackets: SI units (a dimensionless quantity, strain, has no bracket)
UNITS = {"s", "Pa", "1/s", "Pa/s", "Pa s", "1/Pa", "mm", "m⁻³ s⁻¹", "m$^{-3}$ s$^{-1}$",
         "N m", "mN m", "µN m", "nN m", "pN m"}
STEMS = {"fig2_strain", "fig3_rate", "fig3_eta_star", "fig_creep_compliance", "fig_drift", "fig_lissajous",
         "fig_fit", "fig_sigma_D_profile", "fig_fit_residuals", "fig_torque"}


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """(results, study folder) of the synthetic study, run through ``vane-dem demo --format svg``.

    The CLI's ``run_study`` gets the synthetic runner; the results are those
    of the same records analysed again here.
    """
    out = tmp_path_factory.mktemp("figures") / "study"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(study, "run_study", partial(study.run_study, runner=SyntheticRunner()))
        assert cli.main(["demo", "--out", str(out), "--quiet", "--workers", "2", "--format", "svg", *SET]) == 0
    out = out / "replicas" / "r00"  # the one packing's figures and records
    sc, spec = study.load_study("demo", OVERRIDES)
    runs = study.plan_runs(sc, spec)
    res = analyse(sc, spec, runs, out / "runs", {r.name: RunInfo(True, True, 0.0, None) for r in runs})
    return res, out


def assert_units(ax):
    """Each axis named in words, with an SI unit in brackets or, dimensionless, none (never "[dimensionless]")."""
    for label in (ax.get_xlabel(), ax.get_ylabel()):
        assert any(len(w) >= 4 and w.isalpha() for w in label.split()), (ax.get_title(), label)
        m = re.search(r"\[([^\]]+)\]\s*$", label)
        assert (m and m.group(1) in UNITS) or "[" not in label, (ax.get_title(), label)


def assert_no_legend_over_data(fig):
    """Every legend, an axes' own or the figure's, lies outside every panel's plotting area."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw(renderer)
    legends = [*fig.legends, *(ax.get_legend() for ax in fig.axes if ax.get_legend() is not None)]
    for leg in legends:
        box = leg.get_window_extent(renderer)
        for ax in fig.axes:
            area = ax.get_window_extent(renderer)
            w = min(box.x1, area.x1) - max(box.x0, area.x0)
            h = min(box.y1, area.y1) - max(box.y0, area.y0)
            assert w <= 1 or h <= 1, (ax.get_title(), [t.get_text() for t in leg.get_texts()])


def assert_titles_in_the_letters_terms(fig):
    """No panel is titled by its run's file name (mod_s4_d0.5_f100, creep_s4): sigma0, delta and f instead."""
    for ax in fig.axes:
        assert not re.search(r"\b(mod|creep)_s[\d.]", ax.get_title()), ax.get_title()


def data_lines(ax):
    """The axes' lines other than horizontal / vertical reference lines (axhline, axvline)."""
    return [ln for ln in ax.lines if not (len(ln.get_xdata()) == 2 and ln.get_transform() != ax.transData)]


def test_every_figure_has_labelled_axes_with_units(synthetic):
    res, _ = synthetic
    drawn = 0
    for f in figure_index.FIGURES:
        stem, fig = f.stem, f.draw(res)
        if stem == "fig_events_rate":
            assert fig is None  # no run dumped grains
            continue
        assert isinstance(fig, Figure), stem
        assert fig.axes, stem
        for ax in fig.axes:
            assert_units(ax)
        assert_no_legend_over_data(fig)
        assert_titles_in_the_letters_terms(fig)
        drawn += 1
    assert drawn == len(STEMS)


def _clipped(fig) -> list[str]:
    """The axis labels and titles of ``fig`` that reach outside it once laid out and drawn (px)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig).draw()  # as a PNG save draws it: the layout engine runs
    box, out = fig.bbox, []
    for ax in fig.axes:
        for text in (ax.yaxis.label, ax.xaxis.label, ax.title):
            if not text.get_text():
                continue
            e = text.get_window_extent()
            if e.x0 < box.x0 - 0.5 or e.x1 > box.x1 + 0.5 or e.y0 < box.y0 - 0.5 or e.y1 > box.y1 + 0.5:
                out.append(text.get_text())
    return out


def test_no_figure_clips_its_labels_even_with_long_legends(synthetic):
    """Every figure's labels lie inside it, and the strain figure's with nine runs a panel too.

    (The letter's strain figure, three panels of six legend lines, clipped its y label before the figure's height
    grew with its legend; this synthetic case, two panels, did not clip even then: a guard, not the reproduction.)"""
    res, _ = synthetic
    for f in figure_index.FIGURES:
        fig = f.draw(res)
        if fig is not None:
            assert _clipped(fig) == [], f.stem
    # three more of each modulated run: the same records under other amplitudes, a legend line each
    more = [dataclasses.replace(r, delta=r.delta * (1.5 + k)) for r in res.runs if r.role == "modulated"
            for k in range(3)]
    crowded = dataclasses.replace(res, runs=(*res.runs, *more))
    fig = figures.strain_figure(crowded)
    assert len(fig.axes[0].get_legend().get_texts()) >= 7
    assert _clipped(fig) == []


def test_panel_counts(synthetic):
    res, _ = synthetic
    n_fit, n_runs = len(res.fit.records), len(res.records)
    assert n_fit == 6 and n_runs == 7  # 2 holds + 4 modulated runs fitted; the ramp too has a record
    expect = {figures.strain_figure: 2, figures.rate_figure: 2, figures.eta_star_figure: 1,
              figures.creep_compliance_figure: 1, run_figures.drift_figure: 4, run_figures.lissajous_figure: 4,
              figures.fit_figure: n_fit, figures.residuals_figure: n_fit, run_figures.torque_figure: n_runs,
              figures.sigma_D_profile_figure: 1}
    for draw, n in expect.items():
        assert len(draw(res).axes) == n, draw.__name__


def test_panels_remove_the_spare_cells():
    fig, axes = figures.panels(5, cols=3)
    assert len(axes) == 5 and fig.axes == axes


def test_drawing_into_a_given_axes_or_figure():
    fig = Figure()
    ax = fig.add_subplot()
    assert figures.one_panel(ax) == (fig, ax)
    assert figures.panels(2, fig=fig, cols=2)[0] is fig


def test_creep_compliance_is_gamma_over_sigma0_on_log_time(synthetic):
    res, _ = synthetic
    ax = figures.creep_compliance_figure(res).axes[0]
    assert ax.get_xscale() == "log"
    for c in res.creep:
        ln = next(ln for ln in ax.lines if ln.get_label() == f"σ0 = {c.sigma0:g} Pa")
        rec = res.records[c.name]
        t_load = next(r.scene.ramp_time for r in res.runs if r.name == c.name)
        sel = rec["time"] > t_load
        np.testing.assert_allclose(ln.get_xdata(), rec["time"][sel] - t_load)
        np.testing.assert_allclose(ln.get_ydata(), rec["gamma"][sel] / c.sigma0)
    assert len([ln for ln in ax.lines if ln.get_label().startswith("log law")]) == len(res.creep) == 2


def test_drift_panels_show_the_window_and_the_measured_slope(synthetic):
    res, _ = synthetic
    fig = run_figures.drift_figure(res)
    for ax, p in zip(fig.axes, [p for p in res.points if p.complete]):
        line = next(ln for ln in ax.lines if ln.get_label().startswith("fitted drift γ̇∞"))
        assert f"γ̇∞ = {p.drift.gamma_dot_inf:.3g} 1/s" in ax.get_title()  # its value, per panel
        x, y = line.get_xdata(), line.get_ydata()
        assert (x[0], x[-1]) == (p.drift.t_start, p.drift.t_end)
        assert (y[1] - y[0]) / (x[1] - x[0]) == pytest.approx(p.drift.gamma_dot_inf, rel=1e-9)
        assert len(ax.patches) == 1  # the shaded window
        means = next(ln for ln in ax.lines if ln.get_label() == "period means")
        t_m = dem.drive.modulation_start(next(r for r in res.runs if r.name == p.name).scene)
        rec = res.records[p.name]
        c, m = creep.period_means(rec["time"], rec["gamma"], t_m, 1 / p.freq, t_m + res.spec.modulation_time)
        np.testing.assert_allclose(means.get_ydata(), m - m[0])  # strain since the first period
        m = m - m[0]
        # the line is the least-squares line of the window's means: it passes through their centroid
        w = (c >= p.drift.t_start) & (c <= p.drift.t_end)
        assert np.interp(c[w].mean(), x, y) == pytest.approx(m[w].mean(), rel=1e-12)


def test_lissajous_panels_carry_the_lock_in_modulus(synthetic):
    res, _ = synthetic
    fig = run_figures.lissajous_figure(res)
    for ax, p in zip(fig.axes, [p for p in res.points if p.complete]):
        rec = res.records[p.name]
        t_m = dem.drive.modulation_start(next(r for r in res.runs if r.name == p.name).scene)
        t_end = min(t_m + res.spec.modulation_time, rec["time"][-1])
        lock = replicas.lock_in(rec["time"], rec["sigma"], rec["gamma"], p.freq,
                                t_end - run_figures.LISSAJOUS_PERIODS / p.freq, t_end)
        text = " ".join(t.get_text() for t in ax.texts)
        assert f"G′ = {lock.G_storage:.3g} Pa" in text
        # the synthetic model is Maxwell-like (fluidity in series with G): 0 < G' <= G, here near G
        assert 0.5 * SyntheticRunner().G < lock.G_storage <= SyntheticRunner().G
        loop = data_lines(ax)[0]
        assert abs(np.mean(loop.get_xdata())) < 0.2 * np.ptp(loop.get_xdata())  # trend removed: centred loop


def test_eta_star_has_a_legend_per_sigma0_and_the_point_intervals(synthetic):
    res, _ = synthetic
    ax = figures.eta_star_figure(res).axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert {f"σ0 = {s:g} Pa" for s in res.spec.sigma0} <= set(labels)
    assert len(ax.containers) == 2 and (ax.get_xscale(), ax.get_yscale()) == ("log", "log")
    sD = res.predicting_fit.sigma_D.value  # the fit the predictions come from (G fixed to the lock-in)
    for cont, s0 in zip(ax.containers, res.spec.sigma0):
        pts = [p for p in res.points if p.sigma0 == s0 and p.eta_dem is not None]
        scale = 1 / math.sqrt(1 - (s0 / sD) ** 2)
        segs = cont.lines[2][0].get_segments()
        assert len(segs) == len(pts) == 2
        for seg, p in zip(segs, pts):
            np.testing.assert_allclose(seg[:, 1], np.array(p.eta_dem_ci) * scale, rtol=1e-12)
        q = {q.name: q for q in res.predictions}
        np.testing.assert_allclose(cont.lines[0].get_ydata(), [q[p.name].eta_star for p in pts], rtol=1e-12)


def test_residuals_are_record_minus_fit(synthetic):
    res, _ = synthetic
    fig = figures.residuals_figure(res)
    for ax, fr in zip(fig.axes, res.fit.records):
        t, gm = res.fit.curves[fr.name]
        ln = next(ln for ln in ax.lines if ln.get_label() == "DEM − fit")
        np.testing.assert_allclose(ln.get_ydata(), np.interp(t, fr.t, fr.gamma) - gm)
        # the model fits its own records: residuals are the strain noise
        assert np.std(ln.get_ydata()) < 2 * SyntheticRunner().noise


def test_torque_panels_with_and_without_contact_torque(synthetic):
    res, _ = synthetic
    fig = run_figures.torque_figure(res)
    assert all(len(data_lines(ax)) == 1 for ax in fig.axes)  # the synthetic records have no contact torque
    recs = {n: dataclasses.replace(r, timeseries={**r.timeseries, "torque_contact": -0.9 * r["torque_applied"]})
            for n, r in res.records.items()}
    fig = run_figures.torque_figure(dataclasses.replace(res, records=recs))
    factor, unit = run_figures.torque_unit(max(np.abs(r["torque_applied"]).max() for r in recs.values()))
    assert fig.axes[0].get_ylabel() == f"torque [{unit}]" and 1 <= max(
        np.abs(factor * r["torque_applied"]).max() for r in recs.values()) < 1000
    for ax, name in zip(fig.axes, [r.name for r in res.runs]):
        applied, contact, total = data_lines(ax)
        np.testing.assert_allclose(total.get_ydata(), factor * 0.1 * recs[name]["torque_applied"], rtol=1e-9)


def test_torque_unit_prefixes():
    assert run_figures.torque_unit(2.0) == (1.0, "N m")
    assert run_figures.torque_unit(1.6e-9) == (1e9, "nN m")
    assert run_figures.torque_unit(5e-4) == (1e6, "µN m")


def test_files_are_valid_png_and_svg(synthetic):
    _, out = synthetic
    assert {p.stem for p in out.glob("fig*.png")} == STEMS == {p.stem for p in out.glob("fig*.svg")}
    for stem in STEMS:
        assert (out / f"{stem}.png").read_bytes()[:8] == PNG_MAGIC
        root = ET.parse(out / f"{stem}.svg").getroot()
        assert root.tag == "{http://www.w3.org/2000/svg}svg"


def test_svg_is_reproducible(synthetic, tmp_path):
    res, out = synthetic
    products.save_figure(figures.strain_figure(res), tmp_path, "fig2_strain", 120, ("svg",))
    assert (tmp_path / "fig2_strain.svg").read_bytes() == (out / "fig2_strain.svg").read_bytes()


def linked(text: str) -> set[str]:
    return set(re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text))


def test_report_links_exactly_the_figures_written(synthetic):
    _, out = synthetic
    assert linked((out / "report.md").read_text()) == {p.name for p in out.glob("fig*.png")}


def test_nothing_to_draw_draws_no_figure_and_links_none(synthetic):
    res, _ = synthetic
    bare = dataclasses.replace(res, creep=(), points=tuple(dataclasses.replace(p, drift=None) for p in res.points))
    drawn = {f.png for f in figure_index.FIGURES if f.draw(bare) is not None}
    assert drawn == {f"{s}.png" for s in STEMS - {"fig_creep_compliance", "fig_drift", "fig_lissajous"}}
    assert linked(report.render_markdown(bare)) == drawn


def test_each_figure_says_when_it_draws_as_its_drawing_function_does(synthetic):
    """The index's existence check (what the writer draws and the report links) is the drawing function's own."""
    res, _ = synthetic
    no_fit = dataclasses.replace(res.fit, curves={})
    cases = {"full": res, "no holds, no drift": dataclasses.replace(
        res, creep=(), points=tuple(dataclasses.replace(p, drift=None) for p in res.points)),
        "no records": dataclasses.replace(res, records={}), "no profile, no curves": dataclasses.replace(
        res, profile=None, fit=no_fit)}
    for what, r in cases.items():
        for f in figure_index.FIGURES:
            assert f.shows(r) == (f.draw(r) is not None), (what, f.stem)
    assert {f.stem for f in figure_index.FIGURES if not f.shows(cases["no records"])} >= {
        "fig_torque", "fig_drift", "fig_lissajous", "fig_creep_compliance"}


def test_figure_formats():
    assert products.figure_formats(()) == ("png",)
    assert products.figure_formats(("svg", "PNG", "svg", "pdf")) == ("png", "svg", "pdf")
    with pytest.raises(InputError, match="--format"):
        products.figure_formats(("bmp",))


def test_event_maps_figure_draws_and_saves_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    t = np.linspace(0.0, 1.0, 5)
    r_edges, z_edges = np.linspace(0, 1e-3, 4), np.linspace(0, 2e-3, 3)
    results = SimpleNamespace(times=t, rate=np.arange(5.0), r_edges=r_edges, z_edges=z_edges,
                              map_rt=np.ones((5, 3)), map_zt=np.ones((5, 2)), map_rz=np.ones((3, 2)))
    fig = event_maps.event_maps_figure(results, title="x")
    assert len(fig.axes) == 7 and not list(tmp_path.iterdir())  # four panels, three colour bars
    for ax in fig.axes[:4]:
        assert_units(ax)


def test_pdf_and_repeated_formats(synthetic, tmp_path):
    res, _ = synthetic
    paths = products.save_figure(figures.eta_star_figure(res), tmp_path, "eta", 100, ("pdf", "svg", "pdf"))
    assert [p.name for p in paths] == ["eta.png", "eta.pdf", "eta.svg"]
    assert (tmp_path / "eta.pdf").read_bytes()[:5] == b"%PDF-"


def test_cli_format_is_comma_separated_or_repeated():
    parser = cli.build_parser()
    args = parser.parse_args(["demo", "--format", "svg,pdf", "--format", "png"])
    assert args.formats == [("svg", "pdf"), ("png",)]
    assert parser.parse_args(["demo"]).formats is None


def test_cli_refuses_an_unknown_format(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["demo", "--out", str(tmp_path), "--format", "bmp"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--format" in err and "svg" in err and len(err.strip().splitlines()) == 1
    assert not list(Path(tmp_path).iterdir())
