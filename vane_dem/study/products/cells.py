"""How a number reads in a report's table cell: the formatting both reports and :mod:`.tables` share.

One packing's report (:mod:`.report`) marks an undetermined number "—"
(:func:`fmt`); the report over replicas "-" (:func:`cell`).  They sit here,
apart from the reports, so that the tables (:mod:`.tables`) and the reports'
prose read numbers the same way without importing each other.
"""

from __future__ import annotations

import math
from typing import Any


def unbounded(value: float | None, stderr: float | None) -> bool:
    """Whether a standard error bounds nothing: not finite, or at least the value itself.

    At a relative error of 100 % the 95 % interval value ± 2 stderr reaches
    below zero, so for a positive quantity (every fitted parameter, every
    viscosity) it says no more than "somewhere above zero"; a number such as
    ± 5e8 on 5e4 Pa would only look like a measurement.
    """
    if value is None or stderr is None:
        return False
    return not (math.isfinite(stderr) and math.isfinite(value)) or abs(stderr) >= abs(value) > 0


def pm(value: float, stderr: float | None, digits: int = 3) -> str:
    """``value ± stderr``; ``value (unbounded)`` where the error bounds nothing; ``value`` without one."""
    s = f"{value:.{digits}g}"
    if stderr is None or (isinstance(stderr, float) and math.isnan(stderr)):
        return s
    return s + (" (unbounded)" if unbounded(value, stderr) else f" ± {stderr:.2g}")


def fmt(x: float | None, digits: int = 3) -> str:
    """``x`` to ``digits`` significant figures; "—" where undetermined (None or not finite)."""
    return "—" if x is None or not math.isfinite(x) else f"{x:.{digits}g}"


def as_float(x: float | None) -> float:
    """A number of the result tree as a float: its null (an undetermined number; JSON has no NaN) as NaN."""
    return math.nan if x is None else x


def finite(x: float | None) -> float | None:
    """``x`` where it is a finite number, else None."""
    return x if x is not None and math.isfinite(x) else None


def cell(x: Any, spec: str = ".3g") -> str:
    """``x`` in the format ``spec``; "-" where undetermined (None or a float not finite)."""
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def has_ci(ci: Any) -> bool:
    """Whether an interval has both ends, finite."""
    return bool(ci) and all(v is not None and math.isfinite(v) for v in ci)


def ci(bounds: Any, spec: str = ".3g") -> str:
    """`` [lo, hi]`` where both ends are known, else nothing (the report says once why there is no interval)."""
    return f" [{cell(bounds[0], spec)}, {cell(bounds[1], spec)}]" if has_ci(bounds) else ""
