"""Shared fixtures: one packing cache per test session (the tiny packing is prepared once)."""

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
