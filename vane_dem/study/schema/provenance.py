"""Where a summary comes from: the typed node of :func:`vane_dem.provenance.collect`."""

from __future__ import annotations

from typing import Annotated, Union

from pydantic import Field
from typing_extensions import TypeAliasType

from .leaves import Count, ResultNode

#: a ``--set`` override's value as TOML reads it (:func:`vane_dem.scene.loading.parse_override`): a string (a bare
#: word, or ``"inf"``/``"-inf"``/``"nan"`` for a non-finite float, :func:`vane_dem.provenance.json_safe`), a boolean,
#: a number, an array or an inline table of such values
TomlValue = TypeAliasType("TomlValue", "Union[str, bool, int, float, list[TomlValue], dict[str, TomlValue]]")


class ProvenanceScene(ResultNode):
    """The scene a result ran on: its name, its origin (a bundled scene's name or the file's path) and its TOML text."""

    name: str
    origin: str
    text: str


class Provenance(ResultNode):
    """Where a result comes from (:func:`vane_dem.provenance.collect`): code, machine, invocation, scene.

    ``vane_dem`` and ``git_commit`` (with ``+dirty`` for local changes; null
    outside a checkout) name the code; ``lammps_version`` is
    ``lammps.version()`` of the instance that ran (null where no DEM ran
    in this process) on ``mpi_ranks`` MPI ranks; ``packages`` maps each
    dependency's distribution name to its installed version (null where not
    installed); ``python``, ``platform``, ``host`` and ``pid`` the process;
    ``started`` its ISO 8601 start time; ``command_line`` and ``overrides``
    (``--set`` dotted key to value) the invocation; ``scene`` where one was
    given.
    """

    vane_dem: str
    git_commit: str | None
    lammps_version: int | None
    mpi_ranks: Annotated[int, Field(ge=1)]
    packages: dict[str, str | None]
    python: str
    platform: str
    host: str
    pid: Count
    started: str
    command_line: list[str]
    overrides: dict[str, TomlValue]
    scene: ProvenanceScene | None = None
