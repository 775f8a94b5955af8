"""A study's runs go to a Dask cluster with ``--scheduler`` (a local cluster on loopback here)."""

import json

import pytest

from vane_dem import cli, storage
from test_study_e2e import TINY

pytestmark = pytest.mark.lammps


def test_study_runs_through_a_dask_scheduler(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        out = tmp_path / "study"
        rc = cli.main(["study", "tiny", "--out", str(out), "--scheduler", cluster.scheduler_address, "--quiet", *TINY])
        assert rc == 0
        with distributed.Client(cluster.scheduler_address) as client:
            # the three runs really went through the cluster's worker
            executed = client.run(lambda dask_worker: dask_worker.state.executed_count)
            assert sum(executed.values()) >= 3, executed
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["runs"]) == {"ramp", "creep_s2", "mod_s2_d0.2_f400"}
    for name, info in summary["runs"].items():
        assert not info["reused"] and info["ok"], (name, info)
        assert storage.read_record(out / "runs" / f"{name}.h5").status.startswith("complete")
    assert summary["sigma_Y"]["value"] > 0 and len(summary["points"]) == 1
