"""A study's tables, one object each: file, columns (name, SI units, how each is read and shown), caption.

A :class:`Column` is defined once: its name (the column of ``points.csv``
and the dataset of ``study.h5``), its units, how its value is read from a
row of the typed result, and how report.md shows it (format, header).  A
:class:`TableProduct` holds a table's columns twice, in the order of each
output: :attr:`TableProduct.columns` for the file (``<stem>.csv`` and the
study.h5 node) and :attr:`TableProduct.report` for report.md; a column both
show is the same object in both, so its name, units and value cannot differ
between the CSV, the HDF5 file and the report.  Renaming or adding a column
is one entry here.

One packing's tables (:data:`TABLES`, read from its typed summary, a
:class:`~vane_dem.study.schema.ReplicaSummary`): the writer
(:func:`vane_dem.study.products.per_replica.write_all`), study.h5
(:func:`vane_dem.study.products.summary.study_tree`) and the report
(:mod:`vane_dem.study.products.report`) all read them.  Over replicas
(:data:`REPLICA_TABLES`, read from a
:class:`~vane_dem.study.schema.StudySummary`, the verdict's from its
``verdict``): :mod:`vane_dem.study.products.over_replicas` writes the
points' file and node and the top report from them.  The report's parameter
table and correlation matrix are not tables of rows of a result and stay in
:mod:`~vane_dem.study.products.report`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Sequence

import numpy as np

from ... import storage
from ..over_replicas.cost import PARTS
from ..specify.spec import HOLD
from .cells import as_float, cell, ci, finite, fmt, has_ci, pm

if TYPE_CHECKING:
    from ..schema import ReplicaPoint, ReplicaSummary


def _always(source: Any) -> bool:
    return True


@dataclass(frozen=True)
class Column:
    """One column of a table: what it is, in which units, how it is read and how report.md shows it.

    Attributes
    ----------
    name : str
        Its name in the file: the CSV header's ``name [units]``, the study.h5
        dataset; for a column only the report shows, a name for it alone.
    units : str
        SI units of its value: ``"1"`` dimensionless, ``""`` text or a count
        (a bare name in the CSV header, no unit in the report's).
    value : callable, optional
        ``value(row)``: the number the file holds (None where undetermined:
        NaN in the file); also what the report shows where ``cell`` is not given.
    header : str or callable, optional
        The report's heading (``header(source)`` where it depends on the
        result); `` (units)`` follows it where the units are neither ``"1"``
        nor ``""`` and ``units_in_header``, or ``{units}`` in it is replaced
        by them.
    cell : callable, optional
        ``cell(row) -> str | None``: the report's text, for what ``spec``
        cannot say (a value with its error, a reason); None leaves the cell blank.
    spec : str
        Format of the report's number where ``cell`` is not given (``".3g"``);
        text shows as it is.
    interval : callable, optional
        ``interval(row) -> (lo, hi)``: the value's interval, same units;
        the report shows `` [lo, hi]`` after the value where both ends are
        finite, and :meth:`bounds` are its file columns.
    units_in_header : bool
        False where the header already names the unit in its own words
        (``core-s``, ``m⁻³ s⁻¹``).
    shows : callable
        ``shows(source) -> bool``: whether the report has this column (an
        interval column only where some row has an interval).
    """

    name: str
    units: str = ""
    value: Callable[[Any], Any] | None = None
    header: str | Callable[[Any], str] | None = None
    cell: Callable[[Any], str | None] | None = None
    spec: str = ".3g"
    interval: Callable[[Any], Sequence[float | None]] | None = None
    units_in_header: bool = True
    shows: Callable[[Any], bool] = _always

    def heading(self, source: Any) -> str:
        """The report's heading of the column, with its units."""
        text = self.header(source) if callable(self.header) else (self.header or self.name)
        if "{units}" in text:
            return text.replace("{units}", self.units)
        return f"{text} ({self.units})" if self.units_in_header and self.units not in ("", "1") else text

    def number(self, row: Any) -> float:
        """The file's value of the column in ``row``: a float, NaN where undetermined."""
        v = self.value(row)
        return np.nan if v is None else float(v)

    def text(self, row: Any, missing: str) -> str | None:
        """The report's cell of the column in ``row`` (``missing`` for an undetermined number)."""
        if self.cell is not None:
            return self.cell(row)
        v = self.value(row)
        if isinstance(v, str):
            return v
        out = missing if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, self.spec)
        if self.interval is not None and has_ci(iv := self.interval(row)):
            out += f" [{format(iv[0], self.spec)}, {format(iv[1], self.spec)}]"
        return out

    def bounds(self, name: str | None = None) -> tuple[Column, Column]:
        """The interval's ends as file columns ``<name>_lo``, ``<name>_hi`` (``name`` this column's by default)."""
        read, base = self.interval, name or self.name

        def end(i: int) -> Callable[[Any], Any]:
            return lambda row: None if (iv := read(row)) is None else iv[i]
        return (Column(f"{base}_lo", self.units, end(0)), Column(f"{base}_hi", self.units, end(1)))


