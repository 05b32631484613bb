"""Drivetrain (eqs. 9–11) and DC motor (eqs. 12–17) stages, energy metrics, MuJoCo dcmotor cross-check."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from synthetic_trace import design, grid, joint_trace, stride, zero_joint

from mjleg.electrical.drivetrain import (
    DrivetrainOptions,
    gearhead_data,
    gearhead_efficiency,
    transmission_factor,
)
from mjleg.electrical.energy import run_electrical
from mjleg.electrical.motor import COPPER_ALPHA_PER_K, MotorModelOptions, motor_electrical, resistance_at
from mjleg.errors import DesignError
from mjleg.motors import get_motor
from mjleg.sim.signals import stride_integral

DT = stride().period / stride().time.size


def run(tr=None, **options):
    return run_electrical(tr or stride(), design(), options=options, stages=("energy",))


@pytest.mark.parametrize(
    ("ratio", "expected"), [(10, 0.82), (30, 0.75), (80, 0.69), (150, 0.66), (300, 0.62)]
)
def test_stage_model_reproduces_estimate_e3(ratio, expected):
    assert gearhead_efficiency(ratio) == pytest.approx(expected, abs=0.006)


def test_gearhead_models():
    assert gearhead_efficiency(1.0) == 1.0  # no gearhead
    assert gearhead_efficiency(1e6) == 0.5  # floor: the paper's lower bound
    assert gearhead_efficiency(79.33, model="table") == pytest.approx(0.70)
    assert gearhead_efficiency(12.0, model="table") == pytest.approx(0.81)
    assert gearhead_efficiency(5.0, model="table") == pytest.approx(0.81)  # constant beyond the ends
    assert gearhead_efficiency(40.0, model="constant", constant=0.77) == 0.77


def test_gearhead_basis_is_an_option_and_is_reported():
    physical = run()
    total = run(drivetrain=DrivetrainOptions(gearhead_ratio_basis="total"))
    assert total["drivetrain"].ankle.lookup_ratio == 300.0
    assert physical["drivetrain"].ankle.lookup_ratio == pytest.approx(2.0)
    assert physical["drivetrain"].ankle.gearhead_efficiency > total["drivetrain"].ankle.gearhead_efficiency
    assert physical["energy"].ankle.electrical_energy < 0.85 * total["energy"].ankle.electrical_energy
    assert physical.summary()["drivetrain"]["options"]["gearhead_ratio_basis"] == "gearhead"
    assert total.summary()["drivetrain"]["options"]["gearhead_ratio_basis"] == "total"


@pytest.mark.parametrize("ratio", [1.01, 1.5, 2.0, 3.0, 3.5, 10.0, 150.0, 1500.0])
def test_no_gearhead_ratio_gets_more_than_one_real_stage(ratio):
    """A gearhead has at least one stage: the stage model never beats one stage's 90 %, the table its 81 %."""
    one_stage = gearhead_data()["stage_model"]["stage_efficiency"]
    assert gearhead_efficiency(ratio) <= one_stage
    assert gearhead_efficiency(ratio, model="table") <= 0.81


def test_efficiency_by_power_direction_eq11():
    res = run()
    jt, dr = stride().ankle, res["drivetrain"].ankle
    load = jt.series_torque / jt.reduction
    eta = dr.chain_efficiency
    p = dr.series_power
    # samples whose cell (half a step either side) holds no sign change of p_ss: eq. 11 exactly
    ends = (0.5 * (np.roll(p, 1) + p), 0.5 * (p + np.roll(p, -1)))
    calm = ((ends[0] > 0) == (p > 0)) & ((ends[1] > 0) == (p > 0))
    driving, braking = calm & (p > 0), calm & (p <= 0)
    assert driving.any() and braking.any() and (~calm).any()
    np.testing.assert_allclose(dr.motor_torque[driving], (jt.motor_torque - load + load / eta)[driving])
    np.testing.assert_allclose(dr.motor_torque[braking], (jt.motor_torque - load + load * eta)[braking])
    # the others: the cell's time average of the two branches, between them
    assert np.all((dr.efficiency_factor >= eta - 1e-12) & (dr.efficiency_factor <= 1 / eta + 1e-12))
    assert np.all(dr.transmission_loss_power >= -1e-12)
    div = run(drivetrain=DrivetrainOptions(efficiency_mode="divisor"))["drivetrain"].ankle
    np.testing.assert_allclose(div.motor_torque, jt.motor_torque - load + load / eta)


