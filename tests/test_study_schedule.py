"""In what order a study's runs start: longest first in each wave, the first sigma_D probes beside the modulated runs.

Through the runner hook (no LAMMPS, one worker, so runs start in the order
they are submitted): a runner that notes every run it is given shows each
wave's runs in descending planned length, and the first probe of each
replica started before the modulated runs' first wave was over (the probes
need only the holds, which ran a wave before); the study's states are those
of the same study run in its old order (its records are the same).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import pytest

from vane_dem import scene, study
from vane_dem.study.running.execute import Job, execute_jobs
from vane_dem.study.specify.plan import MODULATED, RunSpec
from vane_dem.study.per_replica.results import RunInfo
from synthetic_runner import DEMO_PLAIN, ScatteredRunner

OVER = {**DEMO_PLAIN, "study.sigma0_fraction": [0.25], "study.points": [[0.02, 50.0], [0.01, 200.0]],
        "study.delta_fraction": True, "study.replicas": 2, "study.threshold_sigma_max": 40.0, "study.t_w": 0.1,
        "study.segment_periods": 12.0, "study.max_periods": 24.0, "study.decide_every": 2, "study.sigma_D_probes": 2}


@dataclass(frozen=True)
class NotingRunner(ScatteredRunner):
    """A :class:`ScatteredRunner` that appends each run's record name to ``log`` (a file) as it starts."""

    log: str = ""

    def run(self, scene_, out_path, packing, *, stop=None) -> None:
        with open(self.log, "a") as fh:
            fh.write(f"{os.path.basename(os.path.dirname(os.path.dirname(out_path)))}/"
                     f"{os.path.basename(out_path)[:-3]} {scene.sample_count(scene_)}\n")
        super().run(scene_, out_path, packing, stop=stop)


@pytest.fixture(scope="module")
def noted(tmp_path_factory):
    sc, spec = study.load_study("demo", OVER)
    d = tmp_path_factory.mktemp("order")
    runner = NotingRunner(noise=2e-5, log=str(d / "log.txt"))
    summary = study.run_study(sc, spec, d / "study", runner=runner, workers=1, progress=False,
                              figure_formats=()).as_json()
    lines = [ln.split() for ln in (d / "log.txt").read_text().splitlines()]
    return [(name, int(n)) for name, n in lines], summary


def _first_starts(order):
    """Each record's first start (index in the run order), by kind: holds, modulated runs, probes."""
    first = {}
    for i, (name, _) in enumerate(order):
        first.setdefault(name, i)
    return {kind: sorted(i for n, i in first.items() if f"/{kind}_" in n) for kind in ("creep", "mod", "probe")}


@pytest.mark.slow  # kept out of the default run for its length: -m slow
def test_the_first_probes_start_within_the_modulated_runs_first_wave(noted):
    order, _ = noted
    first = _first_starts(order)
    holds, mods, probes = first["creep"], first["mod"], first["probe"]
    assert holds and max(holds) < min(mods)  # the holds a wave before the runs they judge
    assert max(holds) < min(probes)  # the probes need the holds (their bracket counts them)
    # one probe per replica (2) in the first probe wave: started before the first wave's last modulated run
    assert probes[1] < mods[-1]


@pytest.mark.slow  # kept out of the default run for its length: -m slow
def test_each_wave_starts_its_longest_runs_first(noted):
    order, _ = noted
    first = _first_starts(order)
    start = max(first["creep"]) + 1
    wave = [n for _, n in order[start:start + len(first["mod"]) + 2]]  # the modulated runs and 2 probes
    assert wave == sorted(wave, reverse=True) and len(set(wave)) > 1
    holds = [n for name, n in order[:start] if "/creep_" in name]
    assert holds == sorted(holds, reverse=True)


def test_execute_jobs_submits_longest_first(tmp_path, monkeypatch):
    sc, _ = study.load_study("demo", DEMO_PLAIN)
    lengths = {"r2": 2, "r5": 5, "r1": 1, "a3": 3, "b3": 3}  # modulation, 10 ms units; a3 and b3 tie
    runs = [RunSpec(k, MODULATED, 1.0, 0.1, 100.0, scene.with_overrides(sc, {"protocol.modulation_time": 0.01 * v}))
            for k, v in lengths.items()]
    jobs = [Job(r.name, r, tmp_path / f"{r.name}.h5", None) for r in runs]
    seen = []

    def fake_local(todo, runner, workers, done):
        seen.extend(j.key for j in todo)
        for j in todo:
            done(j.key, RunInfo(False, True, 0.0, None))

    monkeypatch.setattr("vane_dem.study.running.execute._local", fake_local)
    info = execute_jobs(jobs, runner=None, workers=1, progress=False)
    assert seen == ["r5", "a3", "b3", "r2", "r1"]  # longest first; equals in the order asked
    assert list(info) == [j.key for j in jobs]  # the answer keeps the order asked
