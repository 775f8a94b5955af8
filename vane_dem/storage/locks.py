"""One writer at a time: an OS lock on a lock file beside a record or in a study folder."""

from __future__ import annotations

import contextlib
import json
import os
import time
from pathlib import Path
from typing import Iterator

from ..errors import LockedError
from .files import _umask, now

# --------------------------------------------------------------------------
# one writer at a time


def lock_path(target: str | os.PathLike) -> Path:
    """The lock file of a writer of ``target``: ``DIR/.vane-dem.lock`` in a folder, ``<target>.lock`` beside a file."""
    target = Path(target)
    return target / ".vane-dem.lock" if target.is_dir() else target.parent / f"{target.name}.lock"


def _holder(fd: int) -> str:
    """Who holds a lock, as its file says (pid, host, since when, command)."""
    try:
        info = json.loads(os.pread(fd, 4096, 0).decode("utf-8", "replace") or "{}")
    except ValueError:
        info = {}
    if not isinstance(info, dict) or "pid" not in info:
        return "another process"
    return (f"pid {info['pid']} on {info.get('host', '?')} since {info.get('since', '?')}"
            + (f" ({info['command']})" if info.get("command") else ""))


@contextlib.contextmanager
def writer_lock(target: str | os.PathLike) -> Iterator[Path]:
    """Be the one writer of ``target`` (a record, a study folder) for the block, or refuse at once.

    An OS lock (``flock``) on :func:`lock_path`, held for the block; the
    file names the holder (pid, host, start, command) and is removed at the
    end.  The OS releases the lock of a process that dies, so a lock file
    left by a killed writer is taken over (said in one line on stderr).

    Raises
    ------
    LockedError
        Another process holds the lock (exit code 2); the message names it.
    """
    import fcntl
    import socket
    import sys

    lock = lock_path(target)
    lock.parent.mkdir(parents=True, exist_ok=True)
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666 & ~_umask())
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            who = _holder(fd)
            # the holder writes its name right after it takes the lock: met in between, wait a moment for it
            for _ in range(50):
                if who != "another process":
                    break
                time.sleep(0.01)
                who = _holder(fd)
            os.close(fd)
            raise LockedError(Path(target), who, lock) from None
        try:  # the previous holder may have removed the file between our open and our lock: lock the new one
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    stale = _holder(fd)
    if stale != "another process":
        sys.stderr.write(f"vane-dem: {lock}: taking over the lock left by {stale}, which is no longer running\n")
    info = {"pid": os.getpid(), "host": socket.gethostname(), "since": now(), "command": " ".join(sys.argv)[:500]}
    os.ftruncate(fd, 0)
    os.pwrite(fd, json.dumps(info).encode(), 0)
    try:
        yield lock
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(lock)  # before the lock goes: a process waiting on this file then sees it gone
        os.close(fd)
