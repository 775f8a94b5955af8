"""Either kind of summary.json built, described (JSON Schema) and read back strictly."""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path
from typing import Annotated, Any, Union

from pydantic import Discriminator, Tag, TypeAdapter, ValidationError

from ...errors import InputError, NewerLayoutError
from .leaves import LAYOUT, LAYOUT_VERSION, MAX_SUMMARY_BYTES, MAX_SUMMARY_DEPTH, READABLE_MAJORS
from .over_replicas import StudySummary
from .replica import ReplicaSummary

def _kind(obj: Any) -> str:
    # a 1.x file has no ``kind``: a study over replicas is the one with a replica list
    if isinstance(obj, dict):
        return obj.get("kind") or ("study" if "replica_list" in obj else "replica")
    return getattr(obj, "kind", "replica")


#: either kind of summary.json, told apart by ``kind`` (or, in layout 1.x, by ``replica_list``)
Summary = Annotated[Union[Annotated[StudySummary, Tag("study")], Annotated[ReplicaSummary, Tag("replica")]],
                    Discriminator(_kind)]
_ADAPTER: TypeAdapter = TypeAdapter(Summary)


def build(data: dict[str, Any]) -> StudySummary | ReplicaSummary:
    """A summary tree from the JSON data a writer assembled, validated (a writer's mistake raises here)."""
    return _ADAPTER.validate_python(data)


def json_schema() -> dict[str, Any]:
    """The JSON Schema of summary.json (both kinds), generated from these classes."""
    schema = _ADAPTER.json_schema(mode="validation")
    schema.update({"$schema": "https://json-schema.org/draft/2020-12/schema", "title": f"{LAYOUT} {LAYOUT_VERSION}",
                   "description": "summary.json of a vane_dem study folder (kind 'study') or of one of its "
                                  "replicas (kind 'replica'); SI units, named next to the numbers."})
    return schema


#: where the shipped schema lives (tests check it equals :func:`json_schema`)
SCHEMA_FILE = Path(__file__).parent.parent / "summary.schema.json"


def read_study(study_dir: str | os.PathLike) -> StudySummary | ReplicaSummary:
    """The ``summary.json`` of a study folder (or of one replica's folder), typed.

    Parameters
    ----------
    study_dir : path-like
        A folder written by ``vane-dem study`` (or one of its ``replicas/rNN``).

    Returns
    -------
    StudySummary or ReplicaSummary
        By the file's ``kind``; its :attr:`~_Summary.path` is ``study_dir``.

    Raises
    ------
    InputError
        If the folder has no readable summary.json, or one of another
        layout, version or shape (one line naming the folder and what is wrong).
    """
    folder = Path(study_dir)
    file = folder / "summary.json"
    if not folder.is_dir():
        raise InputError("DIR", str(folder), "is not a study folder (no such directory)")
    text, raw = _strict_json(folder, file)
    if not isinstance(raw, dict) or raw.get("layout") != LAYOUT:
        raise InputError("DIR", str(folder), f"summary.json is not a vane_dem study summary (layout {LAYOUT!r})")
    version = raw.get("layout_version")
    check_version(folder, version)
    try:
        # strict: a number is a JSON number (not true, not "14.0"), a string a string; JSON arrays are tuples
        summary = _ADAPTER.validate_json(text, strict=True)
    except ValidationError as exc:
        first, n = exc.errors()[0], exc.error_count()
        where = ".".join(str(x) for x in first["loc"][1:])  # [0] is the kind, the union's tag
        raise InputError("DIR", str(folder), f"summary.json does not match layout {version} of a {_kind(raw)} "
                                             f"({n} problem{'s' if n > 1 else ''}; first at {where}: "
                                             f"{first['msg']})") from None
    summary._folder = folder
    return summary


def check_version(folder: Path, version: Any) -> None:
    """Refuse a summary.json whose layout version this vane_dem does not read: one line, exit 2.

    Raises
    ------
    NewerLayoutError
        A higher major version than :data:`LAYOUT_VERSION`'s (a newer vane_dem wrote it; a study refuses
        to write over it).
    InputError
        Not ``<major>.<minor>``, or a major number not in :data:`READABLE_MAJORS`.
    """
    reads = " and ".join(m + ".x" for m in READABLE_MAJORS)
    text = version if isinstance(version, str) else ""
    m = re.fullmatch(r"([0-9]+)\.[0-9]+", text)
    if m is not None and int(m.group(1)) > int(LAYOUT_VERSION.split(".")[0]):
        raise NewerLayoutError(folder / "summary.json", text, reads)
    if m is None or m.group(1) not in READABLE_MAJORS:
        raise InputError("DIR", str(folder), f"summary.json has layout version {version!r}; this vane_dem reads {reads}")


def _refuse_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number (JSON has no NaN or Infinity; an undetermined number is null)")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text} is beyond a double's range")
    return value


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > 18:  # beyond a 64-bit integer: no count or seed of a study is
        raise ValueError(f"the integer {text[:24]}... has {len(text)} digits")
    return int(text)


def _too_deep(obj: Any) -> bool:
    """Whether JSON containers nest more than :data:`MAX_SUMMARY_DEPTH` deep in ``obj`` (without recursion)."""
    stack = [(obj, 0)]
    while stack:
        node, d = stack.pop()
        if isinstance(node, (dict, list)):
            if d >= MAX_SUMMARY_DEPTH:  # a container at 0-based depth d nests d + 1 deep
                return True
            stack.extend((v, d + 1) for v in (node.values() if isinstance(node, dict) else node))
    return False


def _strict_json(folder: Path, file: Path) -> tuple[str, Any]:
    """summary.json's text and data, read strictly: bounded size and depth, finite numbers, no NaN or Infinity."""
    try:
        size = file.stat().st_size
    except FileNotFoundError:
        raise InputError("DIR", str(folder), "has no summary.json (not a finished study)") from None
    except OSError as exc:
        raise InputError("DIR", str(folder), f"summary.json cannot be read ({exc})") from None
    if size > MAX_SUMMARY_BYTES:
        raise InputError("DIR", str(folder), f"summary.json has {size} bytes, more than the {MAX_SUMMARY_BYTES} "
                                             f"a study summary can have")
    try:
        text = file.read_text(encoding="utf-8")
        raw = json.loads(text, parse_constant=_refuse_constant, parse_float=_finite_float, parse_int=_bounded_int)
    except RecursionError:
        raise InputError("DIR", str(folder), f"summary.json nests deeper than a study summary can "
                                             f"({MAX_SUMMARY_DEPTH} levels)") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:  # json.JSONDecodeError is a ValueError
        raise InputError("DIR", str(folder), f"summary.json cannot be read ({' '.join(str(exc).split())})") from None
    if _too_deep(raw):
        raise InputError("DIR", str(folder), f"summary.json nests deeper than a study summary can "
                                             f"({MAX_SUMMARY_DEPTH} levels)")
    return text, raw


def write_schema(path: str | os.PathLike = SCHEMA_FILE) -> Path:
    """Write :func:`json_schema` to ``path`` (by default the file shipped in the package, which a test keeps equal)."""
    from ... import storage

    return storage.write_json(path, json_schema())
