"""A study runner whose runs take their time: each writes one row every ``pause`` seconds of wall time.

For the signal tests (:mod:`test_faults_signals`): a study's workers must be
busy in a run when the study is sent SIGTERM.  Its own module at the top of
``tests/`` so that spawned worker processes can unpickle it.  SI units.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

from vane_dem import storage
from vane_dem.scene import Scene


@dataclass(frozen=True)
class SlowRunner:
    """Writes ``rows`` samples of zeros to each run's record, ``pause`` s apart (never a physical answer).

    Attributes
    ----------
    rows : int
        Samples per record.
    pause : float
        Wall time between two samples, s.
    """

    fresh_process = False
    costly_prepare = False
    rows: int = 600
    pause: float = 0.1

    def prepare(self, scene: Scene, *, progress: bool = False) -> None:
        return None

    def run(self, scene: Scene, out_path: str | os.PathLike, packing) -> None:
        cols = {"time": "s", "sigma": "Pa", "gamma": "1", "gamma_dot": "1/s"}
        with storage.RecordWriter(out_path, kind="dem_run", columns=cols, meta={"scene": scene.to_dict()},
                                  overwrite=True) as w:
            for i in range(self.rows):
                w.append({"time": i * 1e-3, "sigma": 0.0, "gamma": 0.0, "gamma_dot": 0.0})
                time.sleep(self.pause)
            w.set_status("complete")
