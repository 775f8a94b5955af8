"""A finished study read back as typed, frozen results: :func:`read_study` (``vane_dem.read_study``).

The study folder's ``summary.json`` (layout ``vane_dem_study_summary`` 1.x,
written by :mod:`vane_dem.study.summary`) becomes a :class:`StudySummary`:
the fitted and measured constants as :class:`Quantity` (value, standard
error, units, and the reason where undetermined), one :class:`StudyPoint`
per modulated point, one :class:`RunOutcome` per run and, when the study
has one, the verdict on the letter's claims (:class:`VerdictClaim`).  What
is not typed here stays reachable in ``.raw``, the summary as read.  SI
units, as named next to every number.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

from ..errors import InputError

#: the summary layout this reader reads (its major version)
LAYOUT = "vane_dem_study_summary"
LAYOUT_MAJOR = "1"


@dataclass(frozen=True)
class Quantity:
    """A number with its standard error and units, or the reason it could not be determined.

    Attributes
    ----------
    value : float or None
        None where the study could not determine it.
    stderr : float or None
        One standard error, same units.
    units : str
        SI units (``"Pa"``, ``"1/s"``, ``"1"`` for dimensionless).
    reason : str or None
        Why ``value`` is None, where the study says.
    method : str or None
        How it was measured, where the study says.
    """

    value: float | None
    stderr: float | None
    units: str
    reason: str | None = None
    method: str | None = None

    @property
    def known(self) -> bool:
        """True when the value was determined."""
        return self.value is not None

    def __str__(self) -> str:
        if self.value is None:
            return f"undetermined ({self.reason})" if self.reason else "undetermined"
        err = "" if self.stderr is None else f" +- {self.stderr:.3g}"
        units = "" if self.units in ("", "1") else f" {self.units}"
        return f"{self.value:.6g}{err}{units}"

    @classmethod
    def from_json(cls, obj: Any, units: str = "") -> Quantity:
        """From ``{value, stderr, units[, reason, method]}``, or from a bare number (no stderr)."""
        if isinstance(obj, Mapping):
            return cls(_num(obj.get("value")), _num(obj.get("stderr")), str(obj.get("units") or units),
                       obj.get("reason"), obj.get("method"))
        return cls(_num(obj), None, units)


@dataclass(frozen=True)
class StudyPoint:
    """One modulated point: what the DEM measured and what the fluidity model predicts there.

    Attributes
    ----------
    name : str
        The run's name (``mod_s4_d0.5_f100``); its record is ``runs/<name>.h5``.
    sigma0, delta : float
        Mean stress and modulation amplitude, Pa.
    freq : float
        Modulation frequency, Hz.
    waveform : str
    R_sigma : float
        Stress rate 4 delta f, Pa/s.
    status : str
        ``complete``, or why the point has no measurement.
    gamma_dot_inf : Quantity
        Secular drift (mean strain rate of the linear creep), 1/s.
    gamma_dot_inf_ci : (float, float) or None
        Its 95 % block-bootstrap interval, 1/s.
    resolved : bool or None
        Whether the drift is resolved from zero (None without a measurement).
    eta_dem, eta_pred : Quantity
        Viscosity sigma0 / gamma_dot_inf measured, and predicted by the
        secular-drift formula with the fitted constants, Pa s.
    ratio : Quantity
        eta_dem / eta_pred, dimensionless.
    regime_pred : str or None
        ``subthreshold`` or ``flow`` (sigma0 >= sigma_D).
    reason : str or None
        Why the point is incomplete or a value undetermined, where the study says.
    """

    name: str
    sigma0: float
    delta: float
    freq: float
    waveform: str
    R_sigma: float
    status: str
    gamma_dot_inf: Quantity
    gamma_dot_inf_ci: tuple[float, float] | None
    resolved: bool | None
    eta_dem: Quantity
    eta_pred: Quantity
    ratio: Quantity
    regime_pred: str | None
    reason: str | None

    @property
    def complete(self) -> bool:
        """True when the point was measured."""
        return self.status == "complete"

    @classmethod
    def from_json(cls, p: Mapping[str, Any]) -> StudyPoint:
        """From one entry of ``summary.json["points"]``."""
        ci = p.get("gamma_dot_inf_ci")
        return cls(
            name=str(p["name"]), sigma0=float(p["sigma0"]), delta=float(p["delta"]), freq=float(p["freq"]),
            waveform=str(p.get("waveform", "")), R_sigma=float(p.get("R_sigma") or math.nan),
            status=str(p.get("status", "")),
            gamma_dot_inf=Quantity(_num(p.get("gamma_dot_inf")), _num(p.get("gamma_dot_inf_stderr")), "1/s"),
            gamma_dot_inf_ci=None if not ci or None in ci else (float(ci[0]), float(ci[1])),
            resolved=p.get("resolved"),
            eta_dem=Quantity(_num(p.get("eta_dem")), _num(p.get("eta_dem_stderr")), "Pa s", p.get("eta_dem_reason")),
            eta_pred=Quantity(_num(p.get("eta_pred")), _num(p.get("eta_pred_stderr")), "Pa s",
                              p.get("eta_pred_reason")),
            ratio=Quantity(_num(p.get("ratio")), _num(p.get("ratio_stderr")), "1", p.get("ratio_reason")),
            regime_pred=p.get("regime_pred"), reason=p.get("reason"))


@dataclass(frozen=True)
class RunOutcome:
    """How one run of the study went.

    Attributes
    ----------
    name : str
    ok : bool
        The record is complete.
    reused : bool
        Taken from an earlier execution of the study.
    wall_s : float
        Wall-clock seconds it took, s.
    error : str or None
        Why it failed.
    """

    name: str
    ok: bool
    reused: bool
    wall_s: float
    error: str | None


@dataclass(frozen=True)
class VerdictClaim:
    """One claim of the letter tested on the DEM (an entry of the study's verdict).

    Attributes
    ----------
    name : str
        e.g. ``delta_exponent``, ``eta_ratio``.
    status : str
        ``agrees``, ``disagrees`` or ``unresolved``.
    estimate : float or None
        The DEM's value, in the claim's units.
    ci : (float or None, float or None)
        Its confidence interval.
    expected : float or None
        The letter's value.
    n_runs : int
        Runs behind it.
    why : str
        The reason, in words.
    """

    name: str
    status: str
    estimate: float | None
    ci: tuple[float | None, float | None]
    expected: float | None
    n_runs: int
    why: str

    @classmethod
    def from_json(cls, c: Mapping[str, Any]) -> VerdictClaim:
        ci = list(c.get("ci") or (None, None)) + [None, None]
        return cls(str(c.get("name", "")), str(c.get("status", "")), _num(c.get("estimate")),
                   (_num(ci[0]), _num(ci[1])), _num(c.get("expected")), int(c.get("n_runs") or 0),
                   str(c.get("why", "")))


@dataclass(frozen=True)
class StudySummary:
    """A study's results, typed (SI units).

    Attributes
    ----------
    path : Path
        The study folder.
    scene : str
        The scene's name.
    layout_version : str
        Of ``summary.json``.
    sigma_Y : Quantity
        Static threshold from the stress ramp, Pa.
    sigma_D, G : Quantity
        Dynamical threshold and modulus of the fitted fluidity model, Pa.
    a, r : Quantity
        Ageing and rejuvenation coefficients of the fit, dimensionless.
    points : tuple of StudyPoint
        The modulated points, in the study's order.
    runs : mapping of str to RunOutcome
        Every run, by name (read-only).
    fit_converged : bool or None
        None without a fit (then ``fit_error`` says why).
    fit_error : str or None
    verdict : tuple of VerdictClaim or None
        The claims of the letter, where the study judged them.
    raw : mapping
        ``summary.json`` as read (read-only view): everything not typed here.
    """

    path: Path
    scene: str
    layout_version: str
    sigma_Y: Quantity
    sigma_D: Quantity
    G: Quantity
    a: Quantity
    r: Quantity
    points: tuple[StudyPoint, ...]
    runs: Mapping[str, RunOutcome]
    fit_converged: bool | None
    fit_error: str | None
    verdict: tuple[VerdictClaim, ...] | None
    raw: Mapping[str, Any]

    @property
    def failed_runs(self) -> list[str]:
        """Names of the runs that failed."""
        return [k for k, v in self.runs.items() if not v.ok]

    def point(self, name: str) -> StudyPoint:
        """The point called ``name``; KeyError names the ones there are."""
        for p in self.points:
            if p.name == name:
                return p
        raise KeyError(f"no point {name!r}; the points are {', '.join(p.name for p in self.points)}")

    def record_path(self, name: str) -> Path:
        """Where run ``name``'s record is (read it with :func:`vane_dem.read_record`)."""
        if name not in self.runs:
            raise KeyError(f"no run {name!r}; the runs are {', '.join(self.runs)}")
        return self.path / "runs" / f"{name}.h5"


def read_study(study_dir: str | os.PathLike) -> StudySummary:
    """Read a finished study folder into a :class:`StudySummary`.

    Parameters
    ----------
    study_dir : path-like
        The folder ``vane-dem study SCENE --out DIR`` (or
        :func:`vane_dem.run_study`) wrote.

    Returns
    -------
    StudySummary

    Raises
    ------
    InputError
        ``study_dir`` is not a study folder: no readable ``summary.json`` of
        layout ``vane_dem_study_summary`` 1.x.
    """
    path = Path(study_dir)
    raw = _read_summary(path)
    fit = raw.get("fit")
    return StudySummary(
        path=path, scene=str(raw.get("scene", "")), layout_version=str(raw["layout_version"]),
        sigma_Y=Quantity.from_json(raw.get("sigma_Y"), "Pa"), sigma_D=Quantity.from_json(raw.get("sigma_D"), "Pa"),
        G=Quantity.from_json(raw.get("G"), "Pa"), a=Quantity.from_json(raw.get("a"), "1"),
        r=Quantity.from_json(raw.get("r"), "1"),
        points=tuple(StudyPoint.from_json(p) for p in raw.get("points") or ()),
        runs=MappingProxyType({k: RunOutcome(k, bool(v.get("ok")), bool(v.get("reused")), float(v.get("wall_s") or 0.0),
                                             v.get("error")) for k, v in (raw.get("runs") or {}).items()}),
        fit_converged=None if not isinstance(fit, Mapping) else bool(fit.get("converged", fit.get("success"))),
        fit_error=raw.get("fit_error"), verdict=_verdict(raw.get("verdict")), raw=MappingProxyType(raw))


def _read_summary(path: Path) -> dict[str, Any]:
    """``summary.json`` of a study folder, checked to be one; InputError otherwise."""
    what = "is not a vane_dem study folder"
    hint = "run `vane-dem study SCENE --out DIR` first, or give the folder it wrote"
    if not path.is_dir():
        raise InputError("DIR", str(path), f"{what} (no such folder); {hint}")
    file = path / "summary.json"
    try:
        raw = json.loads(file.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("DIR", str(path), f"{what} (no summary.json); {hint}") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InputError("DIR", str(path), f"{what}: summary.json is unreadable ({exc})") from None
    if not isinstance(raw, dict) or raw.get("layout") != LAYOUT:
        raise InputError("DIR", str(path), f"{what}: summary.json is not of layout {LAYOUT}")
    if str(raw.get("layout_version", "")).split(".")[0] != LAYOUT_MAJOR:
        raise InputError("DIR", str(path), f"summary.json has layout version {raw.get('layout_version')!r}; this "
                                           f"vane_dem reads {LAYOUT_MAJOR}.x")
    return raw


def _verdict(obj: Any) -> tuple[VerdictClaim, ...] | None:
    """The verdict's claims: a table keyed by claim name (what the study writes), a list of claim entries,
    or a table holding such a list under ``claims``."""
    if isinstance(obj, Mapping) and "claims" not in obj:
        obj = [{"name": k, **v} for k, v in obj.items() if isinstance(v, Mapping)]
    claims = obj.get("claims") if isinstance(obj, Mapping) else obj
    if not isinstance(claims, list):
        return None
    return tuple(VerdictClaim.from_json(c) for c in claims if isinstance(c, Mapping))


def _num(x: Any) -> float | None:
    """A JSON number as float; None for null (the summary writes no NaN) and for anything else."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return None
    return float(x) if math.isfinite(x) else None
