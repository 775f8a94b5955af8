"""analysis/drift_mechanism.py on a study of known records (no LAMMPS): level matching, windows, excesses, slopes."""

from pathlib import Path

import numpy as np
import pytest
from synthetic_runner import SyntheticRunner

from vane_dem import storage

import drift_mechanism
import drift_origin

EXTRA = {"study.replicas": 3, "study.points": [[0.02, 40.0], [0.04, 40.0], [0.08, 40.0], [0.04, 80.0]],
         "study.max_periods": 0, "study.modulation_time": 0.2, "study.t_w": 0.1}
BACKGROUND = 1e-4  # the hold's share of sliding contacts


def _add_sliding(path: Path, level: float | None) -> None:
    """Rewrite a record with a sliding share: the background, plus 1e-3 x delta/sigma0 once the modulation runs."""
    rec = storage.read_record(path)
    t = np.asarray(rec.timeseries["time"])
    share = np.full_like(t, BACKGROUND)
    if level is not None:
        share[t >= drift_mechanism._t_mod(rec)] += 1e-3 * level
    cols = {k: np.asarray(v) for k, v in rec.timeseries.items()} | {"sliding_fraction": share}
    units = dict(rec.units) | {"sliding_fraction": "1"}
    with storage.RecordWriter(path, kind="dem_run", columns=units, meta=rec.meta, overwrite=True) as w:
        w.append(cols)
        w.set_status(rec.status)


@pytest.mark.slow  # kept out of the default run for its length: -m slow
def test_sliding_excess_over_the_hold_is_measured_run_by_run(tmp_path):
    (v,) = drift_origin.select(["models"], ["mindlin"])
    drift_origin.sweep([v], tmp_path, extra=EXTRA, runner=SyntheticRunner(), workers=2, progress=False)
    study = drift_origin.folder(tmp_path, v)
    runs = drift_mechanism.runs_of(study)
    assert sorted(runs) == [0, 1, 2]
    assert sorted(runs[0]["runs"]) == [(0.02, 40.0), (0.04, 40.0), (0.04, 80.0), (0.08, 40.0)]
    for d in runs.values():
        _add_sliding(d["hold"], None)
        for (level, _), r in d["runs"].items():
            _add_sliding(r["path"], level)
    m = drift_mechanism.measure(study)
    assert len(m["runs"]) == 12 and not m["thresholds"]  # no dumps: no D2min
    for r in m["runs"]:
        assert r["sliding_hold"] == pytest.approx(BACKGROUND, rel=1e-12)
        assert r["sliding_excess"] == pytest.approx(1e-3 * r["delta_level"], rel=1e-9)
        assert r["state"] in ("drifting", "undecided") and r["excess"][0] > 0
        assert "events" not in r
    g = drift_mechanism.digest(m)
    assert g["freq"] == 40.0  # the frequency with the most amplitudes
    assert g["slopes"]["sliding_excess"]["estimate"] == pytest.approx(1.0, rel=1e-9)
    assert 0.7 < g["slopes"]["drift"]["estimate"] < 1.4  # the letter's model: drift proportional to delta
    assert g["spearman"]["sliding_excess"]["rho"] > 0.5
    text = drift_mechanism.markdown("models/mindlin", m, g)
    assert "| 0.08 @ 40 Hz |" in text and "sliding_excess: 1 [1, 1]" in text
