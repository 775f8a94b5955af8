"""A synthetic study runner whose worker process dies in chosen runs, as the OOM killer kills it.

:class:`LosingRunner` is a :class:`synthetic_runner.ScatteredRunner` whose
runs with :attr:`LosingRunner.lose` in their record's path begin a record
(status ``running``, a few samples) and then SIGKILL their own process, on
their first :attr:`LosingRunner.times` attempts, once another run has
started; every other run first waits :attr:`LosingRunner.pause` seconds, so
that it is going when the worker beside it dies.  Starts and attempts are
counted by files in :attr:`LosingRunner.marks` (each attempt is a fresh
process).

It lives in its own module at the top of ``tests/`` so that spawned worker
processes can unpickle it.
"""

from __future__ import annotations

import os
import signal
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vane_dem import storage
from vane_dem.scene import Scene
from synthetic_runner import COLUMNS, ScatteredRunner


@dataclass(frozen=True)
class LosingRunner(ScatteredRunner):
    """Runs of the synthetic model; the worker of each run whose path contains ``lose`` dies ``times`` times.

    Attributes
    ----------
    lose : str
        A substring of the record's path (``"r00/runs/mod_"``): those runs lose their worker; "" none.
    times : int
        How many attempts of each such run die before one runs.
    marks : str
        A folder for the counters (one empty file per start, ``started.*``, and per attempt of a losing run,
        ``attempt.*``); "" none (then no run is lost).
    pause : float
        Seconds every run that is not lost waits before it starts, so that the runs overlap.
    """

    lose: str = ""
    times: int = 1
    marks: str = ""
    pause: float = 0.0

    def run(self, scene: Scene, out_path: str | os.PathLike, packing, *, stop=None) -> None:
        tag = Path(out_path).as_posix().replace("/", "_")
        marks = Path(self.marks) if self.marks else None
        if marks is not None:
            marks.mkdir(parents=True, exist_ok=True)
            (marks / f"started.{tag}.{os.getpid()}").touch()
        if not (self.lose and self.lose in Path(out_path).as_posix()):
            time.sleep(self.pause)  # in a pool worker a SIGTERM (the broken pool's end) interrupts this sleep
        elif marks is not None:
            attempt = len(list(marks.glob(f"attempt.{tag}.*")))
            (marks / f"attempt.{tag}.{attempt}").touch()
            if attempt < self.times:
                # die while another run is going (one has started, and pauses), so that the broken pool cuts it
                deadline = time.monotonic() + 30.0
                while time.monotonic() < deadline and not [p for p in marks.glob("started.*") if tag not in p.name]:
                    time.sleep(0.01)
                self._die_mid_run(scene, out_path)
        super().run(scene, out_path, packing, stop=stop)

    @staticmethod
    def _die_mid_run(scene: Scene, out_path: str | os.PathLike) -> None:
        """A record begun and left ``running``, then the process killed outright, as the OOM killer does."""
        w = storage.RecordWriter(out_path, kind="dem_run", columns=COLUMNS, meta={"scene": scene.to_dict()},
                                 overwrite=True)
        t = np.arange(1, 5) * scene.sampling.interval
        w.append({k: t if k == "time" else np.zeros_like(t) for k in COLUMNS})  # flushed: on disk before the kill
        os.kill(os.getpid(), signal.SIGKILL)
