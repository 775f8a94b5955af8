"""A run record's status: the strings its writers put there, and the one reading of them (:func:`outcome`).

A record's ``/status`` is text a person reads (``complete (stopped: at rest:
gamma within ... at t = 0.12 s)``, ``failed: vane runaway at t = ...``), and
it is what survives on disk, so it stays the source.  Its grammar is built
here and read here only: every other module asks :func:`outcome` (or
:func:`outcome_of` for an exception still in hand) for a typed
:class:`Outcome` and never looks for a word in a message.  Whether a run
flowed, stopped at rest or was stopped once decided is then one attribute
of its outcome.
"""

from __future__ import annotations

# a top-level module, not part of vane_dem.storage: the measurements and the study read a run's outcome without
# importing the file layer (h5py), and the writers build its status from here

import enum

from .errors import RunawayError, is_disk_full

RUNNING = "running"
COMPLETE = "complete"
#: how a run ended early, complete: ``complete (stopped: <why> at t = <t> s)``
STOPPED_PREFIX = "complete (stopped: "
FAILED_PREFIX = "failed: "
#: the ``why`` of a run stopped at its stop strain (``protocol.stop_strain``: the packing flowed)
STOP_STRAIN = "gamma > protocol.stop_strain"
#: the ``why`` of a hold ended at rest (:mod:`vane_dem.study.running.rest`)
AT_REST = "at rest"
#: the ``why`` of a modulated run ended once its state was decided (:mod:`vane_dem.study.running.early_stop`)
DECIDED = "decided"
#: how the runaway guard's message starts (:class:`vane_dem.errors.RunawayError`)
RUNAWAY = "vane runaway"
INTERRUPTED = "interrupted"
DISK_FULL = "no space left on device"
#: a pool or Dask worker died under the run, twice (:mod:`vane_dem.study.running.execute`)
WORKER_LOST = "worker lost"


class Outcome(enum.Enum):
    """How a run ended, as its record's status says."""

    RUNNING = "running"
    COMPLETE = "complete"  # its planned length
    STOPPED_STRAIN = "stopped at its stop strain"
    AT_REST = "stopped at rest"
    DECIDED = "stopped once decided"
    STOPPED = "stopped by another rule"
    RUNAWAY = "failed: the vane ran away"
    INTERRUPTED = "failed: interrupted"
    DISK_FULL = "failed: disk full"
    WORKER_LOST = "failed: worker lost"
    FAILED = "failed"

    @property
    def complete(self) -> bool:
        """The record holds its run whole (to its planned end, or to a stop rule's)."""
        return self in _COMPLETE

    @property
    def failed(self) -> bool:
        """The run ended on an error (its record keeps what it had computed: it can be resumed)."""
        return self is not Outcome.RUNNING and self not in _COMPLETE

    @property
    def flowed(self) -> bool:
        """The packing yielded: the run reached its stop strain, or the vane ran away."""
        return self in (Outcome.STOPPED_STRAIN, Outcome.RUNAWAY)


_COMPLETE = frozenset({Outcome.COMPLETE, Outcome.STOPPED_STRAIN, Outcome.AT_REST, Outcome.DECIDED, Outcome.STOPPED})


def stopped(why: str, t: float) -> str:
    """The status of a run ended early, complete: ``complete (stopped: <why> at t = <t> s)``."""
    return f"{STOPPED_PREFIX}{why} at t = {t:.6g} s)"


def failure_status(exc: BaseException) -> str:
    """The status a record keeps when its run stopped on ``exc``: ``failed: <why>`` (500 characters at most).

    A Ctrl-C (KeyboardInterrupt) or a termination signal has no message of
    its own: the status says ``failed: interrupted``.
    """
    if isinstance(exc, (KeyboardInterrupt, SystemExit)):
        return FAILED_PREFIX + INTERRUPTED
    if is_disk_full(exc):
        return FAILED_PREFIX + DISK_FULL
    text = str(exc).strip() or type(exc).__name__
    return f"{FAILED_PREFIX}{text}"[:500]


def outcome(status: str | None) -> Outcome | None:
    """The typed outcome a record's status says; None for no status (no record)."""
    if status is None:
        return None
    if status == RUNNING:
        return Outcome.RUNNING
    if status == COMPLETE:
        return Outcome.COMPLETE
    if status.startswith(STOPPED_PREFIX):
        why = status[len(STOPPED_PREFIX):]
        for start, kind in ((STOP_STRAIN, Outcome.STOPPED_STRAIN), (AT_REST, Outcome.AT_REST),
                            (DECIDED, Outcome.DECIDED)):
            if why.startswith(start):
                return kind
        return Outcome.STOPPED
    if status.startswith(FAILED_PREFIX):
        why = status[len(FAILED_PREFIX):]
        for start, kind in ((RUNAWAY, Outcome.RUNAWAY), (INTERRUPTED, Outcome.INTERRUPTED),
                            (DISK_FULL, Outcome.DISK_FULL), (WORKER_LOST, Outcome.WORKER_LOST)):
            if why.startswith(start):
                return kind
        return Outcome.FAILED
    return Outcome.COMPLETE if status.startswith(COMPLETE) else Outcome.FAILED


def outcome_of(exc: BaseException) -> Outcome:
    """The outcome of a run that ended on ``exc`` (typed by the exception, not its message)."""
    if isinstance(exc, RunawayError):
        return Outcome.RUNAWAY
    return outcome(failure_status(exc)) or Outcome.FAILED