def test_a_sign_change_inside_a_cell_weights_the_branches_by_the_time_on_each_side():
    """p_ss linear between samples: 0.2 at sample 1, -1 at sample 2 crosses zero h/6 after sample 1, so
    sample 1's cell [-h/2, +h/2] is driving for 2/3 of it; sample 2's cell is all braking."""
    eta = 0.6
    factor = transmission_factor(np.array([1.0, 0.2, -1.0, -1.0, 1.0, 1.0]), eta)
    assert factor[1] == pytest.approx(2 / 3 / eta + 1 / 3 * eta, rel=1e-12)
    assert factor[2] == pytest.approx(eta, rel=1e-12) and factor[0] == pytest.approx(1 / eta, rel=1e-12)
    # a crossing exactly on the cell boundary (the midpoint of two samples) leaves both samples pure
    both = transmission_factor(np.array([1.0, 1.0, -1.0, -1.0]), eta)
    np.testing.assert_allclose(both, [1 / eta, 1 / eta, eta, eta], rtol=1e-12)
    assert np.all(transmission_factor(np.array([0.5, -0.2]), eta, "divisor") == 1 / eta)


def test_motor_energy_closes():
    """Motor electrical = mechanical + copper losses (+ the eta_me factor) within 0.5 %."""
    for opts in (
        MotorModelOptions(),
        MotorModelOptions(inductance=True),
        MotorModelOptions(efficiency_factor=False),
    ):
        res = run(motor=opts)
        for j in ("knee", "ankle"):
            e, m, d = res["energy"].joint(j), res["motor"].joint(j), res["drivetrain"].joint(j)
            e_ui = stride_integral(m.terminal_power, DT)
            assert e_ui == pytest.approx(e.mechanical_energy + e.copper_loss_energy, rel=5e-3)
            assert e.motor_bookkeeping_error < 1e-9
            assert e.electrical_energy == pytest.approx(e_ui + e.efficiency_factor_loss_energy, rel=1e-12)
            # mechanical energy = joint-side spring work + transmission losses (rotor inertia: zero net)
            assert e.mechanical_energy == pytest.approx(
                stride_integral(d.series_power + d.transmission_loss_power, DT), rel=5e-3, abs=1e-6
            )


def test_eta_me_factor_divides_when_consuming_and_multiplies_when_generating():
    m = run()["motor"].knee
    pos = m.terminal_power > 0
    np.testing.assert_allclose(m.electrical_power[pos], m.terminal_power[pos] / 0.89)
    np.testing.assert_allclose(m.electrical_power[~pos], m.terminal_power[~pos] * 0.89)
    off = run(motor=MotorModelOptions(efficiency_factor=False))["motor"].knee
    np.testing.assert_array_equal(off.electrical_power, off.terminal_power)


def test_current_and_voltage_laws():
    motor = get_motor("EC30_4p")
    tau = np.array([0.1, -0.2, 0.0])
    w = np.array([100.0, 500.0, -300.0])
    m = motor_electrical(motor, tau, w, 1e-3, MotorModelOptions())
    np.testing.assert_allclose(m.current, tau / 0.0136)
    np.testing.assert_allclose(m.voltage, 0.102 * tau / 0.0136 + 0.0136 * w)
    hot = motor_electrical(motor, tau, w, 1e-3, MotorModelOptions(winding_temperature_C=125.0))
    assert hot.resistance == pytest.approx(0.102 * (1 + COPPER_ALPHA_PER_K * 100))
    assert resistance_at(motor, 25.0) == motor.resistance_ohm


