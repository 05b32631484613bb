"""Physics invariants of the stride rollout (MuJoCo forces vs the gait and the paper's closed form)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import config_designs, sea_design

from mjleg.motors import get_motor
from mjleg.params import default_design
from mjleg.sim.lock import LockSettings, LockState
from mjleg.sim.rollout import RolloutSettings


@pytest.mark.parametrize("name", list(config_designs()))
def test_delivered_torque_matches_gait_moment(rollout, name):
    trace = rollout(config_designs()[name])
    for joint in ("knee", "ankle"):
        jt = trace.joint(joint)
        peak = np.max(np.abs(jt.gait_torque))
        assert jt.torque_error_rms < 0.01 * peak, f"{name} {joint}: {jt.torque_error_rms:.3f} N·m RMS"
        # The delivered torque is the sum of what MuJoCo computed, nothing else.
        np.testing.assert_array_equal(jt.delivered_torque,
                                      jt.series_torque + jt.parallel_torque + jt.limit_torque)


def test_joint_tracking_error_is_below_0_05_deg_rms(rollout):
    trace = rollout(default_design())
    for joint in ("knee", "ankle"):
        assert math.degrees(trace.joint(joint).tracking_error_rms) < 0.05


def _periodic_derivative(x: np.ndarray, dt: float) -> np.ndarray:
    return (np.roll(x, -1) - np.roll(x, 1)) / (2.0 * dt)


@pytest.mark.parametrize("joint", ["knee", "ankle"])
def test_sea_rollout_agrees_with_closed_form(rollout, joint):
    """Eqs. 2, 5, 7 and 10 (without efficiency) against the MuJoCo rollout, within 2 % of each signal's
    peak."""
    design = sea_design()
    trace = rollout(design)
    jt = trace.joint(joint)
    unit = design.joint(joint)
    n_red, k_s = unit.reduction, unit.series_stiffness
    inertia = get_motor(unit.motor).rotor_inertia_kg_m2
    dt = trace.timestep
    tau = jt.gait_torque
    angle_cf = n_red * (jt.angle + tau / k_s)  # eq. 5
    speed_cf = _periodic_derivative(angle_cf, dt)  # eq. 7
    accel_cf = _periodic_derivative(speed_cf, dt)
    torque_cf = inertia * accel_cf + tau / n_red  # eq. 10, eta = 1
    series_cf = k_s * (jt.motor_angle / n_red - jt.angle)  # eq. 2 in mjleg's sign convention
    for label, sim, ref in (
        ("motor angle", jt.motor_angle, angle_cf),
        ("motor speed", jt.motor_speed, speed_cf),
        ("motor torque", jt.motor_torque, torque_cf),
        ("series torque", jt.series_torque, series_cf),
    ):
        err = np.max(np.abs(sim - ref)) / np.max(np.abs(ref))
        assert err < 0.02, f"{joint} {label}: {100 * err:.2f} % of peak"


def test_lps_spring_is_slack_while_unlocked(rollout):
    """Unlocked, the spring carries nothing but the residual load it was released at (< unload_load)."""
    trace = rollout(default_design())
    tolerance = LockSettings().unload_load  # N·m
    for joint in ("knee", "ankle"):
        jt = trace.joint(joint)
        unlocked = jt.lock_state != LockState.LOCKED
        assert unlocked.any() and (~unlocked).any()
        assert np.max(np.abs(jt.parallel_torque[unlocked])) < tolerance
        # Away from the release step the spring is exactly slack.
        released = np.flatnonzero(np.diff(jt.lock_state.astype(int)) < 0) + 1
        quiet = unlocked.copy()
        quiet[released] = False
        assert np.max(np.abs(jt.parallel_torque[quiet])) < 0.05


def test_ankle_locks_within_one_step_of_maximum_plantarflexion(rollout):
    trace = rollout(default_design())
    jt = trace.ankle
    locks = [e for e in trace.events if e.joint == "ankle" and e.target == "locked"]
    assert len(locks) == 1
    lock = locks[0]
    # The plantarflexion extremum after heel contact (first 20 % of the stride).
    early = trace.time < 0.2 * trace.period
    k_min = int(np.argmin(np.where(early, jt.angle, np.inf)))
    assert abs(lock.time - trace.time[k_min]) <= trace.timestep + 1e-12
    assert lock.cause == "maximum plantarflexion"
    # The carriage is anchored at that angle and the spring then carries load.
    locked = jt.lock_state == LockState.LOCKED
    assert np.max(np.abs(jt.parallel_torque[locked])) > 50.0


def test_locks_never_release_under_load(rollout):
    trace = rollout(default_design())
    unlocks = [e for e in trace.events if e.target == "free"]
    assert {e.joint for e in unlocks} == {"knee", "ankle"}
    for e in unlocks:
        assert e.load < 1.0, e  # N·m, well under the 2 N·m that counts as loaded


def test_knee_stop_torque_is_kp2_times_penetration(rollout):
    design = default_design()
    trace = rollout(design)
    knee = trace.knee
    k_p2, limit = design.knee.limit_stiffness, design.knee.limit_angle
    penetration = limit - knee.angle
    active = penetration > math.radians(0.2)
    assert active.sum() > 10
    expected = k_p2 * penetration[active]
    np.testing.assert_allclose(knee.limit_torque[active], expected, rtol=1e-9)
    assert np.all(knee.limit_torque[penetration < 0] == 0.0)


def test_rollout_is_bit_for_bit_deterministic(gait):
    from mjleg.sim.rollout import simulate_design

    a = simulate_design(default_design(), gait)
    b = simulate_design(default_design(), gait)
    for joint in ("knee", "ankle"):
        for (name, x), (_, y) in zip(a.joint(joint).arrays(), b.joint(joint).arrays(), strict=True):
            assert np.array_equal(x, y), f"{joint}.{name} differs"
    assert a.events == b.events


def test_rollout_reaches_periodic_state(rollout):
    trace = rollout(default_design())
    assert trace.periodicity_residual < 1e-6
    assert trace.strides_run >= 2


def test_bank_legs_match_single_leg_rollouts(gait):
    """A bank (one leg per design, one MjModel) gives each leg the same stride as its own model."""
    from mjleg.sim.model import build_model
    from mjleg.sim.rollout import simulate, simulate_design

    designs = [default_design(), sea_design()]
    bank = simulate(build_model(designs), gait)
    for design, trace in zip(designs, bank, strict=True):
        single = simulate_design(design, gait)
        for joint in ("knee", "ankle"):
            np.testing.assert_allclose(trace.joint(joint).motor_torque, single.joint(joint).motor_torque,
                                       rtol=0, atol=1e-9)


def test_bank_of_one_leg_computes_its_own_contacts(gait):
    from mjleg.sim.model import build_model
    from mjleg.sim.rollout import contact_schedule, simulate

    bank = build_model([default_design()])
    assert bank.prefix == ("p0/",)
    trace = simulate(bank, gait)[0]
    reference = contact_schedule(gait)
    np.testing.assert_array_equal(trace.heel_contact, reference.heel)
    np.testing.assert_array_equal(trace.toe_contact, reference.toe)


def test_lean_banks_give_the_same_strides(gait):
    """The optimiser's banks: no geoms (bit-identical) and only one joint's actuation unit (the other joint's
    unit does not act on it: the ankle to round-off, the knee to ≤ 1e-8 relative)."""
    from mjleg.sim.model import build_model
    from mjleg.sim.rollout import contact_schedule, simulate

    contacts = contact_schedule(gait)
    designs = list(config_designs().values())[:4]
    full = simulate(build_model(designs), gait, contacts=contacts)
    lean = simulate(build_model(designs, dynamics_only=True), gait, contacts=contacts)
    for a, b in zip(full, lean, strict=True):
        for joint in ("knee", "ankle"):
            for (name, x), (_, y) in zip(a.joint(joint).arrays(), b.joint(joint).arrays(), strict=True):
                assert np.array_equal(x, y), f"{joint}.{name} differs without geoms"
    for joint, rtol in (("ankle", 1e-12), ("knee", 1e-8)):
        alone = simulate(build_model(designs, dynamics_only=True, joints=(joint,)), gait, contacts=contacts)
        for a, b in zip(full, alone, strict=True):
            assert b.joints == (joint,)
            with pytest.raises(KeyError, match="no .* trace"):
                b.joint("knee" if joint == "ankle" else "ankle")
            x, y = a.joint(joint), b.joint(joint)
            scale = np.max(np.abs(x.motor_torque))
            assert np.max(np.abs(x.motor_torque - y.motor_torque)) <= rtol * scale
            assert np.max(np.abs(x.motor_speed - y.motor_speed)) <= rtol * np.max(np.abs(x.motor_speed))
            np.testing.assert_array_equal(x.lock_state, y.lock_state)
            timing = [(e.time, e.source, e.target, e.cause) for e in a.events if e.joint == joint]
            assert timing == [(e.time, e.source, e.target, e.cause) for e in b.events]


def test_single_joint_trace_round_trips(gait, tmp_path):
    from mjleg.sim.model import build_model
    from mjleg.sim.rollout import simulate
    from mjleg.sim.trace import StrideTrace

    trace = simulate(build_model(default_design(), joints=("ankle",)), gait,
                     settings=RolloutSettings(max_strides=1))[0]
    back = StrideTrace.load(trace.save(tmp_path / "ankle.npz"))
    assert back.knee is None and back.joints == ("ankle",)
    np.testing.assert_array_equal(back.ankle.motor_torque, trace.ankle.motor_torque)


def test_build_model_refuses_bad_joints():
    from mjleg.errors import DesignError
    from mjleg.sim.model import build_model

    for joints in ((), ("hip",), "knee"):
        with pytest.raises(DesignError, match="joints must be"):
            build_model(default_design(), joints=joints)


@pytest.mark.parametrize(("joint", "config"), [("ankle", "lps"), ("ankle", "sea"), ("ankle", "fss"),
                                             ("knee", "lps"), ("knee", "sea")])
def test_a_units_only_bank_gives_the_whole_legs_forces(joint, config):
    """``build_model(units_only=True)`` integrates the actuation units alone (models/units.xml, one body per
    unit). The joints are prescribed, so on random designs the units' motor torques and energies equal the
    whole leg's to 1e-9 relative, with the same lock events at the same steps."""
    from mjleg.optimise.objective import joint_metrics, make_problem
    from mjleg.sim.gait import default_gait
    from mjleg.sim.model import build_model
    from mjleg.sim.rollout import contact_schedule, simulate

    problem = make_problem(joint, config)
    rng = np.random.default_rng(11)
    s = problem.space
    designs = [s.to_leg(row) for row in s.lower + rng.uniform(size=(6, s.dimensions)) * (s.upper - s.lower)]
    gait = default_gait()
    contacts = contact_schedule(gait)
    settings = RolloutSettings(max_strides=problem.max_strides)
    models = [build_model(designs, dynamics_only=True, joints=(joint,), units_only=u) for u in (False, True)]
    assert models[1].model.nbody == 1 + len(designs)  # the world and one body per unit
    whole, units = (simulate(lm, gait, settings=settings, contacts=contacts) for lm in models)
    for a, b, design in zip(whole, units, designs, strict=True):
        ja, jb = a.joint(joint), b.joint(joint)
        peak = np.max(np.abs(ja.motor_torque))
        assert np.max(np.abs(ja.motor_torque - jb.motor_torque)) <= 1e-9 * peak
        ea = joint_metrics(a, design, joint)["electrical_energy"]
        eb = joint_metrics(b, design, joint)["electrical_energy"]
        assert abs(ea - eb) <= 1e-9 * abs(ea)
        assert [dataclasses.replace(e, load=0.0) for e in a.events] == \
            [dataclasses.replace(e, load=0.0) for e in b.events]
        np.testing.assert_allclose([e.load for e in b.events], [e.load for e in a.events], rtol=1e-9,
                                   atol=1e-9)