def _row(cells: Sequence[str | None]) -> str:
    # a blank cell is "| |", as the reports always wrote it; an empty string is still a cell, "|  |"
    return "|" + "".join(" |" if c is None else f" {c} |" for c in cells)


@dataclass(frozen=True)
class TableProduct:
    """One table of the study: its file (where it has one), its columns, its rows, its caption.

    Attributes
    ----------
    stem : str or None
        File name without extension (``<stem>.csv``, and the study.h5 node
        of the same columns); None: a table of report.md alone.
    rows : callable
        ``rows(source) -> sequence``: the table's rows, one per point (run,
        hold, claim, replica), from the typed result.
    columns : tuple of Column
        The file's columns, in its order (after ``name``, the row's ``key``).
    report : tuple of Column
        report.md's columns, in its order; a column shared with ``columns``
        is the same object.
    caption : str or callable
        The paragraph report.md puts above the table (``caption(source)``
        where it depends on the result); "" for none.
    shows : callable
        ``shows(source) -> bool``: whether the report has the table at all.
    key : callable, optional
        ``key(row) -> str``: the row's name, the file's first column ``name``
        and the study.h5 node's ``names`` attribute.
    missing : str
        What the report shows for an undetermined number.
    stub : callable, optional
        ``stub(row) -> str | None``: where it gives a reason (a run that
        failed), the report's row has its first ``stub_after`` cells, the
        reason, and blank cells.
    stub_after : int
        The cells such a row keeps.
    """

    stem: str | None
    rows: Callable[[Any], Sequence[Any]]
    columns: tuple[Column, ...] = ()
    report: tuple[Column, ...] = ()
    caption: str | Callable[[Any], str] = ""
    shows: Callable[[Any], bool] = _always
    key: Callable[[Any], str] | None = None
    missing: str = "—"
    stub: Callable[[Any], str | None] | None = None
    stub_after: int = 0

    @property
    def file(self) -> str:
        """The CSV file's name."""
        return f"{self.stem}.csv"

    @property
    def units(self) -> dict[str, str]:
        """Each file column's units, by name."""
        return {c.name: c.units for c in self.columns}

    def names(self, source: Any) -> list[str]:
        """Each row's name, in row order."""
        return [self.key(r) for r in self.rows(source)]

    def data(self, source: Any) -> dict[str, np.ndarray]:
        """The file's columns as float arrays (NaN where undetermined), in file order."""
        rows = self.rows(source)
        return {c.name: np.array([c.number(r) for r in rows], dtype=float) for c in self.columns}

    def write_csv(self, source: Any, out: Path) -> Path:
        """``out/<stem>.csv``: ``name``, then every file column with its units in the header."""
        return storage.write_csv(out / self.file, {"name": self.names(source), **self.data(source)}, self.units)

    def node(self, source: Any) -> dict[str, Any]:
        """The study.h5 node: a dataset per file column with its units, the rows' ``names`` as an attribute."""
        units = self.units
        node: dict[str, Any] = {k: (v, units[k]) for k, v in self.data(source).items()}
        node["@attrs"] = {"names": self.names(source)}
        return node

    def markdown(self, source: Any) -> list[str]:
        """The caption (where there is one) and the table as report.md lines; none where it ``shows`` nothing."""
        if not self.shows(source):
            return []
        cols = [c for c in self.report if c.shows(source)]
        caption = self.caption(source) if callable(self.caption) else self.caption
        L = [caption, ""] if caption else []
        L += [_row([c.heading(source) for c in cols]), "|" + "---|" * len(cols)]
        for r in self.rows(source):
            why = self.stub(r) if self.stub is not None else None
            if why is None:
                L.append(_row([c.text(r, self.missing) for c in cols]))
            else:
                head = [c.text(r, self.missing) for c in cols[:self.stub_after]]
                L.append(_row([*head, why, *[None] * (len(cols) - self.stub_after - 1)]))
        return L


