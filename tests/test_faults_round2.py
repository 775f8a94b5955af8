"""Faults, round two: what mixed or damaged data silently, and what a user's machine breaks.

Each case was seen to pass silently (or end in a traceback) before:

* a packing prepared again under the same key (another SHA-256) mixed with
  records of the old one in one replica;
* a flipped bit or a halved tail inside a complete record was read, exported
  and reused;
* ``read_study`` coerced and accepted impossible summaries;
* a record of a newer layout was rerun and overwritten;
* a full disk during the analysis, a read-only packing cache, ``.part``
  leftovers, renames without fsync, a scene with a byte-order mark.
"""

import dataclasses
import hashlib
import json
import os
import shutil
import socket
import subprocess
from pathlib import Path

import h5py
import numpy as np
import pytest

import vane_dem
from vane_dem import cli, dem, scene, storage, study
from vane_dem.errors import DamagedFileError, DiskFullError, InputError, NewerLayoutError
from vane_dem.study.running import execute
from synthetic_runner import DEMO_PLAIN, SyntheticRunner
from test_faults_disk import small_disk

ROOT = Path(__file__).resolve().parents[1]
OVER = {**DEMO_PLAIN, "study.sigma0": [4.0], "study.points": [[0.5, 100.0]], "study.replicas": 1,
        "study.delta_fraction": False}


@dataclasses.dataclass(frozen=True)
class Grains:
    """A cache entry as a study sees it (:class:`vane_dem.dem.Packing`'s ``key`` and ``stats``)."""

    key: str
    stats: dict


@dataclasses.dataclass(frozen=True)
class GrainsRunner(SyntheticRunner):
    """The synthetic records, each naming the grains it ran on, as a DEM record does (``meta["packing"]``)."""

    sha: str = "a" * 64

    def prepare(self, sc, *, progress=False):
        key = scene.packing_key(sc)
        return Grains(key, {"key": key, "data_sha256": self.sha})


def _study(out, runner, **kw):
    sc, spec = study.load_study("demo", OVER)
    return study.run_study(sc, spec, out, runner=runner, workers=1, progress=kw.pop("progress", False),
                           figure_formats=kw.pop("figure_formats", ()), **kw)


