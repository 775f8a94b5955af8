"""Exceptions shared by the package, with the exit codes the CLI maps them to.

The CLI follows a plain convention: exit 0 on success, 1 when a run failed
(engine trouble, a diverging body), 2 when the input was refused before any
expensive work started.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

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


class DamagedFileError(VaneDemError, ValueError):
    """A file of vane_dem's (a record, a checkpoint, a cache entry) is damaged: cut short, corrupt, unreadable.

    One line naming the file and what is wrong with it; exit code 2 (the
    file is input to the command that refuses it).  Raised within seconds:
    a damaged file is checked, never waited on.

    Parameters
    ----------
    path : path-like
        The file.
    why : str
        What is wrong, e.g. ``"is cut short: 64899 bytes of the 129798 its superblock says"``.
    """

    exit_code = EXIT_BAD_INPUT

    def __init__(self, path: Any, why: str):
        self.path = path
        self.why = why
        super().__init__(f"{path} {why}")


class NewerLayoutError(VaneDemError, ValueError):
    """A file written by a newer vane_dem (a higher major layout version): refused for reading, never overwritten.

    Exit code 2, one line naming the file, its layout version and the ones this version reads.

    Parameters
    ----------
    path : path-like
        The file.
    version : str
        Its layout version.
    reads : str
        The layout versions this vane_dem reads (e.g. ``"1.x"``).
    """

    exit_code = EXIT_BAD_INPUT

    def __init__(self, path: Any, version: str, reads: str):
        self.path, self.version = path, version
        super().__init__(f"{path} has layout version {version}, written by a newer vane_dem; this one reads {reads} "
                               "and leaves the file as it is (upgrade vane_dem, or move the file away)")


class LockedError(VaneDemError):
    """Another process is writing the same record or study folder: refused at once, exit code 2.

    Parameters
    ----------
    target : path-like
        The record or study folder.
    holder : str
        Who holds its lock (pid, host, since when, command).
    lock : path-like
        The lock file.
    """

    exit_code = EXIT_BAD_INPUT

    def __init__(self, target: Any, holder: str, lock: Any):
        self.target, self.holder, self.lock = target, holder, lock
        super().__init__(f"{target} is being written by {holder}; wait for it to end or stop it "
                         f"(one writer at a time, lock {lock})")


class RunError(VaneDemError, RuntimeError):
    """A run failed while it was going (engine failure, runaway vane).

    The message says what happened and what to change; data recorded up to
    the failure has already been flushed to disk.
    """

    exit_code = EXIT_RUN_FAILED


class RunawayError(RunError):
    """The vane ran away (its angular velocity past ``numerics.max_omega``): the packing yielded.

    A run outcome of its own (:class:`vane_dem.status.Outcome`), so
    that a study tells flow by the error's type, not by its message.
    """


# --------------------------------------------------------------------------
# the one vocabulary of input checks: each returns the value converted, or
# raises InputError naming the field, the value and what is allowed.  A bool
# or a string is refused where a number belongs, even where float() would take
# it: a scene that says "3" or true there is a typo worth naming.


def _is_real(value: Any) -> bool:
    return not isinstance(value, (bool, np.bool_)) and isinstance(value, numbers.Real)


def require_number(field: str, value: Any, *, allow_inf: bool = True) -> float:
    """Return ``value`` as a float, or raise unless it is a real number (not NaN; +-inf only with ``allow_inf``)."""
    if not _is_real(value):
        raise InputError(field, value, "must be a number")
    x = float(value)
    if math.isnan(x):
        raise InputError(field, value, "must be a number, not NaN")
    if math.isinf(x) and not allow_inf:
        raise InputError(field, value, "must be finite")
    return x


def require_finite(field: str, value: Any) -> float:
    """Return ``value`` as a float, or raise :class:`InputError` if it is not a finite number."""
    if not _is_real(value) or not math.isfinite(value):
        raise InputError(field, value, "must be a finite real number")
    return float(value)


def require_positive(field: str, value: Any, *, allow_zero: bool = False, allow_inf: bool = False) -> float:
    """Return ``value`` as a float, or raise unless it is > 0 (>= 0 with ``allow_zero``; +inf with ``allow_inf``)."""
    if allow_inf:
        x = require_number(field, value)
        if x == math.inf:
            return x
    else:
        x = require_finite(field, value)
    if x < 0 or (x == 0 and not allow_zero):
        raise InputError(field, value, "must be finite and >= 0" if allow_zero else "must be finite and > 0")
    return x


def require_int(field: str, value: Any, *, lo: int | None = None, hi: int | None = None) -> int:
    """Return ``value`` as an int, or raise unless it is an integer (not a bool) in ``[lo, hi]``.

    The message says what is allowed: ``an integer``, ``an integer >= lo``,
    ``an integer <= hi`` or ``an integer in [lo, hi]``.
    """
    if lo is not None and hi is not None:
        allowed = f"must be an integer in [{lo}, {hi}]"
    elif lo is not None:
        allowed = f"must be an integer >= {lo}"
    elif hi is not None:
        allowed = f"must be an integer <= {hi}"
    else:
        allowed = "must be an integer"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise InputError(field, value, allowed)
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise InputError(field, value, allowed)
    return int(value)


def require_choice(field: str, value: Any, choices: tuple[str, ...] | list[str]) -> str:
    """Return ``value``, or raise unless it is one of the strings ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise InputError(field, value, f"must be one of {', '.join(choices)}")
    return value


def require_array(field: str, value: Any, *, ndim: int | None = None, length: int | None = None,
                  min_length: int = 0, finite: bool = True, increasing: bool = False) -> np.ndarray:
    """Return ``value`` as a float64 array, or raise unless it has the shape and values asked.

    Parameters
    ----------
    field : str
        Name used in the message.
    value : array-like
        Anything numpy converts to a float array.
    ndim : int, optional
        Required number of dimensions.
    length, min_length : int, optional
        Required (least) length of the first axis.
    finite : bool
        Refuse NaN and inf.
    increasing : bool
        Require strictly increasing values (1-D).
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(field, _short(value), "must be an array of numbers") from None
    if ndim is not None and arr.ndim != ndim:
        raise InputError(field, f"array of shape {arr.shape}", f"must be {ndim}-dimensional")
    n = arr.shape[0] if arr.ndim else 0
    if length is not None and n != length:
        raise InputError(field, f"array of length {n}", f"must have length {length}")
    if n < min_length:
        raise InputError(field, f"array of length {n}", f"must have at least {min_length} elements")
    if finite and not np.all(np.isfinite(arr)):
        raise InputError(field, f"array with {int(np.sum(~np.isfinite(arr)))} non-finite values", "must be finite")
    if increasing and arr.ndim == 1 and n > 1 and not np.all(np.diff(arr) > 0):
        raise InputError(field, "array not strictly increasing", "must be strictly increasing")
    return arr


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


class DiskFullError(RunError):
    """The disk filled while a run was writing: its record keeps every sample flushed before, status ``failed: ...``.

    Parameters
    ----------
    path : path-like
        The file whose write failed.
    """

    def __init__(self, path: Any, kept: str = "every sample flushed before is kept (free some space, then --resume)"):
        self.path = path
        super().__init__(f"no space left on device writing {path}; {kept}")


def is_disk_full(exc: BaseException) -> bool:
    """Whether ``exc`` reports a full disk (ENOSPC): an OSError's errno, or HDF5's text (h5py raises RuntimeError)."""
    import errno

    return (isinstance(exc, DiskFullError) or getattr(exc, "errno", None) == errno.ENOSPC
            or "errno = 28" in str(exc) or "No space left on device" in str(exc))