# --------------------------------------------------------------------------
# one packing's tables


def _g(x: float | None, spec: str) -> str:
    # a drift's number inside a point that has one; undetermined it reads "nan", as it always did
    return format(as_float(x), spec)


def _eta_dem_cell(p: ReplicaPoint) -> str:
    if p.eta_dem is not None:
        return pm(p.eta_dem, finite(p.eta_dem_stderr))
    return f"> {p.eta_dem_lower_bound:.3g}" if p.eta_dem_lower_bound else "unresolved"


def _eta_pred_cell(p: ReplicaPoint) -> str:
    if p.eta_pred is not None:
        return pm(p.eta_pred, finite(p.eta_pred_stderr))
    return "flow" if p.regime_pred == "flow" else "—"


def _floor(p: ReplicaPoint) -> str:
    """The hold's rate over a point's window; marked where the hold ended at rest earlier (its strain carried on)."""
    base = p.creep_baseline
    if base is None:
        return "—"
    return fmt(base.gamma_dot) + ("" if base.held_to is None else f" (at rest from {base.held_to:.3g} s)")


def _shown(attr: str) -> Callable[[ReplicaPoint], str]:
    return lambda p: fmt(v) if (v := getattr(p, attr)) is not None else "—"


SIGMA0 = Column("sigma0", "Pa", lambda p: p.sigma0, "σ0", spec=".4g")
DELTA = Column("delta", "Pa", lambda p: p.delta, "δ")
FREQ = Column("freq", "Hz", lambda p: p.freq, "f", spec="g")
R_SIGMA = Column("R_sigma", "Pa/s", lambda p: p.R_sigma, "R_σ")
GAMMA_DOT_INF = Column("gamma_dot_inf", "1/s", lambda p: p.gamma_dot_inf, "γ̇∞",
                       cell=lambda p: f"{_g(p.gamma_dot_inf, '.3g')} ± {_g(p.gamma_dot_inf_stderr, '.2g')}")
GAMMA_DOT_INF_CI = Column("ci", "1/s", header="95 % CI", units_in_header=False, interval=lambda p: p.gamma_dot_inf_ci,
                          cell=lambda p: f"[{_g(p.gamma_dot_inf_ci[0], '.3g')}, {_g(p.gamma_dot_inf_ci[1], '.3g')}]")
ETA_DEM = Column("eta_dem", "Pa s", lambda p: p.eta_dem, "η_DEM", cell=_eta_dem_cell)
ETA_PRED = Column("eta_pred", "Pa s", lambda p: p.eta_pred, "η_pred of the fit", cell=_eta_pred_cell)
RATIO = Column("ratio", "1", lambda p: p.ratio, "ratio of the fit",
               cell=lambda p: pm(p.ratio, p.ratio_stderr) if p.ratio is not None else "—")

#: one packing's points (rows: the summary's ``points``): points.csv and study.h5's /analysis/points, and
#: report.md's "Modulated points"
POINTS = TableProduct(
    "points", lambda summary: summary.points, key=lambda p: p.name,
    columns=(SIGMA0, DELTA, FREQ, R_SIGMA, GAMMA_DOT_INF, Column("gamma_dot_inf_stderr", "1/s",
                                                                 lambda p: p.gamma_dot_inf_stderr),
             ETA_DEM, ETA_PRED, RATIO, *GAMMA_DOT_INF_CI.bounds()),
    report=(SIGMA0, DELTA, FREQ, R_SIGMA, GAMMA_DOT_INF, GAMMA_DOT_INF_CI,
            Column("creep_baseline", "1/s", header="hold alone", cell=_floor), ETA_DEM,
            Column("eta_pred_measured", "Pa s", header="η_pred, fit-free", cell=_shown("eta_pred_measured")),
            Column("ratio_measured", "1", header="ratio_measured", cell=_shown("ratio_measured")), ETA_PRED, RATIO),
    caption="γ̇∞ is the slope of the per-period mean strain over the automatically detected linear-creep window; "
            "the interval is a 95 % circular-block-bootstrap interval over whole periods. η_DEM = σ0/γ̇∞; "
            "η_pred = G/f* with the RMS stress rate of the recorded modulation: fit-free (`eta_pred_measured`, "
            "`ratio_measured`) from the lock-in modulus and σ_D measured by holds, and, as a cross-check, "
            "from the fit's G and σ_D.",
    # an incomplete point (no drift measured) has its coordinates and why it has nothing more
    stub=lambda p: None if p.drift is not None else (p.reason or "failed"), stub_after=4)

