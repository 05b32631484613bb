"""Thermal stage: analytic responses, periodic steady state, runaway, and MuJoCo's dcmotor thermal model."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mjleg.electrical.thermal import (
    ThermalNetwork,
    ThermalOptions,
    ThermalRunawayWarning,
    batched_expm,
    periodic_steady_state,
    thermal_joint,
)
from mjleg.errors import DesignError
from mjleg.motors import get_motor

EC30 = get_motor("EC30_4p")


def test_two_node_constant_current_matches_the_analytic_step_response():
    """alpha = 0, constant P: T = T_inf + sum_k c_k v_k exp(lambda_k t), eigenvalues in closed form."""
    opts = ThermalOptions(temperature_dependent_resistance=False)
    net = ThermalNetwork.from_motor(EC30, opts)
    i = 8.0
    p = i * i * EC30.resistance_ohm
    r1, r2 = EC30.thermal_resistance_winding_housing_K_per_W, EC30.thermal_resistance_housing_ambient_K_per_W
    c1, c2 = EC30.thermal_capacitance_winding_J_per_K, EC30.thermal_capacitance_housing_J_per_K
    # closed form: characteristic polynomial s² + b s + c = 0
    a11, a12, a21, a22 = -1 / (r1 * c1), 1 / (r1 * c1), 1 / (r1 * c2), -(1 / r1 + 1 / r2) / c2
    b, c = -(a11 + a22), a11 * a22 - a12 * a21
    lam = np.array([(-b + math.sqrt(b * b - 4 * c)) / 2, (-b - math.sqrt(b * b - 4 * c)) / 2])
    t_inf = np.array([25 + p * (r1 + r2), 25 + p * r2])
    vecs = np.array([[a12, lam[0] - a11], [a12, lam[1] - a11]]).T  # eigenvectors as columns
    coef = np.linalg.solve(vecs, np.array([25.0, 25.0]) - t_inf)
    dt, n = 2.0, 8000
    times = np.arange(n + 1) * dt
    analytic = t_inf[None] + (vecs[None] * (coef * np.exp(np.outer(times, lam)))[:, None, :]).sum(-1)
    sim = net.simulate(np.full(n, i * i), dt, np.array([25.0, 25.0]))
    rise = analytic - 25.0
    np.testing.assert_allclose(sim - 25.0, rise, rtol=0.01, atol=0.01 * rise.max())
    assert sim[-1, 0] == pytest.approx(t_inf[0], rel=0.01)


def test_one_node_with_temperature_coefficient_matches_first_order_response():
    opts = ThermalOptions(model="one_node")
    net = ThermalNetwork.from_motor(EC30, opts)
    i, a = 6.0, opts.alpha_per_K
    r = EC30.thermal_resistance_winding_housing_K_per_W + EC30.thermal_resistance_housing_ambient_K_per_W
    c = EC30.thermal_capacitance_winding_J_per_K + EC30.thermal_capacitance_housing_J_per_K
    # C dT/dt = i² R0 (1 + a (T - 25)) - (T - 25)/R  ->  dT/dt = -k (T - 25) + s
    k = (1 / r - i * i * EC30.resistance_ohm * a) / c
    s = i * i * EC30.resistance_ohm / c
    times = np.arange(6001) * 1.0
    analytic = 25 + s / k * (1 - np.exp(-k * times))
    sim = net.simulate(np.full(6000, i * i), 1.0, np.array([25.0]))[:, 0]
    np.testing.assert_allclose(sim - 25, analytic - 25, rtol=0.01, atol=1e-9)


def test_periodic_orbit_equals_brute_force_with_a_fast_housing():
    """With both time constants shrunk (winding 0.2 s, housing 3 s: slowest mode ~10 s), 100 strides of
    solve_ivp reach the periodic state; the monodromy solution must agree (continuous vs held current:
    0.05 K)."""
    motor = dataclasses.replace(EC30, thermal_time_constant_motor_s=3.0, thermal_time_constant_winding_s=0.2)
    opts = ThermalOptions()
    net = ThermalNetwork.from_motor(motor, opts)
    period, n = 1.06, 212
    dt = period / n
    t = np.arange(n) * dt
    cur = lambda tt: 9.0 * np.sin(2 * np.pi * tt / period) + 2.0  # noqa: E731
    orbit = periodic_steady_state(net, cur(t) ** 2, dt, start=np.array([25.0, 25.0]), tolerance=0.05)
    assert orbit.residual < 1e-9
    sol = solve_ivp(
        lambda tt, x: (net.a0 + cur(tt) ** 2 * net.a1) @ x + net.b0 + cur(tt) ** 2 * net.b1,
        (0, 100 * period),
        [25.0, 25.0],
        t_eval=99 * period + t,
        max_step=dt,
        rtol=1e-9,
        atol=1e-9,
    )
    np.testing.assert_allclose(sol.y.T, orbit.states, atol=0.05)
    assert 0 < orbit.strides_to_settle < 100


def test_thermal_stage_periodic_state_of_the_real_motor():
    period, n = 1.06, 1060
    t = np.arange(n) * (period / n)
    current = 6.0 * np.sin(2 * np.pi * t / period)
    res = thermal_joint(EC30, current, period / n, ThermalOptions())
    # housing mean ~ ambient + mean copper loss x R_ha (the housing barely moves within a stride)
    p_mean = float(np.mean(res.copper_loss))
    assert np.mean(res.housing_temperature) == pytest.approx(
        25 + p_mean * EC30.thermal_resistance_housing_ambient_K_per_W, rel=0.01
    )
    assert np.ptp(res.housing_temperature) < 0.05
    assert res.peak_winding_temperature > np.max(res.housing_temperature)
    assert res.within_limit and not res.runaway
    assert res.strides_to_settle > 1000  # ~1000 s housing time constant: no brute force
    assert res.periodicity_residual < 1e-8


def test_runaway_is_detected_and_warned():
    # i² R0 alpha (R_wh + R_ha) > 1  ->  no steady state
    i = 1.2 / math.sqrt(EC30.resistance_ohm * 0.00393 * 7.609)
    with pytest.warns(ThermalRunawayWarning, match="runaway"):
        res = thermal_joint(EC30, np.full(100, i), 0.01, ThermalOptions())
    assert res.runaway and not res.within_limit and math.isinf(res.peak_winding_temperature)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"ambient_C": 500.0}, "ambient_C"),
        ({"model": "three_node"}, "model"),
        ({"alpha_per_K": -1.0}, "alpha"),
    ],
)
def test_bad_thermal_options(kwargs, field):
    with pytest.raises(DesignError, match=f"ThermalOptions.{field}"):
        ThermalOptions(**kwargs)


def test_one_node_model_matches_mujoco_dcmotor_thermal_state():
    """MuJoCo's dcmotor thermal model is one node with R(T) = R0(1 + alpha (T - T_ref)). We impose the same
    current profile on it (voltage closed-loop on its own temperature: u = R(T)·i + K·omega) for 60 s and
    compare the temperature rise with our one-node network. MuJoCo integrates the temperature with explicit
    Euler and we hold i² exactly per step; both are O(h/tau) apart, tau = 1290 s: tolerance 1e-4 of the rise.
    """
    opts = ThermalOptions(model="one_node")
    r_th = EC30.thermal_resistance_winding_housing_K_per_W + EC30.thermal_resistance_housing_ambient_K_per_W
    c_th = EC30.thermal_capacitance_winding_J_per_K + EC30.thermal_capacitance_housing_J_per_K
    k, r0 = EC30.torque_constant_Nm_per_A, EC30.resistance_ohm
    xml = f"""
