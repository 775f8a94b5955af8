"""vane_dem: an emulator of an Atwood-driven granular vane rheometer.

Two halves share one package:

* :mod:`vane_dem.fluidity` -- the fluidity model of the secular-drift letter
  (Pons et al.), its integrators, closed forms and exact periodic steady state;
* the DEM emulator -- a rigid four-blade vane in a LAMMPS granular packing,
  driven by the torque of a hanging mass modulated by buoyancy.

All quantities are SI inside the package (m, kg, s, Pa, rad, N m).

Python API
----------
The names below are imported on first use (PEP 562), so ``import vane_dem``
loads neither numpy nor LAMMPS.

Scenes and the DEM
    :func:`load_scene` (a bundled name or a TOML file, with overrides),
    :func:`prepare` (pour, settle, place the vane; cached), :func:`run` (the
    Atwood-driven run recorded to HDF5), :func:`read_record`.
The study
    :func:`run_study` (the letter's measurement end to end) and
    :func:`read_study` (a study folder's summary.json as the typed result
    tree :class:`StudySummary`, with :class:`StudyPoint`, :class:`Interval`
    and :class:`VerdictClaim`; each replica's :class:`ReplicaSummary`, with
    :class:`ReplicaPoint` and :class:`Quantity`).
The fluidity model
    :class:`SimpleModel`, :class:`GeneralModel`; stress histories
    :class:`Constant`, :class:`Ramp`, :class:`Sine`, :class:`Triangle`,
    :class:`BandNoise`, :class:`Sampled`, :class:`Sequence`,
    :func:`modulation`, :func:`letter_protocol`, :func:`rms_rate` (the
    stress rate the closed forms take); :func:`predict` (closed forms),
    :func:`steady_state` (exact periodic steady state), :func:`simulate`
    (integration in chunks).
Errors
    :class:`InputError` (refused input; the CLI's exit code 2),
    :class:`RunError` (a run that failed; exit code 1), both
    :class:`VaneDemError`.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.2.0"

#: public name -> the module that defines it (imported on first access)
_EXPORTS = {
    "load_scene": "vane_dem.scene",
    "Scene": "vane_dem.scene",
    "prepare": "vane_dem.dem",
    "run": "vane_dem.dem",
    "read_record": "vane_dem.storage",
    "run_study": "vane_dem.api",
    "read_study": "vane_dem.study.schema",
    "StudySummary": "vane_dem.study.schema",
    "StudyPoint": "vane_dem.study.schema",
    "ReplicaSummary": "vane_dem.study.schema",
    "ReplicaPoint": "vane_dem.study.schema",
    "Interval": "vane_dem.study.schema",
    "Quantity": "vane_dem.study.schema",
    "VerdictClaim": "vane_dem.study.schema",
    "SimpleModel": "vane_dem.fluidity.models",
    "GeneralModel": "vane_dem.fluidity.models",
    "Constant": "vane_dem.fluidity.stress",
    "Ramp": "vane_dem.fluidity.stress",
    "Sine": "vane_dem.fluidity.stress",
    "Triangle": "vane_dem.fluidity.stress",
    "BandNoise": "vane_dem.fluidity.stress",
    "Sampled": "vane_dem.fluidity.stress",
    "Sequence": "vane_dem.fluidity.stress",
    "modulation": "vane_dem.fluidity.stress",
    "letter_protocol": "vane_dem.fluidity.stress",
    "rms_rate": "vane_dem.fluidity.stress",
    "predict": "vane_dem.fluidity.theory",
    "steady_state": "vane_dem.fluidity.steady",
    "simulate": "vane_dem.fluidity.simulate",
    "InputError": "vane_dem.errors",
    "RunError": "vane_dem.errors",
    "VaneDemError": "vane_dem.errors",
}

__all__ = ["__version__", *_EXPORTS]

if TYPE_CHECKING:  # for type checkers and IDEs; at run time __getattr__ imports on demand
    from .api import run_study
    from .dem import prepare, run
    from .errors import InputError, RunError, VaneDemError
    from .fluidity.models import GeneralModel, SimpleModel
    from .fluidity.simulate import simulate
    from .fluidity.steady import steady_state
    from .fluidity.stress import (BandNoise, Constant, Ramp, Sampled, Sequence, Sine, Triangle, letter_protocol,
                                  modulation, rms_rate)
    from .fluidity.theory import predict
    from .scene import Scene, load_scene
    from .storage import read_record
    from .study.schema import (Interval, Quantity, ReplicaPoint, ReplicaSummary, StudyPoint, StudySummary,
                               VerdictClaim, read_study)


def __getattr__(name: str) -> Any:
    # PEP 562: the first access imports the defining module, later ones find the name in globals()
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'vane_dem' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