@pytest.mark.parametrize("config", ["lps", "sea", "fss"])
def test_an_ankle_only_bank_starts_late_and_gives_the_two_joint_banks_ankle(config):
    """Without a knee unit the warm-up starts just before touch-down (a fixed spring: 0.1 s earlier), not at
    the swing's peak: fewer steps, and the ankle's motor torque, energy and lock events are those of a bank
    with both units, whose knee needs the whole late swing."""
    from mjleg.optimise.objective import joint_metrics, make_problem
    from mjleg.sim.gait import default_gait
    from mjleg.sim.model import build_model
    from mjleg.sim.rollout import contact_schedule, simulate

    problem = make_problem("ankle", config)
    rng = np.random.default_rng(5)
    s = problem.space
    designs = [s.to_leg(row) for row in s.lower + rng.uniform(size=(5, s.dimensions)) * (s.upper - s.lower)]
    gait, settings = default_gait(), RolloutSettings(max_strides=problem.max_strides)
    contacts = contact_schedule(gait)
    both, ankle = (simulate(build_model(designs, dynamics_only=True, joints=joints, units_only=True), gait,
                            settings=settings, contacts=contacts)
                   for joints in (("knee", "ankle"), ("ankle",)))
    assert ankle[0].steps_simulated < both[0].steps_simulated
    for a, b, design in zip(both, ankle, designs, strict=True):
        ja, jb = a.joint("ankle"), b.joint("ankle")
        assert np.max(np.abs(ja.motor_torque - jb.motor_torque)) <= 1e-9 * np.max(np.abs(ja.motor_torque))
        ea, eb = (joint_metrics(t, design, "ankle")["electrical_energy"] for t in (a, b))
        assert abs(ea - eb) <= 1e-9 * abs(ea)
        assert [dataclasses.replace(e, load=0.0) for e in a.events if e.joint == "ankle"] == \
            [dataclasses.replace(e, load=0.0) for e in b.events]
