"""A study's runs go to a Dask cluster with ``--scheduler`` (a local cluster on loopback here).

One LAMMPS rank is deterministic, so the Dask study of the tiny scene must
be the local-pool study of the same scene: the same records, hence the same
summary (wall times aside).
"""

import numpy as np
import pytest

from vane_dem import cli, storage
from study_helpers import TINY, local_tiny_study, read_summary, summary_differences

pytestmark = pytest.mark.lammps


def test_dask_study_is_the_local_study(tmp_path, tmp_path_factory):
    distributed = pytest.importorskip("dask.distributed")
    local = local_tiny_study(tmp_path_factory)
    out = tmp_path / "study"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        rc = cli.main(["study", "tiny", "--out", str(out), "--scheduler", cluster.scheduler_address, "--quiet", *TINY])
        assert rc == 0
        with distributed.Client(cluster.scheduler_address) as client:
            # the three runs really went through the cluster's worker
            executed = client.run(lambda dask_worker: dask_worker.state.executed_count)
            assert sum(executed.values()) >= 3, executed
    local, out = local / "replicas" / "r00", out / "replicas" / "r00"  # the one packing's records and summary
    summary = read_summary(out)
    assert set(summary["runs"]) == {"ramp", "creep_s2", "mod_s2_d0.2_f400"}
    assert all(not v["reused"] and v["ok"] for v in summary["runs"].values()), summary["runs"]
    for name in summary["runs"]:
        a, b = (storage.read_record(d / "runs" / f"{name}.h5") for d in (local, out))
        assert a.status == b.status and a.status.startswith("complete")
        for k in a.timeseries:
            if k != "wall_time":
                np.testing.assert_array_equal(a[k], b[k], err_msg=f"{name}: {k}")
    assert summary_differences(read_summary(local), summary) == []
