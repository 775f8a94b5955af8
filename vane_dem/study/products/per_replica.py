"""Write every product of a study into its folder, from one :class:`~vane_dem.study.per_replica.results.StudyResults`.

``summary.json`` (:func:`vane_dem.study.products.summary.summary_json`), ``study.h5``
(:func:`vane_dem.study.products.summary.study_tree`), ``report.md``
(:func:`vane_dem.study.products.report.render_markdown`), the figures of
:data:`vane_dem.study.products.figure_index.FIGURES` (with each rearrangement run's space-time maps
``fig_events_<name>``), as PNG and optionally SVG / PDF beside it, and
``csv/<name>.csv`` per complete record, ``points.csv`` (one row per modulated point, the columns of
:data:`vane_dem.study.products.tables.POINTS`).
Everything goes through :mod:`vane_dem.storage` (atomic).
"""

from __future__ import annotations

from pathlib import Path

from ... import export, storage
from ...errors import InputError
from .figure_index import FIGURES
from .report import render_markdown
from ..per_replica.results import StudyResults
from .summary import study_tree, summary_json
from .tables import POINTS

def write_csvs(res: StudyResults, out: Path) -> list[Path]:
    """``csv/<name>.csv`` of every complete record, in the rheometer format of ``vane-dem export``."""
    return [export.write_table(export.rheometer_table(rec), out / "csv" / f"{name}.csv")
            for name, rec in res.records.items()]


#: figure formats a study can write; PNG always (report.md links the PNGs), the others beside it
FIGURE_FORMATS = ("png", "svg", "pdf")

# without a date (and, for SVG, with a fixed salt for its element ids) a rerun writes the same bytes
_NO_DATE = {"svg": {"Date": None}, "pdf": {"CreationDate": None}}


def figure_formats(formats) -> tuple[str, ...]:
    """``formats`` checked and in order, PNG first and always: e.g. ``("svg",)`` -> ``("png", "svg")``.

    Raises
    ------
    InputError
        For a format other than those of :data:`FIGURE_FORMATS`.
    """
    out = ["png"]
    for f in formats or ():
        f = str(f).lower().lstrip(".")
        if f not in FIGURE_FORMATS:
            raise InputError("--format", f, f"figure formats are {', '.join(FIGURE_FORMATS)}")
        if f not in out:
            out.append(f)
    return tuple(out)


def save_figure(fig, out: Path, stem: str, dpi: int, formats=("png",)) -> list[Path]:
    """``fig`` as ``out/<stem>.<format>`` for each format (dpi applies to the raster parts); the written paths."""
    import matplotlib

    paths = []
    with matplotlib.rc_context({"svg.hashsalt": stem}):
        for f in figure_formats(formats):
            paths.append(storage.save_figure(fig, out / f"{stem}.{f}", dpi=dpi, metadata=_NO_DATE.get(f)))
            # the layout is in inches, the same for every format: solved once (the slow part of a save), then kept
            fig.set_layout_engine("none")
    return paths


def write_figures(res: StudyResults, out: Path, formats=("png",)) -> list[Path]:
    """Every figure of the study that has something to draw, into ``out`` in each of ``formats`` (PNG always).

    The file names are those of :data:`~vane_dem.study.products.figure_index.FIGURES` and each rearrangement
    run's ``fig_events_<name>``; a figure with nothing to draw (no creep
    hold, no complete modulated run, no fit) is not written.
    """
    from ...measure import event_maps

    formats = figure_formats(formats)
    paths = []
    for f in FIGURES:
        fig = f.draw(res) if f.shows(res) else None
        if fig is not None:
            paths += save_figure(fig, out, f.stem, f.dpi, formats)
    for e in res.rearrangements:
        if e.status == "complete":
            fig = event_maps.event_maps_figure(e.results, title=e.name)
            paths += save_figure(fig, out, Path(e.maps_figure).stem, 100, formats)
    return paths


def write_all(res: StudyResults, out: str | Path, *, figure_formats: tuple[str, ...] = ("png",)):
    """Write every product of one packing into ``out``; return its summary tree (as in summary.json).

    ``figure_formats`` are the figures' formats besides PNG, always written
    (:func:`write_figures`); ``()`` draws no figure at all (a quick analysis).

    Returns
    -------
    ReplicaSummary
        The summary written (:class:`vane_dem.study.schema.ReplicaSummary`).
    """
    out = Path(out)
    summary = summary_json(res)
    write_csvs(res, out)
    if figure_formats:
        write_figures(res, out, figure_formats)
    storage.write_tree(out / "study.h5", study_tree(res, summary))
    POINTS.write_csv(summary, out)
    storage.write_json(out / "summary.json", summary.as_json())
    storage.write_text(out / "report.md", render_markdown(res, summary))
    return summary