def test_zero_torque_stride_costs_nothing():
    t = grid()
    tr = stride(zero_joint(t, speed=300.0), zero_joint(t, speed=-200.0))
    res = run_electrical(tr, design())
    for j in ("knee", "ankle"):
        assert res["energy"].joint(j).electrical_energy == 0.0
        assert res["thermal"].joint(j).peak_winding_temperature == pytest.approx(25.0)
    for mode in (res["supply"].with_transfer, res["supply"].without_transfer):
        assert mode.battery_energy == 0.0
        assert mode.battery_rms_current == 0.0
    assert res["supply"].with_transfer.capacitor_max_voltage == pytest.approx(2.65)


def test_optional_friction_and_inertia_terms():
    tr = stride(ankle=joint_trace(grid(), 1.06, amplitude=0.25, torque=25.0, phase=2.0))
    d = design()
    d = d.replace_joint(d.ankle.replace(motor="FH3274_BP4"))
    base = run_electrical(tr, d, stages=("energy",))
    fric = run_electrical(
        tr,
        d,
        stages=("energy",),
        options={"drivetrain": DrivetrainOptions(viscous_friction=True, gearhead_inertia=True)},
    )
    a0, a1 = base["drivetrain"].ankle, fric["drivetrain"].ankle
    assert a1.viscous_friction_applied and a1.gearhead_inertia_applied and not a0.viscous_friction_applied
    b = get_motor("FH3274_BP4").viscous_friction_Nm_s_per_rad
    np.testing.assert_allclose(a1.friction_torque, b * tr.ankle.motor_speed)
    assert fric["energy"].ankle.electrical_energy > base["energy"].ankle.electrical_energy
    # the EC30 (knee) gives no viscous friction figure: the option is a no-op there
    assert not fric["drivetrain"].knee.viscous_friction_applied


def test_metrics():
    res = run()
    e = res["energy"]
    assert e.total_electrical_energy == pytest.approx(e.knee.electrical_energy + e.ankle.electrical_energy)
    tr = stride()
    w_min = sum(
        stride_integral(tr.joint(j).gait_torque * tr.joint(j).velocity, DT) for j in ("knee", "ankle")
    )
    assert e.theoretical_minimum == pytest.approx(w_min)
    # closed form: W = T·a·w·(P/2)·sin(phase) per joint
    w = 2 * math.pi / 1.06
    assert w_min == pytest.approx(
        20 * 0.5 * w * 0.53 * math.sin(-0.75 * math.pi) + 25 * 0.25 * w * 0.53 * math.sin(0.6 * math.pi),
        rel=1e-6,
    )
    assert e.global_efficiency == pytest.approx(w_min / e.total_electrical_energy)
    assert e.ankle.peak_motor_speed == pytest.approx(np.max(np.abs(tr.ankle.motor_speed)))
    assert e.knee.regenerated_energy > 0


@pytest.mark.parametrize(
    ("factory", "field"),
    [
        (lambda: DrivetrainOptions(screw_efficiency=1.2), "DrivetrainOptions.screw_efficiency"),
        (lambda: DrivetrainOptions(gearhead_efficiency=0.0), "DrivetrainOptions.gearhead_efficiency"),
        (lambda: DrivetrainOptions(gearhead_ratio_basis="joint"), "DrivetrainOptions.gearhead_ratio_basis"),
        (lambda: MotorModelOptions(inductance="yes"), "MotorModelOptions.inductance"),
    ],
)
def test_bad_options_name_the_field(factory, field):
    with pytest.raises(DesignError, match=field):
        factory()


# ------------------------------------------------------------------------------------------ MuJoCo dcmotor


