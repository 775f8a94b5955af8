"""Termination signals handled like Ctrl-C: the run stops, its record says ``failed: interrupted``.

``timeout``, batch schedulers and a closed terminal end a process with
SIGTERM or SIGHUP, whose default action kills it on the spot: the record
would be left ``running`` with no message.  :func:`install` makes both raise
:class:`Interrupted` (a :class:`KeyboardInterrupt`) in the main thread, so
the code that handles Ctrl-C handles them too: the samples in memory are
flushed, the status is set, the checkpoint is kept, and ``--resume``
continues the run.  A process with worker processes (a study's local pool)
passes the signal on to them first, so that each of their records ends the
same way.  Python runs the handler between two bytecodes: a signal that
arrives while LAMMPS runs a chunk acts when the chunk returns (one sampling
interval).
"""

from __future__ import annotations

import multiprocessing
import os
import signal

#: the signals handled, and the exit status of a process they end (128 + the number, as a shell reports it)
HANDLED = (signal.SIGTERM, signal.SIGHUP)


class Interrupted(KeyboardInterrupt):
    """Raised in the main thread when a termination signal arrives.

    Parameters
    ----------
    signum : int
        The signal's number.
    """

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(f"interrupted by {signal.Signals(signum).name}")

    @property
    def exit_code(self) -> int:
        """128 + the signal's number (143 for SIGTERM, 129 for SIGHUP)."""
        return 128 + self.signum


def _handler(signum: int, frame: object) -> None:
    for child in multiprocessing.active_children():  # a study's workers: each ends its own run cleanly
        try:
            os.kill(child.pid, signum)
        except (ProcessLookupError, TypeError):
            pass
    raise Interrupted(signum)


_INSTALLED: list[bool] = []


def install() -> None:
    """Handle SIGTERM and SIGHUP as Ctrl-C from now on (main thread only; elsewhere nothing changes)."""
    try:
        for sig in HANDLED:
            signal.signal(sig, _handler)
    except ValueError:  # not the main thread (e.g. a thread of an embedding program): leave its handlers alone
        return
    _INSTALLED[:] = [True]


def reinstall() -> None:
    """Install again where :func:`install` was called: MPI's start (in LAMMPS) replaces the SIGHUP handler in C."""
    if _INSTALLED:
        install()
