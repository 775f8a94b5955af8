"""Exceptions shared by the package, with the exit codes the CLI maps them to.

The CLI follows a plain convention: exit 0 on success, 1 when a run failed
(engine trouble, a diverging body), 2 when the input was refused before any
expensive work started.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

EXIT_OK = 0
EXIT_RUN_FAILED = 1
EXIT_BAD_INPUT = 2


class VaneDemError(Exception):
    """Base class of every error raised on purpose by vane_dem."""

    exit_code = EXIT_RUN_FAILED


class InputError(VaneDemError, ValueError):
    """Bad input, refused before any expensive work starts.

    Parameters
    ----------
    field : str
        Dotted name of the offending field or CLI argument (``grains.count``,
        ``--delta``).
    value : Any
        The value that was given.
    allowed : str
        Plain-language description of what is allowed.
    """

    exit_code = EXIT_BAD_INPUT

    def __init__(self, field: str, value: Any, allowed: str):
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{field} = {value!r}: {allowed}")


class RunError(VaneDemError, RuntimeError):
    """A run failed while it was going (engine failure, runaway vane).

    The message says what happened and what to change; data recorded up to
    the failure has already been flushed to disk.
    """

    exit_code = EXIT_RUN_FAILED


def require_finite(field: str, value: Any) -> float:
    """Return ``value`` as a float, or raise :class:`InputError` if it is not a finite number."""
    # a string or a bool is refused even where float() would take it: a scene that
    # says "3" or true where a number belongs is a typo worth naming
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise InputError(field, value, "must be a finite real number")
    return float(value)


def require_positive(field: str, value: Any, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a float, or raise unless it is finite and > 0 (>= 0 with ``allow_zero``)."""
    x = require_finite(field, value)
    if x < 0 or (x == 0 and not allow_zero):
        raise InputError(field, value, "must be finite and >= 0" if allow_zero else "must be finite and > 0")
    return x
