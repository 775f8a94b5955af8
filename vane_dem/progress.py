"""Progress reports: a tqdm bar on a terminal, a short line every few seconds into a log file.

A bar redrawn with carriage returns is unreadable once stderr goes to a
file (a batch job's log, CI); there a line every ``LOG_INTERVAL`` seconds
says the same in plain text.  Everything goes to stderr; nothing is shown
when progress is off.
"""

from __future__ import annotations

import sys
import time
from typing import Any

#: seconds between two progress lines when stderr is not a terminal
LOG_INTERVAL = 10.0


def _is_terminal(stream: Any) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


class LineProgress:
    """A tqdm-like counter that writes ``desc: n/total unit (elapsed s) postfix`` at most every ``interval`` s."""

    def __init__(self, *, total: float, desc: str, unit: str = "", initial: float = 0.0,
                 interval: float = LOG_INTERVAL, stream: Any = None, fmt: str = ".4g"):
        self.total, self.desc, self.unit, self.n = total, desc, unit, initial
        self.interval, self.fmt = interval, fmt
        self.stream = stream if stream is not None else sys.stderr
        self.t0 = self.last = time.monotonic()
        self.postfix = ""

    def update(self, dn: float = 1.0) -> None:
        self.n += dn
        now = time.monotonic()
        if now - self.last >= self.interval:
            self.last = now
            self._write(now)

    def set_postfix_str(self, text: str, refresh: bool = True) -> None:  # noqa: ARG002 - tqdm's signature
        self.postfix = text

    def set_postfix(self, **kw: Any) -> None:
        self.postfix = ", ".join(f"{k}={v}" for k, v in kw.items())

    def _write(self, now: float) -> None:
        unit = f" {self.unit}" if self.unit else ""
        post = f" {self.postfix}" if self.postfix else ""
        self.stream.write(f"{self.desc}: {self.n:{self.fmt}}/{self.total:{self.fmt}}{unit} "
                          f"({now - self.t0:.0f} s){post}\n")
        self.stream.flush()

    def close(self) -> None:
        """Write a last line if anything was counted since the previous one."""
        if self.n and self.last != time.monotonic():
            self._write(time.monotonic())


class _Off:
    """No progress at all."""

    def update(self, dn: float = 1.0) -> None:
        pass

    def set_postfix_str(self, text: str, refresh: bool = True) -> None:
        pass

    def set_postfix(self, **kw: Any) -> None:
        pass

    def close(self) -> None:
        pass


def progress(*, total: float, desc: str, enabled: bool, unit: str = "", initial: float = 0.0,
             bar_format: str | None = None, leave: bool = True, fmt: str = ".4g"):
    """A progress reporter: tqdm on a terminal, :class:`LineProgress` otherwise, nothing when not ``enabled``.

    Parameters
    ----------
    total, initial : float
        Amount of work and where it starts (e.g. simulated seconds, runs).
    desc, unit : str
        What is counted, for the line or the bar.
    enabled : bool
        Report at all (e.g. ``not quiet`` and MPI rank 0).
    bar_format, leave : optional
        Passed to tqdm on a terminal.
    fmt : str
        Number format of the log line.
    """
    if not enabled:
        return _Off()
    if not _is_terminal(sys.stderr):
        return LineProgress(total=total, desc=desc, unit=unit, initial=initial, fmt=fmt)
    from tqdm import tqdm

    kw = {"bar_format": bar_format} if bar_format else {}
    return tqdm(total=total, initial=initial, desc=desc, file=sys.stderr, mininterval=0.5, leave=leave, **kw)
