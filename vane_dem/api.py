"""The entry points of ``import vane_dem`` that are more than a re-export: :func:`run_study`.

The study machinery (:func:`vane_dem.study.run_study`) takes a scene and its
validated ``[study]`` table and returns the plain summary;
:func:`run_study` here takes what a user has at hand -- a bundled name or
a TOML file, with overrides -- checks a scheduler address before any
packing work, and returns the typed :class:`~vane_dem.study.schema.StudySummary`.
"""

from __future__ import annotations

import os
from typing import Any, Mapping

from . import scene as scene_mod
from .errors import InputError, require_int
from .study.schema import StudySummary, read_study


def run_study(scene: str | os.PathLike | scene_mod.Scene, out_dir: str | os.PathLike, *,
              overrides: Mapping[str, Any] | None = None, spec: Any = None, workers: int | None = None,
              scheduler: str | None = None, progress: bool = False, runner: Any = None) -> StudySummary:
    """Run (or resume) the study of a scene and read its results back.

    Parameters
    ----------
    scene : str, path-like or Scene
        A bundled scene name (``"demo"``, ``"tiny"``) or a TOML file with a
        ``[study]`` table; or a loaded :class:`~vane_dem.scene.Scene`, which
        then needs ``spec``.
    out_dir : path-like
        Output folder; complete records of the same scene already there are
        reused, so an interrupted study resumes.
    overrides : mapping, optional
        ``{"section.field": value}`` as ``--set`` gives them, ``study.<field>``
        included (with a name or a file only).
    spec : StudySpec or mapping, optional
        The ``[study]`` table, validated or raw (with a Scene only).
    workers : int, optional
        Local worker processes (default: the cores).
    scheduler : str, optional
        Dask scheduler address (``tcp://HOST:8786``): checked first, within a
        few seconds, and refused before any packing work if no scheduler
        answers there (needs ``vane_dem[dask]``).
    progress : bool
        Progress on stderr.
    runner : Runner, optional
        What turns a run's scene into a record (default: LAMMPS);
        see :mod:`vane_dem.study.running.runner`.

    Returns
    -------
    StudySummary
        :func:`read_study` of ``out_dir`` once the study is written.

    Raises
    ------
    InputError
        Bad scene, table, overrides, worker count or scheduler; before any run.
    RunError
        The packing could not be prepared.
    """
    from . import study
    from .study.running.execute import check_scheduler

    sc, table = _scene_and_spec(scene, overrides, spec)
    if workers is not None:
        require_int("workers", workers, lo=1)
    if scheduler is not None:
        scheduler = check_scheduler(scheduler)
    study.run_study(sc, table, out_dir, runner=runner, workers=workers, scheduler=scheduler, progress=progress)
    return read_study(out_dir)  # as a reader of the folder sees it (the same tree the study returned)


def _scene_and_spec(scene, overrides, spec):
    """The scene and its validated study table, from whichever form the caller gave."""
    from .study.specify.spec import StudySpec, build_spec, load_study

    if isinstance(scene, scene_mod.Scene):
        if overrides:
            raise InputError("overrides", dict(overrides), "go with a scene name or file; apply them to a Scene "
                                                            "with vane_dem.scene.with_overrides")
        if spec is None:
            raise InputError("spec", None, "a Scene needs its [study] table: a StudySpec or a mapping")
        return scene, spec if isinstance(spec, StudySpec) else build_spec(spec, scene)
    if spec is not None:
        raise InputError("spec", spec, "goes with a Scene; with a name or file the [study] table is the file's "
                                       "(override fields with study.<field>)")
    return load_study(scene, overrides)