def _dcmotor_model(motor, timestep, extra=""):
    xml = f"""
<mujoco><option timestep="{timestep}"/>
  <worldbody><body><joint name="shaft" type="hinge"/><geom type="sphere" size="0.01" mass="0.1"/></body>
  </worldbody>
  <actuator>
    <dcmotor name="m" joint="shaft" resistance="{motor.resistance_ohm}"
             motorconst="{motor.torque_constant_Nm_per_A} {motor.torque_constant_Nm_per_A}" {extra}/>
  </actuator>
</mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    return model, mujoco.MjData(model)


def test_voltage_law_matches_mujoco_dcmotor():
    """Our u(tau, omega) fed to MuJoCo's dcmotor at the same shaft speed gives back our torque.

    Without inductance both evaluate the same algebraic law (eq. 12/13), so the tolerance is round-off (1e-9).
    """
    motor = get_motor("EC30_4p")
    res = run(motor=MotorModelOptions(efficiency_factor=False))
    tau, m = res["drivetrain"].ankle.motor_torque, res["motor"].ankle
    omega = stride().ankle.motor_speed
    model, data = _dcmotor_model(motor, 1e-3)
    force = np.empty_like(tau)
    for k in range(tau.size):
        data.qvel[0], data.ctrl[0] = omega[k], m.voltage[k]
        mujoco.mj_forward(model, data)
        force[k] = data.actuator_force[0]
    np.testing.assert_allclose(force, tau, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(force / motor.torque_constant_Nm_per_A, m.current, rtol=1e-9, atol=1e-9)


def test_inductive_voltage_matches_mujoco_dcmotor_current_dynamics():
    """With L·di/dt in u, MuJoCo's dcmotor (current as an activation state) tracks our current.

    MuJoCo holds the voltage over each step, so its current lags ours by about half a step: the tolerance is
    h·max|di/dt| (h = 10 µs, 1/16 of L/R). Leaving the L·di/dt term out lags by L/R instead, 30x more.
    """
    motor = get_motor("EC30_4p")
    h, period = 1e-5, 0.1
    t = np.arange(int(round(period / h))) * h
    w = 2 * math.pi / period
    i_ref = 5.0 * np.sin(w * t)
    omega = 500.0 * np.cos(w * t)
    torque = motor.torque_constant_Nm_per_A * i_ref
    with_l = motor_electrical(motor, torque, omega, h, MotorModelOptions(inductance=True))
    without_l = motor_electrical(motor, torque, omega, h, MotorModelOptions())
    bound = h * 5.0 * w
    errors = []
    for u in (with_l.voltage, without_l.voltage):
        model, data = _dcmotor_model(motor, h, f'inductance="{motor.inductance_H} 0"')
        assert model.na == 1
        data.act[0] = i_ref[0]
        current = np.empty_like(t)
        for k in range(t.size):
            data.qvel[0], data.ctrl[0] = omega[k], u[k]
            mujoco.mj_step(model, data)
            current[k] = data.act[0]
        errors.append(np.max(np.abs(current - np.roll(i_ref, -1))))
    assert errors[0] < bound
    assert errors[1] > 10 * bound


@pytest.mark.parametrize("width", [1, 2, 7, 10])
def test_periodic_running_mean_is_a_circular_window_average(width):
    from mjleg.sim.signals import periodic_running_mean

    rng = np.random.default_rng(width)
    y = rng.normal(size=(50, 3))
    got = periodic_running_mean(y, width)
    # Centred on each sample: odd widths average `width` samples; even ones `width + 1` with half-weight ends.
    half = width // 2
    weights = {i: 1.0 for i in range(-half, half + 1)}
    if width % 2 == 0:
        weights[-half] = weights[half] = 0.5
    brute = np.array([[sum(w * y[(k + i) % 50, c] for i, w in weights.items()) / width for c in range(3)]
                      for k in range(50)])
    np.testing.assert_allclose(got, brute, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got.mean(axis=0), y.mean(axis=0), atol=1e-12)  # the stride mean is kept
    np.testing.assert_allclose(periodic_running_mean(y[:, 0], width), got[:, 0], atol=0)


def test_periodic_edges_wrap_around_the_stride():
    """A signal on at the last and first samples starts at its rising edge inside the stride, not at 0."""
    from mjleg.sim.signals import periodic_edges

    on = np.array([1, 1, 0, 0, 1, 1, 1, 0, 1], bool)
    rising, falling = periodic_edges(on)
    assert rising.tolist() == [4, 8] and falling.tolist() == [2, 7]
    assert [e.size for e in periodic_edges(np.ones(5, bool))] == [0, 0]
