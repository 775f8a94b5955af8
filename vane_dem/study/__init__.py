"""The study: the letter's measurement end to end (threshold, creep, modulated runs, fit, comparison).

See :mod:`vane_dem.study.core` for the ``[study]`` table and the outputs.
"""

from .core import RunSpec, StudySpec, build_spec, load_study, plan, run_study

__all__ = ["RunSpec", "StudySpec", "build_spec", "load_study", "plan", "run_study"]