#: one packing's creep holds (rows: the summary's ``creep``; report.md alone)
CREEP = TableProduct(
    None, lambda summary: summary.creep,
    report=(Column("sigma0", "Pa", lambda c: c.sigma0, "σ0", spec="g"),
            Column("c1", "1", header="log-creep coefficient dγ/d ln t",
                   cell=lambda c: f"{fmt(c.log_creep.c1)} ± {fmt(c.log_creep.c1_stderr, 2)}"),
            Column("r2_log", "1", lambda c: c.log_creep.r2_log, "R² log law"),
            Column("r2_lin", "1", lambda c: c.log_creep.r2_lin, "R² straight line"),
            Column("gamma_end", "1", lambda c: c.gamma_end, "γ at end")))


def _threshold_cell(thr) -> str:
    """A run's event threshold, d^2, and (from a hold) whether the hold's tail or the dump's rounding set it."""
    if thr is None:
        return "—"
    if thr.basis != HOLD:
        return fmt(thr.threshold)
    floor = " (rounding floor)" if thr.set_by == "floor" else ""
    return f"{fmt(thr.threshold)}{floor}"


def _events_caption(summary: ReplicaSummary) -> str:
    spec = summary.study
    if spec.events_threshold == HOLD:
        basis = (f"per sigma0 the D2min that its unmodulated hold's grains exceed in a share {spec.events_tail:g} "
                 "of their windows after the load (the column 'threshold')")
    else:
        basis = f"{spec.events_threshold:g} d²"
    return (f"D2min events (threshold: {basis}; window {spec.events_lag} dump frames; positions in float64 "
            "from the dump's text) in the "
            "annulus R0 < r < R over the whole bed, from each run's grain dump; f(t) is the fitted model integrated "
            "under the run's recorded stress from the fit window's start with its fitted initial fluidity; "
            "k is the constant of f = k × rate (least squares through the origin, standard error for AR(1) "
            "residuals).")


def _k_cell(e) -> str | None:
    c = e.correlation
    if c is None:
        return None
    return f"{c.k:.3g} ± {c.k_stderr:.2g}" if finite(c.k) is not None and finite(c.k_stderr) is not None else "—"


def _analysis(key: str) -> Callable[[Any], Any]:
    return lambda e: None if e.analysis is None else getattr(e.analysis, key)


#: one packing's rearrangements, a run each (rows: the summary's ``rearrangements``; report.md alone, where any)
EVENTS = TableProduct(
    None, lambda summary: summary.rearrangements, shows=lambda summary: bool(summary.rearrangements),
    caption=_events_caption,
    report=(Column("run", "", lambda e: e.name),
            # in units of the grain diameter squared, as D2min is
            Column("threshold", "1", header="threshold (d²)", cell=lambda e: _threshold_cell(e.threshold)),
            Column("n_windows", "", header="windows", cell=lambda e: f"{_analysis('n_windows')(e)}"),
            Column("events_total", "", _analysis("events_total"), "events"),
            Column("mean_rate", "1/(m^3 s)", _analysis("mean_rate_per_m3_s"), "mean rate (m⁻³ s⁻¹)",
                   units_in_header=False),
            Column("pearson_r", "1", header="Pearson r (rate, f)",
                   cell=lambda e: fmt(e.correlation.pearson_r) if e.correlation is not None
                   else f"— ({e.correlation_reason})"),
            Column("n_effective", "1", header="n_eff",
                   cell=lambda e: None if e.correlation is None else fmt(e.correlation.n_effective, 2)),
            Column("k", "m^3", header="k (m³)", units_in_header=False, cell=_k_cell)),
    stub=lambda e: None if e.status == "complete" else (e.reason or "failed"), stub_after=1)

#: one packing's tables, in report order
TABLES = (CREEP, POINTS, EVENTS)


