"""The one judge (vane_dem.study.judging.judge) and the typed run outcome it reads (vane_dem.status).

A run's outcome is read from its record's status in one place, against the
grammar the writers use; flow is an attribute of that outcome, so a message
that merely mentions a runaway decides nothing.
"""

import math

import pytest

from vane_dem import storage, study
from vane_dem.errors import RunawayError, RunError
from vane_dem import status
from vane_dem.status import Outcome
from vane_dem.study.judging import judge
from vane_dem.study.per_replica.results import ModulatedPoint, RunInfo
from vane_dem.study.running import execute
from synthetic_runner import DEMO_PLAIN


@pytest.mark.parametrize("text, want", [
    (status.RUNNING, Outcome.RUNNING),
    (status.COMPLETE, Outcome.COMPLETE),
    (status.stopped(f"{status.STOP_STRAIN} = 0.5", 0.1), Outcome.STOPPED_STRAIN),
    (status.stopped(f"{status.AT_REST}: gamma within 1e-7 (<= 1e-6) over the last 0.01 s", 0.2), Outcome.AT_REST),
    (status.stopped("decided drifting after 4 periods", 0.3), Outcome.DECIDED),
    (status.stopped("some later rule", 0.3), Outcome.STOPPED),
    (storage.failure_status(RunawayError(f"{status.RUNAWAY} at t = 0.1 s")), Outcome.RUNAWAY),
    (storage.failure_status(KeyboardInterrupt()), Outcome.INTERRUPTED),
    (storage.failure_status(OSError(28, "No space left on device")), Outcome.DISK_FULL),
    (execute.WORKER_LOST, Outcome.WORKER_LOST),
    (storage.failure_status(RunError("atom count changed to 3")), Outcome.FAILED),
])
def test_every_status_the_writers_make_reads_back_as_its_outcome(text, want):
    got = status.outcome(text)
    assert got is want
    assert got.complete == (want in {Outcome.COMPLETE, Outcome.STOPPED_STRAIN, Outcome.AT_REST, Outcome.DECIDED,
                                     Outcome.STOPPED})
    assert got.failed == (not got.complete and want is not Outcome.RUNNING)
    assert got.flowed == (want in {Outcome.STOPPED_STRAIN, Outcome.RUNAWAY})


def test_flow_is_told_by_the_error_type_not_its_words():
    assert status.outcome_of(RunawayError("the vane turned too fast")) is Outcome.RUNAWAY
    assert status.outcome_of(RunError("no runaway guard here")) is Outcome.FAILED
    assert status.outcome(None) is None


def _failed_point(reason: str, outcome):
    return ModulatedPoint("mod", 4.0, 0.4, 100.0, "triangle", 80.0, reason=reason, outcome=outcome)


def test_a_run_without_a_record_flows_only_by_its_outcome():
    spec = study.load_study("demo", DEMO_PLAIN)[1]
    ran_away = judge.run_state(spec, _failed_point("run failed: RunawayError: the vane turned too fast",
                                                   Outcome.RUNAWAY))
    assert ran_away.state == "flowing" and judge.decided(ran_away)
    # the old reading looked for the word "runaway" in the reason: a plain failure that mentions one stays undecided
    said = judge.run_state(spec, _failed_point("run failed: RunError: runaway guard missing", Outcome.FAILED))
    assert said.state == "undecided" and not judge.decided(said)
    lost = judge.run_state(spec, _failed_point("run failed: failed: worker lost", Outcome.WORKER_LOST))
    assert lost.state == "undecided"


def test_a_worker_carries_the_typed_outcome_of_its_run():
    class Runaway:
        def run(self, sc, out, packing, **kw):
            raise RunawayError("the vane turned too fast")

    info = execute.run_one(Runaway(), None, "x.h5", None)
    assert isinstance(info, RunInfo) and not info.ok and info.outcome is Outcome.RUNAWAY


def test_against_hold_states():
    floor, fci = 1e-6, (0.5e-6, 1.5e-6)
    drifting = judge.against_hold(1e-4, (0.9e-4, 1.1e-4), floor, fci, linear=True, flowed=False)
    assert drifting.state == "drifting" and drifting.excess.estimate == pytest.approx(0.99e-4)
    assert judge.against_hold(1e-4, (0.9e-4, 1.1e-4), floor, fci, linear=False, flowed=False).state == "undecided"
    assert judge.against_hold(1e-4, (0.2e-4, 1.8e-4), floor, fci, linear=True, flowed=False).state == "undecided"
    assert judge.against_hold(1.1e-6, (0.9e-6, 1.3e-6), floor, fci, linear=True, flowed=False).state == "arrested"
    assert judge.against_hold(1e-5, (-1e-5, 3e-5), floor, fci, linear=True, flowed=False).state == "undecided"
    assert judge.against_hold(1.0, (0.9, 1.1), floor, fci, linear=True, flowed=True).state == "flowing"
    assert judge.against_hold(math.nan, (math.nan, math.nan), floor, fci, linear=True, flowed=False).state == \
        "undecided"
