"""The study's tables: points.csv, study.h5's point columns and report.md's points table read one set of columns.

A column that the file and the report both show is one
:class:`~vane_dem.study.products.tables.Column`; here a small synthetic study
(no LAMMPS, no figures) is written and its points.csv, study.h5 and report.md
are read back, at both levels, to check that they agree on every such
column's name, units and values.
"""

import dataclasses
import json
import math
import re

import h5py
import numpy as np
import pytest

import vane_dem
from vane_dem import study
from vane_dem.study.products import tables
from synthetic_runner import DEMO_PLAIN, SyntheticRunner

# one packing at absolute stresses, as test_figures runs it
OVERRIDES = {**DEMO_PLAIN, "study.sigma0": [4.0, 6.0], "study.points": [[0.5, 100.0], [1.0, 250.0]],
             "study.replicas": 1, "study.delta_fraction": False}

#: (folder under the study, table, its study.h5 group, the report's heading above it)
LEVELS = {"one packing": ("replicas/r00", tables.POINTS, "analysis/points", "## Modulated points"),
          "over replicas": (".", tables.STUDY_POINTS, "points", "## Points over replicas")}


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """A one-packing synthetic study's folder, its products written without figures."""
    out = tmp_path_factory.mktemp("tables") / "study"
    sc, spec = study.load_study("demo", OVERRIDES)
    study.run_study(sc, spec, out, runner=SyntheticRunner(), workers=1, progress=False, figure_formats=())
    return out


def shared(table):
    """The columns of ``table`` that the file and the report both show."""
    names = {c.name for c in table.columns}
    return [c for c in table.report if c.name in names]


def test_a_column_in_the_file_and_the_report_is_one_object():
    for t in (*tables.TABLES, *tables.REPLICA_TABLES):
        names = [c.name for c in t.columns]
        assert len(names) == len(set(names)), t.stem
        assert len({c.name for c in t.report}) == len(t.report), t.report
        by_name = {c.name: c for c in t.columns}
        for c in t.report:
            if c.name in by_name:
                assert by_name[c.name] is c, (t.stem, c.name)  # a rename or a new unit is one edit
        assert (t.stem is None) == (not t.columns) and (t.key is not None) == bool(t.columns)
    assert [c.name for c in shared(tables.POINTS)] == ["sigma0", "delta", "freq", "R_sigma", "gamma_dot_inf",
                                                        "eta_dem", "eta_pred", "ratio"]
    assert "eta_pred_measured" in {c.name for c in shared(tables.STUDY_POINTS)}


def _report_table(text: str, heading: str) -> list[list[str]]:
    """The first markdown table after ``heading``: its rows (header first, the separator left out) as cells."""
    lines = text.splitlines()
    i = lines.index(heading)
    start = next(j for j in range(i, len(lines)) if lines[j].startswith("|"))
    rows = []
    for ln in lines[start:]:
        if not ln.startswith("|"):
            break
        if not ln.startswith("|---"):
            rows.append([c.strip() for c in ln.strip("|").split("|")])
    return rows


def _leading_number(text: str) -> float | None:
    m = re.match(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?", text)
    return float(m.group()) if m else None


@pytest.mark.parametrize("level", LEVELS)
def test_csv_h5_and_report_agree_on_each_shared_column(written, level):
    folder, table, group, heading = LEVELS[level]
    top = written / folder
    header, *lines = (top / "points.csv").read_text().splitlines()
    assert header.split(",") == ["name", *(f"{c.name} [{c.units}]" if c.units else c.name for c in table.columns)]
    csv = [ln.split(",") for ln in lines]
    report = _report_table((top / "report.md").read_text(), heading)
    source = vane_dem.read_study(written) if level == "over replicas" else None
    assert report[0] == [c.heading(source) for c in table.report if c.shows(source)]
    assert len(report) - 1 == len(csv) > 0
    with h5py.File(top / "study.h5", "r") as f:
        g = f[group]
        assert json.loads(g.attrs["names"]) == [r[0] for r in csv]  # lists are stored as JSON
        for c in shared(table):
            i, j = 1 + table.columns.index(c), table.report.index(c)
            assert g[c.name].attrs["units"] == c.units, c.name
            if c.units not in ("", "1"):
                assert f"({c.units})" in report[0][j], (c.name, report[0][j])
            for k, (row, cells) in enumerate(zip(csv, report[1:])):
                value = float(g[c.name][k])
                assert float(row[i]) == pytest.approx(value, rel=1e-9, nan_ok=True), c.name
                shown = _leading_number(cells[j])
                if math.isfinite(value):
                    # the report's number is the file's, to the report's precision
                    number = int(value) if c.spec.endswith("d") else value  # a count, stored as a float
                    assert shown == float(format(number, c.spec)), (c.name, cells[j], value)
                elif cells[j]:
                    assert shown is None, (c.name, cells[j])


def test_units_and_names_change_in_one_place(written, tmp_path):
    """The same column with new units and a new name reaches the CSV header, the HDF5 node and the report."""
    summary = vane_dem.read_study(written)
    old = tables.FREQ_OVER
    new = dataclasses.replace(old, name="frequency", units="kHz", value=lambda p: p.freq / 1e3)
    swap = {"columns": tuple(new if c is old else c for c in tables.STUDY_POINTS.columns),
            "report": tuple(new if c is old else c for c in tables.STUDY_POINTS.report)}
    table = dataclasses.replace(tables.STUDY_POINTS, **swap)
    table.write_csv(summary, tmp_path)
    assert "frequency [kHz]" in (tmp_path / "points.csv").read_text().splitlines()[0].split(",")
    assert table.node(summary)["frequency"][1] == "kHz"
    head = table.markdown(summary)[2]
    assert "| f (kHz) |" in head
    assert np.allclose(table.data(summary)["frequency"], [p.freq / 1e3 for p in summary.points])
