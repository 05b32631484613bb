"""The overcenter lock state machine on synthetic observations (no MuJoCo)."""

from __future__ import annotations

import numpy as np
import pytest

from mjleg.errors import DesignError
from mjleg.lock import LockSettings, LockState, initial_machine, step

S = LockSettings()


def _run(machine, angles, velocities, loads, heel, toe):
    events = []
    for k, obs in enumerate(zip(angles, velocities, loads, heel, toe, strict=True)):
        a, v, load, h, t = (np.atleast_1d(x) for x in obs)
        machine, tr = step(machine, time=float(k), heel_contact=h, toe_contact=t, angle=a.astype(float),
                           velocity=v.astype(float), load=load.astype(float), settings=S)
        if tr is not None:
            events += [(k, LockState(dst).name, c) for dst, c in zip(tr.target, tr.cause, strict=True)]
    return machine, events


def test_ankle_cycle_heel_strike_lock_unload():
    m = initial_machine(is_knee=np.array([False]), lockable=np.array([True]))
    #        swing  HC   plantarflex   min   load ..........   unloaded  swing
    vel = [0.0, -1.0, -1.0, -0.5, 0.5, 1.0, 1.0, -1.0, -1.0, -1.0, 0.0]
    load = [0.0, 0.0, 0.0, 0.0, 0.0, 5.0, 50.0, 20.0, 0.2, 0.0, 0.0]
    heel = [0, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0]
    toe = [0, 0, 0, 0, 0, 1, 1, 1, 1, 0, 0]
    _, events = _run(m, np.zeros(11), vel, load, heel, toe)
    assert events == [(1, "ARMED", "heel contact"), (4, "LOCKED", "maximum plantarflexion"),
                      (8, "FREE", "spring unloaded")]


def test_knee_arms_only_after_swing_flexion_and_locks_at_extension():
    m = initial_machine(is_knee=np.array([True]), lockable=np.array([True]))
    angle = [0.1, 0.3, 0.2, 0.9, 1.0, 0.6, 0.3, 0.0, -0.05, -0.04]
    vel = [1.0, 0.5, -0.5, 1.0, 0.1, -1.0, -1.0, -1.0, -0.1, 0.2]
    n = len(angle)
    _, events = _run(m, angle, vel, np.zeros(n), np.zeros(n), np.zeros(n))
    # Extending below knee_arm_angle at k=2 is not the end of swing: no swing flexion was seen yet.
    assert events == [(6, "ARMED", "end of swing"), (9, "LOCKED", "maximum knee extension")]


def test_never_loaded_lock_is_released_at_toe_off():
    m = initial_machine(is_knee=np.array([False]), lockable=np.array([True]))
    _, events = _run(m, np.zeros(5), [-1.0, 0.5, 0.5, 0.5, 0.5], np.zeros(5), [1, 1, 1, 0, 0], [0, 1, 1, 0, 0])
    assert events[-1] == (3, "FREE", "toe-off, never loaded")


def test_fixed_units_never_change_and_units_are_independent():
    m = initial_machine(is_knee=np.array([False, False]), lockable=np.array([False, True]))
    m, events = _run(m, np.zeros((3, 2)), [[-1, -1], [1, 1], [1, 1]], np.zeros((3, 2)),
                     [[1, 1], [1, 1], [1, 1]], np.zeros((3, 2)))
    assert m.mode.tolist() == [LockState.FIXED, LockState.LOCKED]
    assert len(events) == 2


def test_shape_and_settings_are_checked():
    m = initial_machine(is_knee=np.array([False]), lockable=np.array([True]))
    with pytest.raises(ValueError, match=r"angle must have shape \(1,\)"):
        step(m, time=0.0, heel_contact=True, toe_contact=False, angle=np.zeros(2), velocity=np.zeros(1),
             load=np.zeros(1), settings=S)
    with pytest.raises(DesignError, match="unload_load"):
        LockSettings(engage_load=1.0, unload_load=2.0)
