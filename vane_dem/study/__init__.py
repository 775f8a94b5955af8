"""The study: sigma_Y, creep holds, modulated runs, the fluidity fit and the secular-drift comparison.

A study is a scene with a ``[study]`` table (:mod:`~vane_dem.study.specify.spec`).
:func:`run_study` plans its runs (:mod:`~vane_dem.study.specify.plan`), runs what is
not already complete through a runner (:mod:`~vane_dem.study.running.runner`,
:mod:`~vane_dem.study.running.execute`), analyses the records in stages that each
return a typed result (:mod:`~vane_dem.study.per_replica.analyse`,
:mod:`~vane_dem.study.per_replica.events`, :mod:`~vane_dem.study.per_replica.results`) and writes the
products from those results (:mod:`~vane_dem.study.products.per_replica`).  Over
several packings, :mod:`~vane_dem.study.replicated` runs every replica and
:mod:`~vane_dem.study.over_replicas.aggregate` and :mod:`~vane_dem.study.judging.verdict` judge the
letter's claims; with ``max_periods`` :mod:`~vane_dem.study.running.lengths`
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
from .specify.plan import RunSpec, plan_runs
from .per_replica.results import StudyResults
from .running.runner import LammpsRunner, Runner
from .schema import ReplicaSummary, StudySummary, read_study
from .specify.spec import StudySpec, build_spec, load_study

__all__ = ["LammpsRunner", "ReplicaSummary", "RunSpec", "Runner", "StudyResults", "StudySpec", "StudySummary",
           "build_spec", "load_study", "plan_runs", "read_study", "run_study"]
