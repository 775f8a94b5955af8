"""Shared fixtures: one packing cache per test session (the tiny packing is prepared once); ``no_lammps``."""

import os

import pytest


@pytest.fixture(scope="session", autouse=True)
def _packing_cache(tmp_path_factory):
    old = os.environ.get("VANE_DEM_CACHE")
    os.environ["VANE_DEM_CACHE"] = str(tmp_path_factory.mktemp("packings"))
    yield
    if old is None:
        os.environ.pop("VANE_DEM_CACHE", None)
    else:
        os.environ["VANE_DEM_CACHE"] = old


@pytest.fixture
def no_lammps(monkeypatch):
    """LAMMPS must not start, nor a study prepare a packing: either raises AssertionError.

    Patches :func:`vane_dem.dem.profile.new_lammps` (where every LAMMPS
    instance is made) and :meth:`vane_dem.study.running.runner.LammpsRunner.prepare`.
    Returns the list of what was attempted (``"new_lammps"`` or ``"prepare"``,
    one entry per attempt): empty when nothing tried to start.
    """
    from vane_dem.dem import profile
    from vane_dem.study.running import runner

    calls = []

    def refuse(what):
        def guard(*args, **kwargs):
            calls.append(what)
            raise AssertionError(f"LAMMPS must not start here, nor a packing be prepared ({what} was called)")
        return guard

    monkeypatch.setattr(profile, "new_lammps", refuse("new_lammps"))
    monkeypatch.setattr(runner.LammpsRunner, "prepare", refuse("prepare"))
    return calls
