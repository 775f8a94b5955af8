"""A synthetic study runner whose worker process dies in chosen runs, as the OOM killer kills it.

:class:`LosingRunner` is a :class:`synthetic_runner.ScatteredRunner` whose
runs with :attr:`LosingRunner.lose` in their record's path begin a record
(status ``running``, a few samples) and then SIGKILL their own process, on
their first :attr:`LosingRunner.times` attempts, once the run beside it
(:attr:`LosingRunner.beside`, or any other) has started; every other run
first waits :attr:`LosingRunner.pause` seconds, and the run beside it waits
for the lost run's first attempt before that, so that it is still going
when the worker beside it dies (however slowly that worker was spawned).  Starts and attempts are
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
    beside : str
        A substring of the path of the run the lost one shares its wave with (``"r00/runs/creep_"``): the lost
        run dies once that one has started, and that one waits (up to 30 s) for the lost run's first attempt
        before its pause; "" any other run that has started, no wait.
    """

    lose: str = ""
    times: int = 1
    marks: str = ""
    pause: float = 0.0
    beside: str = ""

    def run(self, scene: Scene, out_path: str | os.PathLike, packing, *, stop=None) -> None:
        tag = Path(out_path).as_posix().replace("/", "_")
        marks = Path(self.marks) if self.marks else None
        if marks is not None:
            marks.mkdir(parents=True, exist_ok=True)
            (marks / f"started.{tag}.{os.getpid()}").touch()
        if not (self.lose and self.lose in Path(out_path).as_posix()):
            if self.beside and self.beside in Path(out_path).as_posix() and marks is not None:
                _wait_for(lambda: list(marks.glob("attempt.*")))
            time.sleep(self.pause)  # in a pool worker a SIGTERM (the broken pool's end) interrupts this sleep
        elif marks is not None:
            attempt = len(list(marks.glob(f"attempt.{tag}.*")))
            (marks / f"attempt.{tag}.{attempt}").touch()
            if attempt < self.times:
                # die while another run is going (it has started, and pauses), so that the broken pool cuts it
                beside = self.beside.replace("/", "_")
                _wait_for(lambda: [p for p in marks.glob("started.*") if tag not in p.name and beside in p.name])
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


def _wait_for(ready, seconds: float = 30.0) -> None:
    """Poll ``ready()`` every 10 ms until it is true or ``seconds`` have passed."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and not ready():
        time.sleep(0.01)
