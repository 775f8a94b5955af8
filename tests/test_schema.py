"""The study's result tree: one set of classes writes, reads back and describes (JSON Schema) every summary.json.

No LAMMPS: the kept studies of ``analysis/`` (layouts 1.0 to 1.3, both kinds)
and hand-made summaries are read through :mod:`vane_dem.study.schema`.
"""

import json
import math
from pathlib import Path

import jsonschema
import pytest

import vane_dem
from vane_dem.errors import NewerLayoutError
from vane_dem.study import schema

ROOT = Path(__file__).resolve().parents[1]
KEPT = sorted((ROOT / "analysis").rglob("summary.json"))


def _differences(a, b, path="$"):
    """Where two JSON trees differ: a key in one only, or a value (with its JSON type) not equal."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for k in sorted(set(a) | set(b)) for d in (
            [f"{path}.{k}: in one only"] if k not in a or k not in b else _differences(a[k], b[k], f"{path}.{k}"))]
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: lengths {len(a)} and {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in _differences(x, y, f"{path}[{i}]")]
    return [] if a == b and isinstance(a, bool) == isinstance(b, bool) else [f"{path}: {a!r} != {b!r}"]


def test_the_shipped_schema_is_the_one_the_classes_give():
    shipped = json.loads(schema.SCHEMA_FILE.read_text())
    assert shipped == json.loads(json.dumps(schema.json_schema())), \
        "regenerate it: python -c 'from vane_dem.study import schema; schema.write_schema()'"
    jsonschema.Draft202012Validator.check_schema(shipped)


def test_there_are_kept_studies_of_both_kinds_and_of_every_older_layout():
    raws = [json.loads(p.read_text()) for p in KEPT]
    kinds = {("study" if "replica_list" in r else "replica", r["layout_version"]) for r in raws}
    assert {("replica", "1.0"), ("study", "1.1"), ("study", "1.2"), ("study", "1.3")} <= kinds


@pytest.fixture(scope="module")
def validator():
    """The shipped schema, compiled once (it is checked against the classes above)."""
    return jsonschema.Draft202012Validator(json.loads(schema.SCHEMA_FILE.read_text()))


@pytest.mark.parametrize("path", KEPT, ids=[str(p.relative_to(ROOT / "analysis")) for p in KEPT])
def test_every_kept_summary_validates_and_reads_back_to_the_same_data(path, validator):
    raw = json.loads(path.read_text())
    validator.validate(raw)
    s = vane_dem.read_study(path.parent)
    assert s.path == path.parent
    assert s.kind == ("study" if "replica_list" in raw else "replica")
    assert _differences(raw, s.as_json()) == []  # every key, every number, to the last digit


def test_a_study_reads_its_replicas_typed():
    top = ROOT / "analysis" / "letter_rescale"
    s = vane_dem.read_study(top)
    assert isinstance(s, vane_dem.StudySummary) and s.replicas == len(s.replica_list) == 8
    assert isinstance(s.sigma_Y, vane_dem.Interval) and s.sigma_Y.units == "Pa"
    assert s.sigma_Y.ci[0] <= s.sigma_Y.value <= s.sigma_Y.ci[1]
    assert str(s.sigma_Y) == f"{s.sigma_Y.value:.4g} [{s.sigma_Y.ci[0]:.3g}, {s.sigma_Y.ci[1]:.3g}] Pa"
    assert set(s.verdict) == {"linear_in_R_sigma", "delta_exponent", "omega_exponent", "eta_star_collapse",
                              "eta_ratio", "no_threshold"}
    assert all(isinstance(c, vane_dem.VerdictClaim) for c in s.verdict.values())
    p = s.points[0]
    assert isinstance(p, vane_dem.StudyPoint) and p.n_replicas == 8 and s.point(p.name) is p
    assert sum(p.states.model_dump().values()) == p.n_replicas == len(p.runs)
    r = s.replica(3)
    assert isinstance(r, vane_dem.ReplicaSummary) and r.path == top / "replicas" / "r03"
    assert r.sigma_Y.value == s.replica_list[3].sigma_Y and isinstance(r.sigma_Y, vane_dem.Quantity)
    assert all(isinstance(q, vane_dem.ReplicaPoint) for q in r.points)
    assert r.record_path("ramp") == top / "replicas" / "r03" / "runs" / "ramp.h5"
    with pytest.raises(KeyError, match="no replica 8"):
        s.replica(8)
    with pytest.raises(KeyError, match="no point 'nope'"):
        s.point("nope")


def test_the_tree_is_frozen_and_refuses_what_it_does_not_know():
    raw = json.loads((ROOT / "analysis" / "letter_rescale" / "summary.json").read_text())
    s = schema.build(raw)
    with pytest.raises(Exception, match="frozen"):
        s.scene = "other"
    with pytest.raises(Exception, match="points.0.bogus"):
        schema.build({**raw, "points": [{**raw["points"][0], "bogus": 1}]})
    with pytest.raises(Exception, match="replicas"):
        schema.build({k: v for k, v in raw.items() if k != "replicas"})


def test_quantity_says_what_it_is():
    q = vane_dem.Quantity(value=9.9, stderr=0.03, units="1")
    assert q.known and str(q) == "9.9 +- 0.03"
    assert str(vane_dem.Quantity(value=12.5, stderr=0.14, units="Pa")) == "12.5 +- 0.14 Pa"
    u = vane_dem.Quantity(value=None, units="1", reason="no fit")
    assert not u.known and str(u) == "undetermined (no fit)"
    assert u.as_json() == {"value": None, "units": "1", "reason": "no fit"}  # unset keys stay out of the file


def _write(folder: Path, data) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "summary.json").write_text(data if isinstance(data, str) else json.dumps(data))
    return folder


@pytest.mark.parametrize("case", ["missing", "empty", "not json", "other layout", "layout 3", "a file",
                                  "wrong shape"])
def test_read_study_refuses_what_is_not_a_study_in_one_line(case, tmp_path):
    raw = json.loads((ROOT / "analysis" / "letter_rescale" / "summary.json").read_text())
    target = tmp_path / "d"
    if case == "empty":
        target.mkdir()
    elif case == "not json":
        _write(target, "{nope")
    elif case == "other layout":
        _write(target, {**raw, "layout": "something"})
    elif case == "layout 3":
        _write(target, {**raw, "layout_version": "3.0"})
    elif case == "a file":
        target.write_text("x")
    elif case == "wrong shape":
        _write(target, {**raw, "replicas": "eight"})
    # a newer major layout is refused as such (and a study never writes over it); the rest as input errors
    with pytest.raises(NewerLayoutError if case == "layout 3" else vane_dem.InputError) as err:
        vane_dem.read_study(target)
    msg = str(err.value)
    assert str(target) in msg and "\n" not in msg
    assert msg.startswith("DIR = ") if case != "layout 3" else "layout version 3.0" in msg
    if case == "wrong shape":
        assert "first at replicas" in msg


def test_docs_name_every_key_of_both_kinds():
    text = (ROOT / "docs" / "formats.md").read_text()
    section = text[text.index("## summary.json"):]
    missing = [k for cls in (schema.StudySummary, schema.ReplicaSummary) for k in cls.model_fields
               if f"`{k}`" not in section]
    assert missing == []


def test_the_schema_refuses_what_the_classes_refuse(validator):
    raw = json.loads((ROOT / "analysis" / "letter_rescale" / "summary.json").read_text())
    assert validator.is_valid(raw)
    assert not validator.is_valid({**raw, "bogus": 1})
    assert not validator.is_valid({**raw, "replicas": "eight"})
    assert not validator.is_valid({k: v for k, v in raw.items() if k != "points"})


def _rearrangement_entries():
    """The rearrangement entries (as JSON) of a complete run (threshold from its hold), a fixed-threshold one and two failed ones."""
    from types import SimpleNamespace

    import numpy as np

    from vane_dem.fluidity.riccati import Trajectory
    from vane_dem.measure.fluidity_correlation import FluidityCorrelation
    from vane_dem.study.per_replica.results import Rearrangement
    from vane_dem.study.products.summary import rearrangement_run

    t = np.array([0.01, 0.02, 0.03])
    analysis = {"diameter_m": 2e-4, "cutoff_m": 5e-4, "threshold_d2": 1e-5, "threshold_m2": 4e-13,
                "per_neighbour": False, "lag_frames": 2, "window_s": 0.001,
                "shell": {"r_in": 4e-4, "r_out": 9e-4, "z_lo": 0.0, "z_hi": 1.4e-3, "axis": (0.0, 0.0)},
                "shell_volume_m3": 3e-9, "n_windows": 2, "events_total": 7.0, "mean_rate_per_m3_s": 1.5e12}
    hold = {"basis": "hold", "reference": "creep_s2", "set_by": "quantile", "threshold": 1e-5, "p": 0.01, "n": 900,
            "below_floor": 0.8, "median": 1e-8, "threshold_m2": 4e-13, "floor_d2": 1e-9, "t_from": -math.inf,
            "n_windows": 12}
    base = dict(name="mod", role="modulated", sigma0=2.0, delta=0.4, freq=400.0, dump="runs/mod.dump")
    done = Rearrangement(**base, status="complete", threshold=hold, analysis=analysis,
                         results=SimpleNamespace(times=t, rate=np.array([np.nan, 1e12, 2e12])),
                         fluidity=Trajectory(t=t, sigma=t, f=np.array([1.0, 2.0, 3.0]), gamma=t, gamma_dot=t),
                         f0=1.0, correlation=FluidityCorrelation(math.nan, math.nan, 1e-12, 1e-13, 5e-14, 0.3, 3, 1.6),
                         correlation_reason="constant rate or fluidity over the common times: no Pearson r")
    fixed = Rearrangement(**base, status="complete", threshold={"basis": "fixed", "threshold": 1e-5},
                          analysis=analysis, results=SimpleNamespace(times=t, rate=t),
                          correlation_reason="no fitted fluidity for this run")
    failed = Rearrangement(**base, status="failed", threshold={"basis": "fixed", "threshold": 1e-5},
                           reason="rearrangement analysis failed: OSError: gone")
    no_hold = Rearrangement(**base, status="failed", reason="no threshold: the hold at this sigma0 has no grain dump")
    return [rearrangement_run(e).as_json() for e in (done, fixed, failed, no_hold)]


def test_rearrangement_entries_are_typed_and_written_as_built(validator):
    from vane_dem.study.products.summary import finite_or_none

    raw = json.loads((ROOT / "analysis" / "letter_rescale" / "replicas" / "r00" / "summary.json").read_text())
    entries = finite_or_none(_rearrangement_entries())
    s = schema.build({**raw, "rearrangements": entries})
    done, fixed, failed, no_hold = s.rearrangements
    assert isinstance(done.threshold, schema.EventThreshold) and done.threshold.t_from is None
    assert isinstance(done.analysis, schema.EventAnalysis) and done.analysis.shell.axis == (0.0, 0.0)
    assert isinstance(done.fluidity, schema.RunFluidity) and done.fluidity.blowup_time is None
    assert isinstance(done.correlation, schema.RateFluidityCorrelation) and done.correlation.pearson_r is None
    assert fixed.fluidity is None and fixed.correlation is None and no_hold.threshold is None
    # the same JSON as the plain entries (no key added or dropped, a fixed threshold without the hold's keys)
    assert _differences(json.loads(json.dumps(entries)), s.as_json()["rearrangements"]) == []
    assert set(s.as_json()["rearrangements"][1]["threshold"]) == {"basis", "threshold"}
    assert "fluidity" not in s.as_json()["rearrangements"][1] and "analysis" not in s.as_json()["rearrangements"][2]
    validator.validate(s.as_json())
    with pytest.raises(Exception, match="threshold.basis"):
        schema.build({**raw, "rearrangements": [{**entries[1], "threshold": {"basis": "other", "threshold": 1.0}}]})
    with pytest.raises(Exception, match="analysis.bogus"):
        schema.build({**raw, "rearrangements": [{**entries[1], "analysis": {**entries[1]["analysis"], "bogus": 1}}]})


def test_provenance_is_typed_and_written_as_collected(validator):
    from vane_dem import provenance
    from vane_dem.scene import load_scene

    raw = json.loads((ROOT / "analysis" / "letter_rescale" / "summary.json").read_text())
    provenance.note_invocation(["study", "tiny"], {"study.points": [[0.2, 400.0]], "protocol.ramp_rate": math.inf,
                                                   "study.replicas": 2, "numerics.fork": True, "run.tangential": "mdr"})
    try:
        prov = json.loads(json.dumps(provenance.collect(scene=load_scene("tiny"))))
    finally:
        provenance.note_invocation([], {})
    s = schema.build({**raw, "provenance": prov})
    assert isinstance(s.provenance, schema.Provenance) and isinstance(s.provenance.scene, schema.ProvenanceScene)
    assert s.provenance.overrides["protocol.ramp_rate"] == "inf" and s.provenance.overrides["study.replicas"] == 2
    out = s.as_json()["provenance"]
    assert _differences(prov, out) == [] and isinstance(out["overrides"]["numerics.fork"], bool)
    validator.validate(s.as_json())
    without_scene = {k: v for k, v in prov.items() if k != "scene"}  # collect() without a scene (vane-dem theory)
    assert "scene" not in schema.build({**raw, "provenance": without_scene}).as_json()["provenance"]
    with pytest.raises(Exception, match="provenance.bogus"):
        schema.build({**raw, "provenance": {**prov, "bogus": 1}})
