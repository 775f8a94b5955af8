"""The study's result tree: one set of frozen, typed classes that ``summary.json`` serialises.

Every ``summary.json`` the code writes -- the study's own at the top of its
folder (:class:`StudySummary`, ``kind = "study"``) and each replica's in
``replicas/rNN/`` (:class:`ReplicaSummary`, ``kind = "replica"``) -- is one of
these trees, validated when it is built and written by
:meth:`ResultNode.as_json`; :func:`read_study` validates a file back into
the same classes, and :func:`json_schema` is their JSON Schema (shipped as
``summary.schema.json`` beside this module).  There is no second, mirrored
reader.

Conventions, the same in every node:

* SI units, named next to the numbers (``units`` fields);
* JSON never holds NaN: an undetermined number is ``null``, and where the
  study knows why, a ``reason`` (or ``<key>_reason``) sits next to it;
* a key that a writer leaves out is absent from the file, not ``null``
  (the field is unset, and :meth:`ResultNode.as_json` keeps it out), so an
  optional key's presence means what it meant in layout 1.x.

Why pydantic: it builds, validates, serialises and describes (JSON Schema)
one dataclass-like tree, so the writer, the reader and the published schema
cannot drift apart; hand-written ``to_dict``/``from_dict`` pairs did.

Layouts: ``vane_dem_study_summary`` 2.0 for both kinds.  Files of layout 1.x
(1.0 for a replica or a one-packing study, 1.1-1.3 for a study over
replicas) hold a subset of these keys and read into the same classes; their
kind is told by the key ``replica_list``.
"""

from .leaves import (LAYOUT, LAYOUT_VERSION, MAX_SUMMARY_BYTES, MAX_SUMMARY_DEPTH, READABLE_MAJORS, Interval,
                     Quantity, ResultNode, RunOutcome, RunsInterval, Timing, VerdictClaim)
from .over_replicas import (AvalanchesOverRuns, FitComparisonOverReplicas, FixedFitOverReplicas, PointRun, PointStates,
                            ReplicaEntry, ReplicasForTarget, StudyPoint, StudySummary, WindowOverReplicas)
from .provenance import Provenance, ProvenanceScene, TomlValue
from .reading import SCHEMA_FILE, Summary, build, check_version, json_schema, read_study, write_schema
from .rearrangements import (EventAnalysis, EventShell, EventThreshold, RateFluidityCorrelation, RearrangementRun,
                             RunFluidity)
from .replica import (AvalancheCount, CreepHold, CreepRate, DriftWindowNode, Fig3Line, FitComparison, FixedFit, FreeFit, MeasuredThreshold,
                      PackingId, ReplicaPoint, ReplicaSummary, SigmaDProfile, ThresholdProbe)

__all__ = ["AvalancheCount", "AvalanchesOverRuns", "CreepHold", "CreepRate", "DriftWindowNode", "EventAnalysis", "EventShell", "EventThreshold", "Fig3Line",
           "FitComparison", "FitComparisonOverReplicas", "FixedFit", "FixedFitOverReplicas", "FreeFit", "Interval",
           "LAYOUT", "LAYOUT_VERSION", "MAX_SUMMARY_BYTES", "MAX_SUMMARY_DEPTH", "MeasuredThreshold", "PackingId",
           "PointRun", "PointStates", "Provenance", "ProvenanceScene", "Quantity", "READABLE_MAJORS",
           "RateFluidityCorrelation", "RearrangementRun", "ReplicaEntry", "ReplicaPoint", "ReplicaSummary",
           "ReplicasForTarget", "ResultNode", "RunFluidity", "RunOutcome", "RunsInterval", "SCHEMA_FILE",
           "SigmaDProfile", "StudyPoint", "StudySummary", "Summary", "ThresholdProbe", "Timing", "TomlValue",
           "VerdictClaim", "WindowOverReplicas", "build", "check_version", "json_schema", "read_study", "write_schema"]