# --------------------------------------------------------------------------
# the tables over replicas (the study's top level)

#: a point's runs by state, in the order the file and the report give them
STATES = ("drifting", "arrested", "flowing", "undecided")


def _over(name: str, units: str, header: str | None = None, **kw: Any) -> Column:
    """A column read from the attribute ``name`` of a point over replicas (a ``StudyPoint``)."""
    return Column(name, units, lambda p: getattr(p, name), header, **kw)


FRACTION_DRIFTING = _over("fraction_drifting", "1", "fraction drifting", spec=".2f",
                          interval=lambda p: p.fraction_drifting_ci)
STRAIN_PER_CYCLE = _over("strain_per_cycle", "1", "strain per cycle", interval=lambda p: p.strain_per_cycle_ci)
ETA_DEM_OVER = _over("eta_dem", "Pa s", "eta_DEM", interval=lambda p: p.eta_dem_ci)
ETA_PRED_OVER = _over("eta_pred", "Pa s", "eta_pred of the fit")
RATIO_OVER = _over("ratio", "1", "ratio of the fit")
PERIODS = _over("periods", "1", "periods run (T_obs)", spec=".0f",
                cell=lambda p: f"{cell(p.periods, '.0f')} ({cell(p.T_obs_periods, '.0f')})")
ETA_PRED_MEASURED = _over("eta_pred_measured", "Pa s", "eta_pred, fit-free",
                          interval=lambda p: p.eta_pred_measured_ci or (None, None))
RATIO_MEASURED = _over("ratio_measured", "1", "ratio_measured")
SIGMA0_LEVEL = _over("sigma0_level", "1", "sigma0 level", spec="g")
DELTA_LEVEL = _over("delta_level", "1", "delta level", spec="g")
FREQ_OVER = _over("freq", "Hz", "f", spec="g")
N_REPLICAS = _over("n_replicas", "", "replicas", spec="d")


def _state(name: str) -> Column:
    return Column(name, "", lambda p: getattr(p.states, name))


#: the points over replicas: the top points.csv and study.h5's /points, and report.md's "Points over replicas"
STUDY_POINTS = TableProduct(
    "points", lambda summary: summary.points, key=lambda p: p.name, missing="-",
    columns=(SIGMA0_LEVEL, DELTA_LEVEL, _over("sigma0", "Pa"), _over("delta", "Pa"), FREQ_OVER,
             _over("R_sigma", "Pa/s"), N_REPLICAS, *map(_state, STATES),
             FRACTION_DRIFTING, *FRACTION_DRIFTING.bounds(), _over("gamma_dot_inf", "1/s"),
             STRAIN_PER_CYCLE, *STRAIN_PER_CYCLE.bounds(), ETA_DEM_OVER, *ETA_DEM_OVER.bounds(),
             ETA_PRED_OVER, RATIO_OVER, PERIODS, _over("T_obs_periods", "1"), ETA_PRED_MEASURED, RATIO_MEASURED,
             _over("elastic_drift", "1"), _over("elastic_drift_letter", "1")),
    # fit-free eta_pred and ratio_measured first, the fit's in columns named so
    report=(SIGMA0_LEVEL, DELTA_LEVEL, FREQ_OVER, N_REPLICAS,
            Column("states", "", header=" / ".join(STATES),
                   cell=lambda p: " / ".join(str(getattr(p.states, s)) for s in STATES)),
            FRACTION_DRIFTING, STRAIN_PER_CYCLE, ETA_DEM_OVER, ETA_PRED_MEASURED, RATIO_MEASURED, ETA_PRED_OVER,
            RATIO_OVER,
            PERIODS,
            _over("drifting_replicas_needed", "", lambda s: f"drifting replicas for +-{s.replicas_for_target.target:.0%}",
                  spec="d")),
    caption="Drift statistics over the drifting replicas only; the fraction drifting is over decided runs "
            "(drifting or arrested), with a Wilson interval; brackets are 95 % intervals over replicas.  "
            "`ratio_measured` is eta_DEM / eta_pred without a fit (the median over drifting replicas of each run's "
            "ratio, so it need not equal the quotient of the two medians beside it); the fit's eta_pred and ratio "
            "are the last columns.  Periods run: the median over replicas of the modulation periods each run held "
            "(a segmented study lengthens undecided runs up to `max_periods`); T_obs = sigma_D / delta periods is "
            "the theory's time for the drift to settle.")