<mujoco><option timestep="0.005"/>
  <worldbody><body><joint name="shaft" type="hinge"/><geom type="sphere" size="0.01" mass="0.1"/></body>
  </worldbody>
  <actuator><dcmotor name="m" joint="shaft" resistance="{r0}" motorconst="{k} {k}"
     thermal="{r_th} {c_th} 0 {opts.alpha_per_K} {EC30.resistance_reference_temperature_C} {opts.ambient_C}"/>
  </actuator>
</mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    h, n = model.opt.timestep, 12000
    t = np.arange(n) * h
    current = 12.0 * np.sin(2 * np.pi * t / 1.06) + 3.0
    omega = 800.0 * np.cos(2 * np.pi * t / 1.06)
    rise, measured = np.empty(n), np.empty(n)
    for step in range(n):
        temp = opts.ambient_C + data.act[0]
        r = r0 * (1 + opts.alpha_per_K * (temp - EC30.resistance_reference_temperature_C))
        data.qvel[0], data.ctrl[0] = omega[step], r * current[step] + k * omega[step]
        mujoco.mj_step(model, data)
        measured[step] = data.actuator_force[0] / k
        rise[step] = data.act[0]
    np.testing.assert_allclose(measured, current, atol=1e-9)
    ours = ThermalNetwork.from_motor(EC30, opts).simulate(current**2, h, np.array([opts.ambient_C]))[1:, 0]
    assert rise[-1] > 2.0
    np.testing.assert_allclose(ours - opts.ambient_C, rise, rtol=1e-4, atol=1e-4 * rise[-1])


