"""A study's runs go to a Dask cluster with ``--scheduler`` (a local cluster on loopback here).

One LAMMPS rank is deterministic, so the Dask study of the tiny scene must
be the local-pool study of the same scene: the same records, hence the same
summary (wall times aside).
"""

import pytest

from vane_dem import cli
from study_helpers import TINY, assert_same_one_packing_study, local_tiny_study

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
    summary = assert_same_one_packing_study(local, out)  # the one packing's records and summary
    assert set(summary["runs"]) == {"ramp", "creep_s2", "mod_s2_d0.2_f400"}
