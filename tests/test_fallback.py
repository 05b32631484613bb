"""Passive fallback (drivers off): back-EMF braking in closed form, MuJoCo's rotor balance, SEA vs LPS."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mjleg.motors import get_motor
from mjleg.params import default_design
from mjleg.sim.fallback import (
    FallbackSettings,
    WindingState,
    format_fallback_table,
    passive_fallback,
    rotor_damping,
    stance_mask,
)
from mjleg.sim.model import build_model
from mjleg.sim.rollout import RolloutSettings, simulate
from tests.conftest import sea_design


@pytest.fixture(scope="module")
def lps(gait):
    return passive_fallback(default_design(), gait)


@pytest.fixture(scope="module")
def sea(gait):
    return passive_fallback(sea_design(), gait)


def test_shorted_winding_damping_is_k2_over_r_through_the_reduction():
    m = get_motor("EC30_4p")
    c = rotor_damping(m, reduction=300.0, series_stiffness=1500.0, winding="shorted")
    assert c == pytest.approx(m.torque_constant_Nm_per_A**2 / m.resistance_ohm * 300.0**2, rel=1e-15)
    fh = get_motor("FH3274_BP4")  # datasheet viscous friction adds to the braking
    c = rotor_damping(fh, reduction=200.0, series_stiffness=1500.0, winding=WindingState.SHORTED)
    k2r = fh.torque_constant_Nm_per_A**2 / fh.resistance_ohm
    assert c == pytest.approx((k2r + fh.viscous_friction_Nm_s_per_rad) * 200.0**2, rel=1e-15)


def test_open_winding_damping_is_the_friction_estimate():
    m = get_motor("EC30_4p")
    s = FallbackSettings(open_damping_ratio=0.2)
    c = rotor_damping(m, reduction=300.0, series_stiffness=1500.0, winding="open", settings=s)
    assert c == pytest.approx(2 * 0.2 * np.sqrt(1500.0 * m.rotor_inertia_kg_m2 * 300.0**2))


def test_braking_torque_is_k2_over_r_times_motor_speed_through_the_drivetrain(lps):
    design = default_design()
    for j in ("knee", "ankle"):
        fj = lps.shorted.joint(j)
        jt = lps.shorted.trace.joint(j)
        m = get_motor(design.joint(j).motor)
        n = design.joint(j).reduction
        k2r = m.torque_constant_Nm_per_A**2 / m.resistance_ohm
        np.testing.assert_allclose(fj.braking_torque, -n * k2r * jt.motor_speed, rtol=1e-15)
        # MuJoCo's rotor: I·N²·q''_m = -tau_ss - c·q'_m, with the damping applied at the step's start speed
        # v_k = v_mid - h·a/2 (the trace records the midpoint speed v_mid, paired with the step's torque)
        h = lps.shorted.trace.timestep
        v_start = jt.motor_speed - 0.5 * h * jt.motor_acceleration
        balance = -n * k2r * v_start - m.rotor_inertia_kg_m2 * n * jt.motor_acceleration
        scale = np.max(np.abs(jt.series_torque))
        assert np.max(np.abs(jt.series_torque - balance)) < 1e-6 * scale
        # the reported (midpoint) braking torque differs from the step's by c·h·a/2: first order in h
        assert np.max(np.abs(fj.braking_torque - (-n * k2r * v_start))) < 0.02 * scale
        assert np.all(lps.open.joint(j).braking_torque == 0.0)


def test_open_winding_series_spring_carries_only_the_rotor_inertia(lps):
    design = default_design()
    for j in ("knee", "ankle"):
        jt = lps.open.trace.joint(j)
        m = get_motor(design.joint(j).motor)
        n = design.joint(j).reduction
        damping = lps.open.joint(j).rotor_damping / n  # at the motor speed
        v_start = jt.motor_speed - 0.5 * lps.open.trace.timestep * jt.motor_acceleration  # MuJoCo's v_k
        balance = -m.rotor_inertia_kg_m2 * n * jt.motor_acceleration - damping * v_start
        assert np.max(np.abs(jt.series_torque - balance)) < 1e-6 * np.max(np.abs(jt.series_torque))
        np.testing.assert_array_equal(jt.motor_torque, 0.0)  # no actuator force with the drivers off


def test_stance_is_heel_contact_to_the_gaits_toe_off(lps, gait):
    tr = lps.open.trace
    stance = stance_mask(tr)
    np.testing.assert_array_equal(stance, tr.time < gait.events.toe_off)
    assert 0.55 < stance.mean() < 0.65  # Winter's stride: toe-off at 61 %
    # without the gait's toe-off: the contacts' window from heel touch-down to toe lift-off
    meta = {**tr.meta, "gait": {k: v for k, v in tr.meta["gait"].items() if k != "toe_off_s"}}
    bare = dataclasses.replace(tr, meta=meta)
    assert np.mean(stance_mask(bare) != stance) < 0.07  # the 15 mm contact margin shifts both edges a little
    assert stance_mask(bare).mean() > 0.55  # the contact flags alone miss mid-stance (foot flat)


def test_passive_strides_are_periodic(lps):
    for mode in (lps.open, lps.shorted):
        assert mode.trace.periodicity_residual < FallbackSettings().periodic_tolerance


def test_lps_gives_more_passive_support_than_sea(lps, sea):
    # the paper's claim (section VI): the lockable parallel spring still gives a stiffness without power
    for j in ("knee", "ankle"):
        assert lps.open.joint(j).stance_support > sea.open.joint(j).stance_support + 0.2
        assert lps.open.joint(j).stance_rms_deficit < sea.open.joint(j).stance_rms_deficit
    assert lps.open.knee.early_stance_support > 3 * sea.open.knee.early_stance_support
    # shorting the winding brakes hard: the knee holds in early stance whatever the configuration
    assert lps.shorted.knee.holds and sea.shorted.knee.holds


def test_support_and_deficit_follow_their_definitions(lps):
    fj = lps.open.knee
    stance = stance_mask(lps.open.trace)
    g, d = fj.gait_torque[stance], fj.delivered_torque[stance]
    given = np.clip(d * np.sign(g), 0.0, np.abs(g))
    assert fj.stance_support == pytest.approx(given.sum() / np.abs(g).sum())
    assert fj.rms_deficit == pytest.approx(np.sqrt(np.mean((fj.gait_torque - fj.delivered_torque) ** 2)))
    assert 0.0 <= fj.stance_support <= 1.0
    assert fj.holds == (fj.early_stance_support >= FallbackSettings().hold_fraction)
    assert lps.open.ankle.holds is None


def test_summary_and_table(lps):
    s = lps.to_dict()
    assert set(s) >= {"open", "shorted", "settings", "configs"}
    assert s["shorted"]["knee_holds"] is True
    text = format_fallback_table(s)
    assert "shorted" in text and "early-stance" in text


def test_drivers_off_refuses_a_model_with_the_controller_bias(gait):
    lm = build_model(default_design())
    with pytest.raises(ValueError, match="passive_model"):
        simulate(lm, gait, settings=RolloutSettings(drivers_off=True))


def test_passive_figures_converge_with_the_timestep(gait, lps):
    fine = passive_fallback(default_design(), gait, timestep=5e-4)
    for mode in ("open", "shorted"):
        for j in ("knee", "ankle"):
            a, b = getattr(lps, mode).joint(j), getattr(fine, mode).joint(j)
            assert a.stance_support == pytest.approx(b.stance_support, abs=0.02)
            assert a.stance_rms_deficit == pytest.approx(b.stance_rms_deficit, rel=0.05, abs=0.5)
