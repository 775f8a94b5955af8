"""The study: sigma_Y, creep holds, modulated runs, the fluidity fit and the secular-drift comparison.

A study is a scene with a ``[study]`` table (:mod:`~vane_dem.study.spec`).
:func:`run_study` plans its runs (:mod:`~vane_dem.study.plan`), runs what is
not already complete through a runner (:mod:`~vane_dem.study.runner`,
:mod:`~vane_dem.study.execute`), analyses the records in stages that each
return a typed result (:mod:`~vane_dem.study.analyse`,
:mod:`~vane_dem.study.events`, :mod:`~vane_dem.study.results`) and writes the
products from those results (:mod:`~vane_dem.study.products`).  Over
several packings, :mod:`~vane_dem.study.replicated` runs every replica and
:mod:`~vane_dem.study.aggregate` and :mod:`~vane_dem.study.verdict` judge the
letter's claims; with ``max_periods`` :mod:`~vane_dem.study.lengths`
lengthens undecided runs until their state is decided.

Outputs in DIR, the same for one packing as for many: at the top
``summary.json`` (the result tree of :mod:`~vane_dem.study.schema`, read back
by :func:`~vane_dem.study.schema.read_study`), ``study.h5``, ``points.csv``,
``report.md`` and ``fig_replicas.png``; per packing, in ``replicas/rNN/``,
``runs/<name>.h5`` (the raw records; a record whose status is ``complete``
and whose scene is the one asked for is reused on a rerun, so an
interrupted study resumes), ``csv/<name>.csv``, the packing's own
``summary.json``, ``study.h5``, ``points.csv``, ``report.md`` and
``fig_*.png``.  With ``sampling.dump_interval > 0`` every run also writes
``runs/<name>.dump`` and the study adds the D2min rearrangement rate of each
creep / modulated run, its space-time maps (``fig_events_<name>.png``,
``fig_events_rate.png``) and its correlation with the fitted fluidity f(t)
(``summary.json`` ``rearrangements``).
"""

from .pipeline import run_study
from .plan import RunSpec, plan_runs
from .results import StudyResults
from .runner import LammpsRunner, Runner
from .schema import ReplicaSummary, StudySummary, read_study
from .spec import StudySpec, build_spec, load_study

__all__ = ["LammpsRunner", "ReplicaSummary", "RunSpec", "Runner", "StudyResults", "StudySpec", "StudySummary",
           "build_spec", "load_study", "plan_runs", "read_study", "run_study"]
