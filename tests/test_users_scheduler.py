"""``vane-dem study --scheduler ADDRESS``: a bad address is refused in one line, in seconds, before any packing."""

import socket
import subprocess
import sys
import time

import pytest

from vane_dem import cli
from vane_dem.errors import InputError
from vane_dem.study.running.execute import check_scheduler

pytest.importorskip("distributed")


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]  # closed once the block ends: nothing listens there


def _refused(capsys, address, tmp_path, no_lammps):
    t0 = time.perf_counter()
    rc = cli.main(["study", "demo", "--out", str(tmp_path / "out"), "--scheduler", address, "--quiet"])
    wall = time.perf_counter() - t0
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2, err
    assert len(err) == 1, err
    assert "--scheduler" in err[0] and address in err[0]
    assert wall < 10, wall
    assert not no_lammps
    assert not (tmp_path / "out").exists()
    return err[0]


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:1", "closed"])
def test_closed_loopback_port_is_refused_at_once(address, capsys, tmp_path, no_lammps):
    address = f"tcp://127.0.0.1:{_closed_port()}" if address == "closed" else address
    line = _refused(capsys, address, tmp_path, no_lammps)
    assert "connection" in line.lower()


def test_bogus_scheme_is_refused(capsys, tmp_path, no_lammps):
    line = _refused(capsys, "bogus://x", tmp_path, no_lammps)
    assert "scheme" in line and "tcp://" in line  # says what is allowed


@pytest.mark.parametrize("address,words", [("tcp://127.0.0.1", "HOST:PORT"), ("tcp://127.0.0.1:port", "HOST:PORT"),
                                           ("tcp://no-such-host.invalid:8786", "not found")])
def test_malformed_address_is_refused(address, words, capsys, tmp_path, no_lammps):
    assert words in _refused(capsys, address, tmp_path, no_lammps)


def test_a_listener_that_is_not_a_scheduler_is_refused_within_the_timeout():
    with socket.socket() as s:  # accepts connections (backlog) and never says a word
        s.bind(("127.0.0.1", 0))
        s.listen()
        t0 = time.perf_counter()
        with pytest.raises(InputError, match="--scheduler"):
            check_scheduler(f"tcp://127.0.0.1:{s.getsockname()[1]}", timeout=1.0)
        assert time.perf_counter() - t0 < 5


def test_a_running_scheduler_is_accepted():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=0, processes=False, protocol="tcp://", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        addr = cluster.scheduler_address
        assert check_scheduler(addr) == addr


def test_without_dask_the_refusal_says_what_to_install(tmp_path):
    code = ("import sys\n"
            "for m in [k for k in sys.modules if k == 'distributed' or k.startswith(('distributed.', 'dask'))]:\n"
            "    del sys.modules[m]\n"
            "sys.modules['distributed'] = None\n"
            "sys.modules['dask.distributed'] = None\n"
            "from vane_dem import cli\n"
            f"sys.exit(cli.main(['study', 'demo', '--out', {str(tmp_path / 'o')!r}, '--scheduler', 'tcp://127.0.0.1:1']))\n")
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert time.perf_counter() - t0 < 10
    err = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr
    assert len(err) == 1 and "vane_dem[dask]" in err[0] and "--scheduler" in err[0], err
