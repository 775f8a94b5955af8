"""Whole HDF5 trees: a study's ``study.h5``, written at once and atomically, every numeric dataset checksummed."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Mapping

import h5py
import numpy as np

from ..errors import DamagedFileError
from .files import atomic_path, now, to_json
from .records import (STUDY_LAYOUT_NAME, STUDY_LAYOUT_VERSION, _verified, check_hdf5_file, check_layout_version,
                      create_checked)

# --------------------------------------------------------------------------
# whole HDF5 trees (study files)


@dataclass(frozen=True)
class ExternalLink:
    """A node of a study tree that links to a group of another HDF5 file.

    ``file`` is relative to the folder of the file that holds the link (HDF5
    looks there after the working directory), so a study folder can be moved
    whole.
    """

    file: str
    path: str = "/"


def _write_node(g: "h5py.Group", node: Mapping[str, Any]) -> None:
    for key, value in node.items():
        if isinstance(value, ExternalLink):
            g[key] = h5py.ExternalLink(value.file, value.path)
            continue
        if key == "@attrs":
            for ak, av in value.items():
                if isinstance(av, (str, int, float, np.integer, np.floating)) and not isinstance(av, bool):
                    g.attrs[ak] = av
                else:
                    g.attrs[ak] = to_json(av, indent=None)
        elif isinstance(value, Mapping):
            _write_node(g.create_group(key), value)
        elif isinstance(value, tuple) and len(value) == 2 and isinstance(value[1], str):
            d = create_checked(g, key, np.asarray(value[0]))
            d.attrs["units"] = value[1]
        elif isinstance(value, str):
            g.create_dataset(key, data=value, dtype=h5py.string_dtype("utf-8"))
        else:
            raise TypeError(f"{key}: a tree node must be a mapping, (array, units) or str, not {type(value).__name__}")


def write_tree(path: str | os.PathLike, tree: Mapping[str, Any], *, kind: str = "study") -> Path:
    """Write a nested mapping to an HDF5 file atomically (the study layout of :mod:`vane_dem.storage`).

    Parameters
    ----------
    path : path-like
    tree : mapping
        ``{"@attrs": {...}}`` sets attributes (non-scalars as JSON strings);
        a mapping value is a group; ``(array, units)`` a dataset with a
        ``units`` attribute; a ``str`` a string dataset; an
        :class:`ExternalLink` a link to another file's group.
    kind : str
        Root attribute ``kind``.
    """
    path = Path(path)
    with atomic_path(path) as tmp:
        # the latest format checksums the metadata (attributes, object headers) as fletcher32 does the data
        with h5py.File(tmp, "w", libver="latest") as f:
            f.attrs["layout"] = STUDY_LAYOUT_NAME
            f.attrs["layout_version"] = STUDY_LAYOUT_VERSION
            f.attrs["kind"] = kind
            f.attrs["units_system"] = "SI"
            f.attrs["created"] = now()
            _write_node(f, tree)
    return path


def verify_tree(path: str | os.PathLike) -> Path:
    """Read every dataset of a study file (:func:`write_tree`), verifying its checksum; return the path.

    External links (a study's replicas) are not followed: each replica's
    file is verified on its own.

    Raises
    ------
    DamagedFileError
        Cut short, unreadable, or a dataset that fails its checksum (one line naming it).
    NewerLayoutError
        Written by a newer vane_dem.
    """
    path = check_hdf5_file(path)
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("layout") != STUDY_LAYOUT_NAME:
                raise ValueError(f"{path} is not a vane_dem study file")
            check_layout_version(path, str(f.attrs.get("layout_version", "")), STUDY_LAYOUT_VERSION)
            for d in _datasets(f):
                _verified(d, path)
    except (OSError, KeyError, TypeError) as exc:
        raise DamagedFileError(path, f"cannot be read: {' '.join(str(exc).split())}") from None
    return path


def _datasets(g: h5py.Group) -> Iterator[h5py.Dataset]:
    """Every dataset below ``g`` reached by hard links (an external link leads to another file)."""
    for name in g:
        if not isinstance(g.get(name, getlink=True), h5py.HardLink):
            continue
        node = g[name]
        if isinstance(node, h5py.Group):
            yield from _datasets(node)
        else:
            yield node
