"""The overcenter lock state machine on synthetic observations (no MuJoCo)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mjleg.errors import DesignError
from mjleg.sim.lock import LockSettings, LockState, initial_machine, kinematic_cues, needs_step, step, wake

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
    velocity, heel, toe = [-1.0, 0.5, 0.5, 0.5, 0.5], [1, 1, 1, 0, 0], [0, 1, 1, 0, 0]
    _, events = _run(m, np.zeros(5), velocity, np.zeros(5), heel, toe)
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


def _machine_fields(m):
    return [m.mode, m.loaded, m.heel_before, m.toe_before, m.swing_seen]


@pytest.mark.parametrize("seed", range(6))
def test_skipping_quiet_observations_is_exact(seed):
    """A caller that steps only when needs_step says so sees the same machines and transitions as one that
    steps every observation (random walks through all states, knees and ankles, lockable and fixed)."""
    rng = np.random.default_rng(seed)
    n_units, n_obs = 6, 3000
    is_knee = np.array([True, True, True, False, False, False])
    lockable = np.array([True, True, False, True, True, False])
    t = np.arange(n_obs) * 0.01
    angle = 0.6 + 0.7 * np.sin(2 * np.pi * t[:, None] / 1.1 + rng.uniform(0, 6, n_units))
    velocity = np.gradient(angle, axis=0) / 0.01 + rng.normal(0, 0.3, angle.shape)
    load = np.abs(rng.normal(0, 3, angle.shape)) * (rng.uniform(size=angle.shape) < 0.7)
    heel = (np.sin(2 * np.pi * t / 1.1) > 0.1)
    toe = (np.sin(2 * np.pi * t / 1.1 - 1.5) > 0.0)
    cues = kinematic_cues(is_knee=is_knee, angle=angle, velocity=velocity, settings=S)
    every = gated = initial_machine(is_knee=is_knee, lockable=lockable)
    w = wake(gated, S)
    seen = (False, False)
    every_events, gated_events, steps = [], [], 0
    for k in range(n_obs):
        obs = dict(time=t[k], heel_contact=bool(heel[k]), toe_contact=bool(toe[k]), angle=angle[k],
                   velocity=velocity[k], load=load[k], settings=S)
        every, tr = step(every, **obs)
        if tr is not None:
            every_events.append((k, tr.units.tolist(), tr.target.tolist(), tr.cause))
        contact = (bool(heel[k]), bool(toe[k]))
        if needs_step(w, contact_changed=contact != seen, cue_hit=bool(w.hits(cues[k])), load=load[k]):
            steps += 1
            seen = contact
            gated, tr = step(gated, **obs)
            w = wake(gated, S)
            if tr is not None:
                gated_events.append((k, tr.units.tolist(), tr.target.tolist(), tr.cause))
        for a, b in zip(_machine_fields(every), _machine_fields(gated), strict=True):
            np.testing.assert_array_equal(a, b, err_msg=f"observation {k}")
    assert gated_events == every_events
    assert {LockState.ARMED, LockState.LOCKED, LockState.FREE} <= {s for e in every_events for s in e[2]}
    assert steps < n_obs  # the skipping is not vacuous


def test_kinematic_cues_shape_is_checked():
    with pytest.raises(ValueError, match="angle"):
        kinematic_cues(is_knee=np.array([True]), angle=np.zeros((4, 2)), velocity=np.zeros((4, 2)),
                       settings=S)


@pytest.mark.parametrize("seed", range(4))
def test_cue_schedule_finds_the_next_sample_a_cue_can_matter(seed):
    """CueSchedule.next_hit(w, k) is the first sample >= k where w.hits(cues) holds (samples if none), for
    machines in every state."""
    from mjleg.sim.lock import CueSchedule

    rng = np.random.default_rng(seed)
    n_obs, n_units = 400, 7
    cues = (rng.uniform(size=(n_obs, n_units, 3)) < 0.02) * np.array([1, 2, 4])
    cues = cues.sum(axis=2).astype(np.uint8)
    schedule = CueSchedule(cues)
    is_knee = rng.uniform(size=n_units) < 0.5
    for _ in range(20):
        m = initial_machine(is_knee=is_knee, lockable=np.ones(n_units, bool))
        m = dataclasses.replace(m, mode=rng.integers(0, 3, n_units).astype(np.int8),
                                swing_seen=rng.uniform(size=n_units) < 0.5)
        w = wake(m, S)
        hits = np.flatnonzero(w.hits(cues))
        for k in rng.integers(0, n_obs + 1, 15):
            later = hits[hits >= k]
            assert schedule.next_hit(w, int(k)) == (int(later[0]) if later.size else n_obs)


def test_load_window_is_the_thresholds_exactly():
    """Wake.load_crossed is load < unload_load (locked and loaded) or load > engage_load (locked, not yet
    loaded), at the thresholds themselves too."""
    m = initial_machine(is_knee=np.zeros(3, bool), lockable=np.ones(3, bool))
    m = dataclasses.replace(m, mode=np.array([2, 2, 0], np.int8), loaded=np.array([False, True, False]))
    w = wake(m, S)
    e, u = S.engage_load, S.unload_load
    cases = [((e, u, 1e9), False), ((np.nextafter(e, 10), u, 0.0), True),
             ((0.0, np.nextafter(u, 0), 0.0), True), ((e, 1e3, np.inf), False)]
    for load, crossed in cases:
        assert w.load_crossed(list(load)) is crossed, load
        assert w.load_crossed([-v for v in load]) is crossed, load  # a load is the force's magnitude
        assert w.load_crossed([0.0, *load], at=[1, 2, 3]) is crossed, load
