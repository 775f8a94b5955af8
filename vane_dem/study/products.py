"""Write every product of a study into its folder, from one :class:`~vane_dem.study.results.StudyResults`.

``summary.json`` (:func:`vane_dem.study.summary.summary_json`), ``study.h5``
(:func:`vane_dem.study.summary.study_tree`), ``report.md``
(:func:`vane_dem.study.report.render_markdown`), the figures of
:mod:`vane_dem.study.figures` (and each rearrangement run's space-time maps,
``fig_events_<name>.png``) and ``csv/<name>.csv`` per complete record.
Everything goes through :mod:`vane_dem.storage` (atomic).
"""

from __future__ import annotations

from pathlib import Path

from .. import storage
from . import figures
from .report import render_markdown
from .results import StudyResults
from .summary import finite_or_none, study_tree, summary_json

CSV_UNITS = {"time": "s", "torque": "N m", "angle": "rad", "shear_stress": "Pa", "shear_strain": "1",
             "shear_rate": "1/s"}


def write_csvs(res: StudyResults, out: Path) -> list[Path]:
    """``csv/<name>.csv`` of every complete record: time, torque, angle, shear stress, strain and rate."""
    paths = []
    for name, rec in res.records.items():
        cols = {"time": rec["time"], "torque": rec["torque_applied"], "angle": rec["alpha"],
                "shear_stress": rec["sigma"], "shear_strain": rec["gamma"], "shear_rate": rec["gamma_dot"]}
        paths.append(storage.write_csv(out / "csv" / f"{name}.csv", cols, CSV_UNITS))
    return paths


def _save(fig, path: Path, dpi: int) -> Path:
    plt = figures.pyplot()
    storage.save_figure(fig, path, dpi=dpi)
    plt.close(fig)
    return path


def write_figures(res: StudyResults, out: Path) -> list[Path]:
    """The study's figures into ``out``."""
    from ..analysis import rearrangements as rea

    paths = [_save(figures.strain_figure(res), out / "fig2_strain.png", 120),
             _save(figures.rate_figure(res), out / "fig3_rate.png", 120),
             _save(figures.fit_figure(res), out / "fig_fit.png", 110)]
    fig = figures.events_rate_figure(res)
    if fig is not None:
        paths.append(_save(fig, out / "fig_events_rate.png", 110))
    for e in res.rearrangements:
        if e.status == "complete":
            paths.append(rea.plot_event_maps(e.results, out / e.maps_figure, title=e.name))
    return paths


def write_all(res: StudyResults, out: str | Path, *, extra: dict | None = None, preface: str = "",
              figures: bool = True) -> dict:
    """Write every product of a study into ``out``; return the summary (as in summary.json).

    ``extra`` keys are added to the summary (the verdict of a one-packing
    study); ``preface`` is Markdown put after the report's title (its verdict table);
    ``figures=False`` skips the figures (a quick analysis).
    """
    out = Path(out)
    summary = finite_or_none({**summary_json(res), **(extra or {})})
    write_csvs(res, out)
    if figures:
        write_figures(res, out)
    storage.write_tree(out / "study.h5", study_tree(res))
    storage.write_json(out / "summary.json", summary)
    report = render_markdown(res)
    if preface:
        title, _, rest = report.partition("\n")
        report = f"{title}\n\n{preface}{rest}"
    storage.write_text(out / "report.md", report)
    return summary
