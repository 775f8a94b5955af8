"""A study killed with SIGKILL mid-way resumes and reuses every run that had finished."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from vane_dem import cli, storage
from study_helpers import TINY

pytestmark = [pytest.mark.lammps, pytest.mark.slow]


def _complete_runs(run_dir):
    done = {}
    for p in run_dir.glob("*.h5"):
        try:
            if storage.read_record(p).status.startswith("complete"):
                done[p.stem] = p.stat().st_mtime_ns
        except (OSError, ValueError, KeyError):
            pass  # still being created
    return done


def test_study_survives_sigkill(tmp_path):
    out = tmp_path / "study"
    # the CLI's own entry point (vane_dem.cli is a package without __main__, so not "python -m vane_dem.cli")
    cmd = [sys.executable, "-c", "import sys; from vane_dem.cli import main; sys.exit(main())",
           "study", "tiny", "--out", str(out), "--workers", "1", "--quiet", *TINY]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 300
    done = {}
    while time.monotonic() < deadline and proc.poll() is None:
        done = _complete_runs(out / "replicas" / "r00" / "runs")
        if done:
            break
        time.sleep(0.2)
    assert proc.poll() is None and done, "the study ended before a run completed; make it longer"
    os.killpg(proc.pid, signal.SIGKILL)  # the study and its worker processes
    proc.wait()
    assert not (out / "summary.json").exists()
    assert cli.main(["study", "tiny", "--out", str(out), "--workers", "1", "--quiet", *TINY]) == 0
    summary = json.loads((out / "summary.json").read_text())
    for name, mtime in done.items():
        assert summary["runs"][f"r00/{name}"]["reused"], name
        assert (out / "replicas" / "r00" / "runs" / f"{name}.h5").stat().st_mtime_ns == mtime
    assert (out / "report.md").is_file() and (out / "study.h5").is_file()
