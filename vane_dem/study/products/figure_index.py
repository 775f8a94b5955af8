"""A study's figures, one object each: file, drawing function, when it draws, caption.

One packing's (:data:`FIGURES`): the writer
(:func:`vane_dem.study.products.per_replica.write_figures`) and the report
(:mod:`vane_dem.study.products.report`) both read them, and a figure's
:attr:`FigureProduct.shows` is the one existence check, so the report links
exactly the figures the writer drew, each with its caption from here.  Over
replicas (:data:`REPLICA_FIGURES`): the writer draws each and the top report
shows the ones drawn, with their captions from here.  Adding a figure is one
entry.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

from . import figures, replica_figures, run_figures
from .run_figures import LISSAJOUS_PERIODS

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..per_replica.results import StudyResults


def _always(res: StudyResults) -> bool:
    return True


def _holds(res: StudyResults) -> bool:
    return any(c.name in res.records for c in res.creep)


def _modulated(res: StudyResults) -> bool:
    return bool(run_figures.modulated_runs(res))


def _fitted(res: StudyResults) -> bool:
    return any(fr.name in res.fit.curves for fr in res.fit.records)


def _recorded(res: StudyResults) -> bool:
    return any(r.name in res.records for r in res.runs)


def _profiled(res: StudyResults) -> bool:
    return res.profile is not None


def _events(res: StudyResults) -> bool:
    return any(e.status == "complete" for e in res.rearrangements)


@dataclass(frozen=True)
class FigureProduct:
    """One figure of the study.

    Attributes
    ----------
    stem : str
        File name without extension (``<stem>.png``, and ``.svg`` / ``.pdf`` where asked).
    draw : callable
        ``draw(res) -> Figure``, the drawing function.
    dpi : int
        Resolution of the PNG.
    alt : str
        The image's alternative text in report.md.
    caption : str
        What the report says under it.
    shows : callable
        ``shows(res) -> bool``: whether there is something to draw (the
        writer draws only then, the report links only then).
    section : str
        Where report.md shows it: ``figures`` or ``rearrangements``.
    """

    stem: str
    draw: Callable[[StudyResults], Figure | None]
    dpi: int
    alt: str
    caption: str
    shows: Callable[[StudyResults], bool] = _always
    section: str = "figures"

    @property
    def png(self) -> str:
        """The file report.md links."""
        return f"{self.stem}.png"

    def markdown(self) -> list[str]:
        """The figure and its caption as report.md lines."""
        return [f"![{self.alt}]({self.png})", "", self.caption, ""]


#: the study's figures in the order report.md shows them
FIGURES = (
    FigureProduct("fig2_strain", figures.strain_figure, 120, "strain versus time",
                  "Strain versus time (as the letter's Fig. 2): the hold without modulation (black) and the modulated "
                  "runs; the modulation is shaded."),
    FigureProduct("fig3_rate", figures.rate_figure, 120, "Fig. 3",
                  "Left: γ̇∞ versus R_σ with a straight line per σ0 (open symbols: unresolved; crosses: the fitted "
                  "model's prediction). Right: its inset, also alone below."),
    FigureProduct("fig3_eta_star", figures.eta_star_figure, 120, "eta star",
                  "The inset of Fig. 3: the reduced viscosity η* = η/sqrt(1 − σ0²/σ_D²) versus R_σ per σ0, error "
                  "bars from each point's 95 % interval (σ_D's own error left out), open triangles the lower bounds "
                  "of unresolved drifts, and the secular-drift law η* = G σ_D / Σ̇ for the fitted parameters."),
    FigureProduct("fig_creep_compliance", figures.creep_compliance_figure, 120, "creep compliance",
                  "Creep compliance J = γ/σ0 of each hold against the time since the load (log time), with its "
                  "log-creep law (dashed); dotted: where the modulated runs start modulating.", _holds),
    FigureProduct("fig_drift", run_figures.drift_figure, 110, "drift",
                  "Per-period mean strain of each modulated run since its first period (dots), the detected "
                  "linear-creep window (shaded; "
                  "the last half of the modulation where none was found), the fitted drift γ̇∞ over it (blue) and "
                  "the hold's means over the same periods, shifted onto the line's start (red): the difference of "
                  "slopes is the modulation's drift beyond logarithmic creep.", _modulated),
    FigureProduct("fig_lissajous", run_figures.lissajous_figure, 110, "Lissajous",
                  f"Stress against strain over the last {LISSAJOUS_PERIODS} periods of each modulated run, the "
                  "strain's drift removed; G′ and G″ from the lock-in at the modulation frequency, the dashed line "
                  "of slope G′.", _modulated),
    FigureProduct("fig_fit", figures.fit_figure, 110, "fit",
                  "Each record fitted (grey: DEM, blue: the free fit of the fluidity model under the same stress, "
                  "orange dashed: the fit with G fixed to G'; shaded: not fitted)."),
    FigureProduct("fig_sigma_D_profile", figures.sigma_D_profile_figure, 110, "sigma_D profile",
                  "Cost of the fit with G fixed to G', minimised over a and the initial fluidities at each σ_D, "
                  "above its minimum (points: the grid); dotted: the 95 % level; shaded between dashed edges: the "
                  "bracket it gives (an end beyond the grid is said so in the legend); black dashed: σ_D measured "
                  "by holds.", _profiled),
    FigureProduct("fig_fit_residuals", figures.residuals_figure, 110, "fit residuals",
                  "DEM minus fitted strain per record, against time; shaded: ± the record's sample noise.", _fitted),
    FigureProduct("fig_torque", run_figures.torque_figure, 110, "torques",
                  "Applied (drive) and contact (grains on the vane) torque of each run and their sum, which "
                  "accelerates the vane and the hanging mass.", _recorded),
    FigureProduct("fig_events_rate", figures.events_rate_figure, 110, "event rate",
                  "Event rate against time for each run (grey) and the fitted model's fluidity divided by k (blue).",
                  _events, section="rearrangements"),
)


#: the figures over replicas (``draw(agg)`` of an :class:`~vane_dem.study.over_replicas.aggregate.Aggregate`; each returns None
#: where it has nothing to draw), in the order the top report.md shows them
REPLICA_FIGURES = (
    FigureProduct("fig_replicas", replica_figures.replica_figure, 120, "over replicas",
                  "Top: strain per cycle against the modulation amplitude delta at the lowest frequency with several "
                  "amplitudes, and the drift rate gamma_dot_inf against the angular frequency omega at fixed delta / "
                  "sigma0 (thin: one replica each, drifting runs only; dots: the median; dashed: slope 1, the "
                  "letter).  Bottom: the fraction drifting per point with its Wilson interval, and eta_DEM / eta_pred "
                  "(fit-free, filled; the fit's, open) of each drifting run; a colour per sigma0 level, a marker per "
                  "frequency."),
    FigureProduct("fig_elastic_drift", replica_figures.elastic_drift_figure, 120, "elastic drift",
                  "Each drifting run's strain per cycle over its elastic strain amplitude delta / G (G its replica's "
                  "lock-in modulus) against s / sqrt(1 - s^2), s = sigma0 / sigma_D measured on the same replica; "
                  "dashed: the letter's (sigma_dot_rms / (f delta)) s / sqrt(1 - s^2)."),
)


def shown(res: StudyResults, section: str = "figures") -> list[FigureProduct]:
    """The figures of ``section`` that ``res`` has something to draw for, in report order."""
    return [f for f in FIGURES if f.section == section and f.shows(res)]