def _core_seconds(p) -> str:
    return cell(p.core_seconds, ".4g") if p.core_seconds is not None else f"- ({p.core_seconds_reason or 'not costed'})"


def _part(k: str) -> Column:
    # core-seconds: the header names the unit in its own words
    return Column(k, "s", lambda p: (p.core_seconds_parts or {}).get(k), k, spec=".4g", units_in_header=False)


#: what each point over replicas cost (report.md alone)
COST = TableProduct(
    None, lambda summary: summary.points, missing="-",
    report=(Column("point", "", header="point", cell=lambda p: f"`{p.name}`"),
            Column("decided_replicas", "", header="decided replicas",
                   cell=lambda p: f"{cell(p.decided_replicas, 'd')} / {p.n_replicas}"),
            Column("decided", "", header="decided", cell=lambda p: "yes" if p.decided else "no"),
            Column("core_seconds", "s", header="core-s", units_in_header=False, cell=_core_seconds),
            *map(_part, PARTS), dataclasses.replace(PERIODS, header="periods run", cell=None)),
    caption="A point's cost is its replicas' modulated runs plus its share of their holds (a hold divided among "
            "its level's points) and of their ramps, sigma_D probes and packings (divided among all their modulated "
            "runs), each from the record's own wall time times its cores.")

#: the verdict, a claim each (report.md alone; read from the summary's ``verdict``, by claim name)
VERDICT = TableProduct(
    None, lambda verdict: list(verdict.items()), missing="-",
    report=(Column("claim", "", header="claim", cell=lambda nc: f"`{nc[0]}`"),
            Column("estimate", "", lambda nc: nc[1].estimate, "estimate"),
            # the interval column only where some claim has an interval
            Column("ci", "", header="95 % CI", shows=lambda v: any(has_ci(c.ci) for c in v.values()),
                   cell=lambda nc: ci(nc[1].ci).strip() or "none"),
            Column("expected", "", lambda nc: nc[1].expected, "expected", spec="g"),
            Column("status", "", header="status", cell=lambda nc: f"**{nc[1].status}**"),
            Column("n_runs", "", header="runs", cell=lambda nc: f"{nc[1].n_runs}"),
            Column("why", "", lambda nc: nc[1].why, "why")))


def _arrest(summary) -> bool:
    return summary.sigma_D_arrest is not None


def _arrest_cell(r) -> str:
    bounds = r.sigma_D_arrest_ci
    return cell(r.sigma_D_arrest) + (f" [{cell(bounds[0])}, {cell(bounds[1])}]" if bounds is not None else "")


def _sd_over_sy(r) -> float | None:
    sy, sd = r.sigma_Y, r.sigma_D_measured
    return sd / sy if sd is not None and sy else None


#: the replicas, one each: sigma_D measured beside sigma_Y (report.md alone; sigma_D_arrest where measured)
REPLICA_LIST = TableProduct(
    None, lambda summary: summary.replica_list, missing="-",
    report=(Column("replica", "", header="replica", cell=lambda r: f"{r.index}"),
            Column("seed", "", header="seed", cell=lambda r: f"{r.seed}"),
            Column("sigma_Y", "Pa", lambda r: r.sigma_Y, "sigma_Y"),
            Column("sigma_D_measured", "Pa", lambda r: r.sigma_D_measured, "sigma_D measured"),
            Column("sigma_D_over_sigma_Y", "1", _sd_over_sy, "sigma_D / sigma_Y", spec=".2f"),
            Column("sigma_D_arrest", "Pa", header="sigma_D_arrest ({units}) [bracket]", cell=_arrest_cell,
                   shows=_arrest),
            Column("top_level_below_bracket", "", header="top level below the bracket", shows=_arrest,
                   cell=lambda r: {True: "yes", False: "no", None: "-"}[r.top_level_below_bracket]),
            Column("G_inphase", "Pa", lambda r: r.G_inphase, "G'"),
            Column("report", "", header="report",
                   cell=lambda r: f"[report]({r.folder}/report.md)" if r.reason is None else r.reason)))

#: the tables over replicas, in the order the top report.md shows them
REPLICA_TABLES = (VERDICT, STUDY_POINTS, COST, REPLICA_LIST)