def _digest(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


# --------------------------------------------------------------------------
# 1. a record is tied to its packing by content


def test_a_rerun_on_grains_prepared_again_runs_every_record_again_and_says_so(tmp_path, capsys):
    out = tmp_path / "s"
    _study(out, GrainsRunner(sha="a" * 64))
    r00 = out / "replicas" / "r00"
    sc, _ = study.load_study("demo", OVER)
    key = scene.packing_key(scene.with_overrides(sc, {"seed": study.replicated.replica_seed(sc.seed, 0)}))
    assert json.loads((r00 / "summary.json").read_text())["packing"] == {"key": key, "sha256": "a" * 64}
    capsys.readouterr()
    # the same grains: every record reused
    top = _study(out, GrainsRunner(sha="a" * 64), progress=True)
    assert all(v.reused for v in top.runs.values())
    capsys.readouterr()
    # the same key, other grains (prepare --force under MPI, a new LAMMPS): nothing of the old ones is kept
    top = _study(out, GrainsRunner(sha="b" * 64), progress=True)
    err = capsys.readouterr().err
    assert not any(v.reused for v in top.runs.values())
    said = [ln for ln in err.splitlines() if "ran on packing aaaaaaaaaaaa, not on the bbbbbbbbbbbb" in ln]
    assert len(said) == len(top.runs), err
    for rec in (r00 / "runs").glob("*.h5"):
        assert storage.read_record(rec).meta["packing"]["data_sha256"] == "b" * 64
    assert top.replica(0).packing.sha256 == "b" * 64


def test_a_replica_whose_records_name_two_packings_is_refused():
    from vane_dem.errors import RunError
    from vane_dem.study import schema
    from vane_dem.study.products.summary import packing_id

    def rec(sha):
        return storage.Record(Path("x.h5"), "dem_run", "1.2", "complete", {"packing": {"key": "k", "data_sha256": sha}},
                              {}, {})

    assert packing_id({"a": rec("1" * 64), "b": rec("1" * 64)}) == schema.PackingId(key="k", sha256="1" * 64)
    with pytest.raises(RunError, match="2 packings"):
        packing_id({"a": rec("1" * 64), "b": rec("2" * 64)})


def test_resume_refuses_a_record_of_other_grains(tmp_path):
    sc = scene.load_scene("tiny")
    key = scene.packing_key(sc)
    path = tmp_path / "r.h5"
    with storage.RecordWriter(path, kind="dem_run", columns={"time": "s"},
                              meta={"scene": sc.to_dict(), "packing": {"key": key, "data_sha256": "a" * 64}}) as w:
        w.append({"time": np.arange(3.0)})
    with pytest.raises(InputError, match="mix two packings"):
        dem.resume_plan(sc, path, Grains(key, {"key": key, "data_sha256": "b" * 64}))
    assert dem.resume_plan(sc, path, Grains(key, {"key": key, "data_sha256": "a" * 64}))[0] == "fresh"


# --------------------------------------------------------------------------
# 2. checksummed records


def _chunk_offset(path, dataset) -> int:
    with h5py.File(path, "r") as f:
        return f[dataset].id.get_chunk_info(0).byte_offset


def _flip(path, offset, bit=0x01):
    with open(path, "r+b") as fh:
        fh.seek(offset)
        b = fh.read(1)[0]
        fh.seek(offset)
        fh.write(bytes([b ^ bit]))


def _complete_record(path, n=20):
    with storage.RecordWriter(path, kind="dem_run", columns={"time": "s", "sigma": "Pa", "gamma": "1"},
                              static={"radii": (np.linspace(1e-4, 2e-4, 5), "m")}) as w:
        w.append({"time": np.arange(n, dtype=float), "sigma": np.full(n, 8.0), "gamma": np.linspace(0, 1e-3, n)})
        w.set_status("complete")
    return path


def test_a_flipped_bit_in_a_complete_record_is_refused_naming_the_dataset(tmp_path):
    path = _complete_record(tmp_path / "r.h5")
    assert storage.read_record(path)["sigma"][7] == 8.0
    # sample 7 of sigma from 8.0 to 16.0: the exponent's lowest bit (byte 6 of the little-endian double)
    _flip(path, _chunk_offset(path, "timeseries/sigma") + 7 * 8 + 6, 0x10)
    with h5py.File(path, "r") as f:
        assert f["timeseries/sigma"].fletcher32
    with pytest.raises(DamagedFileError) as err:
        storage.read_record(path)
    msg = str(err.value)
    assert "\n" not in msg and str(path) in msg and "/timeseries/sigma" in msg and "checksum" in msg


def test_a_flipped_bit_in_a_static_array_is_refused(tmp_path):
    path = _complete_record(tmp_path / "r.h5")
    _flip(path, _chunk_offset(path, "static/radii") + 3)
    with pytest.raises(DamagedFileError, match="/static/radii"):
        storage.read_record(path)


def test_export_refuses_a_damaged_record_in_one_line(tmp_path, capsys):
    path = _complete_record(tmp_path / "r.h5")
    _flip(path, _chunk_offset(path, "timeseries/gamma") + 5)
    assert cli.main(["export", str(path), "--out", str(tmp_path / "r.csv")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "/timeseries/gamma" in err
    assert not (tmp_path / "r.csv").exists()


def test_export_of_a_record_without_a_scene_leaves_its_segments_empty(tmp_path):
    """A runner that wrote no scene into the meta: the table is written, its samples not placed in a protocol."""
    n = 12
    path = tmp_path / "bare.h5"
    cols = {"time": "s", "torque_applied": "N m", "alpha": "rad", "sigma": "Pa", "gamma": "1"}
    with storage.RecordWriter(path, kind="dem_run", columns=cols) as w:
        w.append({"time": np.arange(n, dtype=float), "torque_applied": np.full(n, 1e-3), "alpha": np.zeros(n),
                  "sigma": np.full(n, 8.0), "gamma": np.linspace(0, 1e-3, n)})
        w.set_status("complete")
    assert "scene" not in storage.read_record(path).meta
    out = tmp_path / "bare.csv"
    assert cli.main(["export", str(path), "--out", str(out)]) == 0
    rows = [ln.split(",") for ln in out.read_text().splitlines() if not ln.startswith("#")]
    seg = rows[0].index("segment")
    assert len(rows) == n + 1 and {r[seg] for r in rows[1:]} == {""}


def test_records_of_earlier_layouts_read_unverified(tmp_path):
    path = _complete_record(tmp_path / "r.h5")
    with h5py.File(path, "r+") as f:
        f.attrs["layout_version"] = "1.1"
    assert storage.read_record(path).layout_version == "1.1"


def test_a_study_reruns_a_damaged_record_and_says_so(tmp_path, capsys):
    out = tmp_path / "s"
    _study(out, SyntheticRunner())
    ramp = next((out / "replicas" / "r00" / "runs").glob("ramp*.h5"))
    whole = storage.read_record(ramp)
    # a halved tail of gamma, in place: sigma_Y would move
    with h5py.File(ramp, "r") as f:
        n, off = f["timeseries/gamma"].shape[0], f["timeseries/gamma"].id.get_chunk_info(0).byte_offset
    with open(ramp, "r+b") as fh:
        fh.seek(off + 8 * (n // 2))
        fh.write((whole["gamma"][n // 2:] / 2).tobytes())
    capsys.readouterr()
    top = _study(out, SyntheticRunner(), progress=True)
    err = capsys.readouterr().err
    assert f"{ramp} is damaged: its dataset /timeseries/gamma fails its checksum" in err and "run again" in err
    assert not top.runs[f"r00/{ramp.stem}"].reused
    np.testing.assert_array_equal(storage.read_record(ramp)["gamma"], whole["gamma"])


def test_study_h5_carries_checksums_that_verify(tmp_path):
    out = tmp_path / "s"
    _study(out, SyntheticRunner())
    for path in (out / "study.h5", out / "replicas" / "r00" / "study.h5"):
        storage.verify_tree(path)
    rep = out / "replicas" / "r00" / "study.h5"
    with h5py.File(rep, "r") as f:
        name = next(f"analysis/points/{k}" for k in f["analysis/points"] if f[f"analysis/points/{k}"].fletcher32)
        off = f[name].id.get_chunk_info(0).byte_offset
    _flip(rep, off + 2)
    with pytest.raises(DamagedFileError, match=name):
        storage.verify_tree(rep)


# --------------------------------------------------------------------------
# 3. strict reading


def _letter():
    return json.loads((ROOT / "analysis" / "letter" / "summary.json").read_text())


def _set(d, path, value):
    *head, last = path
    for k in head:
        d = d[k]
    d[last] = value


EDITS = {
    "bool for a number": (("sigma_Y", "value"), True),
    "string for a number": (("sigma_Y", "value"), "14.0"),
    "negative sigma_Y": (("sigma_Y", "value"), -14.0),
    "fraction above 1": (("points", 0, "fraction_drifting"), 2.0),
    "status not in its list": (("points", 0, "status"), "bogus"),
    "run state not in its list": (("points", 0, "runs", 0, "state"), "bogus"),
    "claim status not in its list": (("verdict", "eta_ratio", "status"), "bogus"),
    "negative state count": (("points", 0, "states", "arrested"), -1),
    "reversed interval": (("sigma_Y", "ci"), [13.1, 8.75]),
    "negative replica count": (("sigma_Y", "n_replicas"), -3),
    "no replicas": (("replicas",), 0),
    "empty points": (("points",), []),
    "junk layout version": (("layout_version",), "1.0.x-junk"),
    "level above 1": (("sigma_Y", "level"), 95.0),
}


@pytest.mark.parametrize("case", sorted(EDITS))
def test_read_study_refuses_a_hand_edit(case, tmp_path):
    raw = _letter()
    path, value = EDITS[case]
    _set(raw, path, value)
    (tmp_path / "summary.json").write_text(json.dumps(raw))
    with pytest.raises(InputError) as err:
        vane_dem.read_study(tmp_path)
    assert "\n" not in str(err.value) and err.value.exit_code == 2


@pytest.mark.parametrize("text, what", [
    ('"value": NaN', "NaN"), ('"value": Infinity', "Infinity"), ('"value": -Infinity', "-Infinity"),
    ('"value": 1e400', "1e400"), ('"n_replicas": 1' + "0" * 400, "digits")])
def test_read_study_refuses_what_is_no_finite_number(text, what, tmp_path):
    raw = json.dumps(_letter())
    key = text.split(":")[0]
    start = raw.index(key + ": ")  # the first such key: sigma_Y's
    end = min(i for i in (raw.index(",", start), raw.index("}", start)))
    (tmp_path / "summary.json").write_text(raw[:start] + text + raw[end:])
    with pytest.raises(InputError, match="summary.json") as err:
        vane_dem.read_study(tmp_path)
    assert what in str(err.value) and "\n" not in str(err.value)


def test_read_study_refuses_deep_nesting_in_one_line(tmp_path):
    raw = json.dumps(_letter())
    (tmp_path / "summary.json").write_text(raw[:-1] + ', "deep": ' + "[" * 100_000 + "]" * 100_000 + "}")
    with pytest.raises(InputError, match="nests deeper"):
        vane_dem.read_study(tmp_path)
    (tmp_path / "summary.json").write_text(raw[:-1] + ', "deep": ' + "[" * 70 + "]" * 70 + "}")
    with pytest.raises(InputError, match="nests deeper"):
        vane_dem.read_study(tmp_path)


def test_read_study_still_reads_the_kept_letter_study():
    s = vane_dem.read_study(ROOT / "analysis" / "letter")
    assert s.sigma_Y.value > 0 and s.replicas == 8


# --------------------------------------------------------------------------
# 4. a newer layout is refused, never overwritten


def test_a_study_refuses_to_overwrite_a_newer_record(tmp_path):
    out = tmp_path / "s"
    _study(out, SyntheticRunner())
    victim = sorted((out / "replicas" / "r00" / "runs").glob("*.h5"))[-1]
    with h5py.File(victim, "r+") as f:
        f.attrs["layout_version"] = "9.0"
    before = _digest(victim)
    with pytest.raises(NewerLayoutError) as err:
        _study(out, SyntheticRunner())
    assert "9.0" in str(err.value) and str(victim) in str(err.value) and err.value.exit_code == 2
    assert _digest(victim) == before


def test_a_study_refuses_a_folder_with_a_newer_summary(tmp_path):
    out = tmp_path / "s"
    _study(out, SyntheticRunner())
    raw = json.loads((out / "summary.json").read_text())
    raw["layout_version"] = "9.0"
    (out / "summary.json").write_text(json.dumps(raw))
    before = _digest(out / "summary.json")
    with pytest.raises(NewerLayoutError, match="9.0"):
        _study(out, SyntheticRunner())
    assert _digest(out / "summary.json") == before


def test_run_with_overwrite_leaves_a_newer_record_alone(tmp_path):
    path = _complete_record(tmp_path / "r.h5")
    with h5py.File(path, "r+") as f:
        f.attrs["layout_version"] = "9.0"
    before = _digest(path)
    with pytest.raises(NewerLayoutError):
        storage.read_record(path)
    with pytest.raises(NewerLayoutError):  # refused before LAMMPS starts
        dem.run(scene.load_scene("tiny"), path, overwrite=True)
    assert _digest(path) == before


# --------------------------------------------------------------------------
# 5. disks, caches and files


def test_a_full_disk_during_the_analysis_ends_in_one_line_with_the_old_products_intact(tmp_path):
    with small_disk(tmp_path / "d", 8192) as disk:
        out = disk / "s"
        _study(out, SyntheticRunner(), figure_formats=("png",))
        kept = {p: _digest(p) for p in out.rglob("*") if p.is_file() and p.suffix in (".json", ".md", ".png", ".csv")}
        assert any(p.suffix == ".png" for p in kept)
        free = shutil.disk_usage(disk).free
        with open(disk / "filler", "wb") as fh:
            fh.write(b"\0" * max(0, free - 16 * 1024))
        with pytest.raises(DiskFullError) as err:
            _study(out, SyntheticRunner(), figure_formats=("png",))
        assert "no space left on device" in str(err.value) and "\n" not in str(err.value)
        assert {p: _digest(p) for p in kept} == kept
        assert not list(out.rglob("*.part"))


@pytest.mark.lammps
def test_a_run_from_a_read_only_packing_cache(tmp_path, monkeypatch):
    with small_disk(tmp_path / "cache", 16384) as cache:
        monkeypatch.setenv("VANE_DEM_CACHE", str(cache))
        sc = scene.load_scene("tiny")
        dem.prepare(sc)
        res = subprocess.run(["mount", "-o", "remount,ro", str(cache)], capture_output=True)
        if res.returncode != 0:
            pytest.skip(f"cannot make the cache read-only here ({res.stderr.decode().strip()})")
        listing = sorted(os.listdir(cache))
        out = tmp_path / "r.h5"
        assert cli.main(["run", "tiny", "--out", str(out), "--quiet", "--set", "protocol.t_w=0.02"]) == 0
        assert storage.read_record(out).status == "complete"
        assert sorted(os.listdir(cache)) == listing  # nothing was written into the cache
        assert not list(tmp_path.glob(".r.h5.body*"))  # the run's own body file is gone once LAMMPS read it


def _part(folder: Path, name: str, host: str, pid: int) -> Path:
    p = folder / f".{name}.{host}-{pid}.x1y2z3.part"
    p.write_text("cut")
    return p


def _dead_pid() -> int:
    proc = subprocess.Popen(["true"])
    proc.wait()
    return proc.pid


def test_leftover_part_files_of_dead_writers_are_removed_on_the_next_write(tmp_path):
    host = socket.gethostname()
    dead = _part(tmp_path, "fig.png", host, _dead_pid())
    live = _part(tmp_path, "fig.png", host, os.getpid())
    elsewhere = _part(tmp_path, "fig.png", "another-host.example", _dead_pid())
    other_file = _part(tmp_path, "other.png", host, _dead_pid())
    storage.write_text(tmp_path / "fig.png", "new")
    assert not dead.exists()
    assert live.exists() and elsewhere.exists() and other_file.exists()
    assert (tmp_path / "fig.png").read_text() == "new"


def test_a_killed_figure_write_leaves_a_part_file_that_the_rerun_removes(tmp_path):
    code = ("import os, sys; from vane_dem import storage\n"
            "with storage.atomic_path(sys.argv[1]) as tmp:\n"
            "    tmp.write_text('half'); os.kill(os.getpid(), 9)\n")
    target = tmp_path / "fig.png"
    subprocess.run([os.sys.executable, "-c", code, str(target)], check=False)
    assert len(list(tmp_path.glob(".fig.png.*.part"))) == 1 and not target.exists()
    storage.write_text(target, "whole")
    assert not list(tmp_path.glob(".fig.png.*.part")) and target.read_text() == "whole"


def test_atomic_path_flushes_the_file_before_and_its_folder_after_the_rename(tmp_path, monkeypatch):
    calls = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        calls.append(("fsync", os.path.realpath(f"/proc/self/fd/{fd}")))
        return real_fsync(fd)

    def replace(a, b):
        calls.append(("replace", str(b)))
        return real_replace(a, b)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    target = tmp_path / "x.json"
    storage.write_text(target, "{}")
    kinds = [c[0] for c in calls]
    assert kinds == ["fsync", "replace", "fsync"], calls
    assert calls[0][1].startswith(str(tmp_path / ".x.json.")) and calls[2][1] == str(tmp_path)


def test_a_scene_with_a_byte_order_mark_reads_as_without(tmp_path):
    text = (Path(scene.scene_path("tiny"))).read_text(encoding="utf-8")
    plain, marked = tmp_path / "plain.toml", tmp_path / "marked.toml"
    plain.write_text(text, encoding="utf-8")
    marked.write_bytes(b"\xef\xbb\xbf" + text.encode("utf-8"))
    assert scene.load_scene(str(marked)).to_dict() == scene.load_scene(str(plain)).to_dict()


def test_reusable_names_no_record_of_a_newer_layout_reusable_and_raises(tmp_path):
    path = _complete_record(tmp_path / "r.h5")
    with h5py.File(path, "r+") as f:
        f.attrs["layout_version"] = "9.0"
    with pytest.raises(NewerLayoutError):
        execute.reusable(path, scene.load_scene("tiny"))
    # junk versions are refused as unreadable, not as newer
    with h5py.File(path, "r+") as f:
        f.attrs["layout_version"] = "1.x"
    assert execute.reusable(path, scene.load_scene("tiny")) is False