@pytest.mark.parametrize("scale", [1e-6, 1e-3, 0.05, 0.5, 5.0])
def test_batched_expm_equals_scipy_expm_below_and_above_the_taylor_range(scale):
    """The truncated Taylor series is exact to rounding at a thermal step's norms; scaled and squared above
    them it agrees with scipy's Padé to the exponential's conditioning (entries up to e^40 at scale 5)."""
    from scipy.linalg import expm

    rng = np.random.default_rng(1)
    mats = rng.normal(size=(64, 3, 3)) * scale
    rtol = 1e-13 if scale < 0.1 else 1e-10
    np.testing.assert_allclose(batched_expm(mats), expm(mats), rtol=rtol, atol=1e-15)


def test_step_maps_of_the_real_motor_at_a_large_current_equal_scipy_expm():
    from scipy.linalg import expm

    net = ThermalNetwork.from_motor(EC30, ThermalOptions())
    q = np.linspace(0.0, 400.0, 50)  # i² up to (20 A)²
    phi, gamma = net.step_maps(q, 1e-3)
    m = net.size
    aug = np.zeros((q.size, m + 1, m + 1))
    aug[:, :m, :m] = (net.a0[None] + q[:, None, None] * net.a1[None]) * 1e-3
    aug[:, :m, m] = (net.b0[None] + q[:, None] * net.b1[None]) * 1e-3
    ref = expm(aug)
    np.testing.assert_allclose(phi, ref[:, :m, :m], rtol=1e-13)
    np.testing.assert_allclose(gamma, ref[:, :m, m], rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("n", [1, 2, 7, 64, 1060])
def test_prefix_products_equal_the_sample_by_sample_recursion(n):
    from mjleg.electrical.thermal import prefix_products

    rng = np.random.default_rng(n)
    maps = np.eye(3)[None] + 0.05 * rng.normal(size=(n, 3, 3))
    expected, acc = np.empty_like(maps), np.eye(3)
    for k in range(n):
        acc = maps[k] @ acc
        expected[k] = acc
    np.testing.assert_allclose(prefix_products(maps), expected, rtol=1e-12, atol=1e-13)


def test_periodic_orbit_is_a_fixed_point_of_the_step_by_step_stride():
    """The orbit from the prefix products, stepped through the stride one map at a time, returns to itself."""
    net = ThermalNetwork.from_motor(EC30, ThermalOptions())
    t = np.arange(1060) * 1e-3
    q = (6.0 + 5.0 * np.sin(2 * np.pi * t / 1.06)) ** 2
    orbit = periodic_steady_state(net, q, 1e-3, start=np.array([25.0, 25.0]), tolerance=None)
    phi, gamma = net.step_maps(q, 1e-3)
    x = orbit.states[0]
    for k in range(q.size):
        np.testing.assert_allclose(x, orbit.states[k], rtol=1e-12)
        x = phi[k] @ x + gamma[k]
    np.testing.assert_allclose(x, orbit.states[0], rtol=1e-12)
    assert orbit.states[:, 0].max() > 26.0
