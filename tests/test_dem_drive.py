"""The drive's formula per phase: LAMMPS evaluates each shorter piece to the same bits as the whole formula."""

import numpy as np
import pytest

from vane_dem import scene
from vane_dem.dem import drive, profile


def _scene(waveform):
    return scene.load_scene("default", {"atwood.waveform": waveform})


def _phase_times(sc):
    """Times inside each phase, up to one timestep from its ends (s): {piece: times}."""
    dt, tr, tm = scene.timestep(sc), sc.ramp_time, drive.modulation_start(sc)
    ramp, hold, modulation = drive._pieces(sc)
    return {ramp: np.r_[0.0, dt, np.linspace(0, tr, 7)[1:-1], tr - 2 * dt],
            hold: np.r_[tr + dt, np.linspace(tr, tm, 7)[1:-1], tm - 2 * dt],
            modulation: np.r_[tm, tm + dt, tm + np.linspace(0, sc.protocol.modulation_time, 23)[1:]]}


@pytest.mark.parametrize("waveform", ["triangle", "sine", "narrowband"])
def test_torque_piece_is_shorter_inside_a_phase_and_whole_across_one(waveform):
    sc = _scene(waveform)
    dt, tr, tm, whole = scene.timestep(sc), sc.ramp_time, drive.modulation_start(sc), drive.torque_formula(sc)
    ramp, hold, modulation = drive._pieces(sc)
    assert drive.torque_piece(sc, 0.0, tr / 2, dt) == ramp
    assert drive.torque_piece(sc, tr + dt, tm - 2 * dt, dt) == hold
    assert drive.torque_piece(sc, tm + dt, sc.duration, dt) == modulation
    for lo, hi in [(tr - dt / 2, tr + dt), (tm - 2 * dt, tm + dt), (0.0, sc.duration), (tm - dt / 2, tm + 1e-3)]:
        assert drive.torque_piece(sc, lo, hi, dt) == whole  # a span reaching a boundary takes the whole formula
    assert max(len(ramp), len(hold), len(modulation)) < len(whole)


@pytest.mark.lammps
@pytest.mark.parametrize("waveform", ["triangle", "sine", "narrowband"])
def test_each_piece_gives_the_whole_formulas_bits_in_lammps(waveform):
    sc = _scene(waveform)
    whole = drive.torque_formula(sc)
    lmp = profile.new_lammps()
    try:
        def value(text, t):  # LAMMPS's own arithmetic, at the exact double t (repr reads back exactly)
            lmp.command(f'variable probe equal "{text.replace("time", repr(float(t)))}"')
            return lmp.extract_variable("probe", None, 0)

        checked = 0
        for piece, times in _phase_times(sc).items():
            for t in times:
                a, b = value(whole, t), value(piece, t)
                assert a == b, f"t = {t!r}: whole {a!r}, piece {b!r}"
                assert a == pytest.approx(float(drive.applied_torque(sc, np.array([t]))[0]), rel=1e-13, abs=1e-25)
                checked += 1
        assert checked > 30
    finally:
        lmp.close()
