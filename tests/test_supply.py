"""Power-supply stage (eqs. 20–28): bookkeeping, steady state, regeneration, warnings, parameter refusals."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from synthetic_trace import design, stride

from mjleg.electrical.energy import run_electrical
from mjleg.electrical.supply import (
    CapacitorOvervoltageWarning,
    SupplyNotSteadyWarning,
    SupplyOptions,
    simulate_with_transfer,
    simulate_without_transfer,
)
from mjleg.errors import DesignError

PERIOD, N = 1.06, 1060
DT = PERIOD / N
T = np.arange(N) * DT
V0 = {"knee": np.full(N, 10.0), "ankle": np.full(N, 10.0)}


@pytest.fixture(scope="module")
def result():
    return run_electrical(stride(), design())


def test_battery_energy_closes_with_motor_energy_and_losses(result):
    """Battery in = motor electrical + converter, diode, wiring losses + Δ(capacitor energy), within 0.5 %."""
    e_motor = result["energy"].total_electrical_energy
    m = result["supply"].with_transfer
    assert m.converged and m.strides > 1 and m.drift < 1e-6
    rhs = e_motor + m.converter_loss + m.diode_loss + m.wiring_loss + m.capacitor_energy_change
    assert m.battery_energy == pytest.approx(rhs, rel=5e-3)
    assert m.bus_energy == pytest.approx(e_motor, rel=1e-4)
    assert m.bookkeeping_error < 1e-6
    assert min(m.converter_loss, m.diode_loss, m.wiring_loss) > 0


def test_without_transfer_dumps_the_regenerated_energy(result):
    mot = result["motor"]
    w = result["supply"].without_transfer
    regen = sum(-np.sum(np.minimum(mot.joint(j).electrical_power, 0)) * DT for j in ("knee", "ankle"))
    consumed = sum(np.sum(np.maximum(mot.joint(j).electrical_power, 0)) * DT for j in ("knee", "ankle"))
    assert w.dumped_energy == pytest.approx(regen)
    assert w.battery_energy == pytest.approx(consumed + w.diode_loss + w.wiring_loss, rel=1e-9)
    assert w.battery_energy > result["supply"].with_transfer.battery_energy
    assert math.isnan(w.capacitor_max_voltage) and w.strides == 1


def test_capacitor_buffers_and_battery_rms(result):
    m = result["supply"].with_transfer
    assert m.capacitor_min_voltage < 2.65  # discharges below its rest voltage to help the battery
    assert m.capacitor_max_voltage <= 2.7
    i = m.battery_current
    assert np.all(i >= 0)
    assert m.battery_rms_current == pytest.approx(np.sqrt(np.mean(i**2)), rel=2e-3)
    # diode law at every sample
    u_d = 24.0 - m.bus_voltage
    expected = np.where(u_d > 0.5, (u_d - 0.5) / 0.1, 0.0)
    np.testing.assert_allclose(i, expected, atol=1e-9)
    assert result["supply"].boost_gain == pytest.approx(23.5 / 2.65)


def test_steady_state_is_independent_of_the_initial_charge():
    p = 40.0 + 60.0 * np.sin(2 * np.pi * T / PERIOD)
    a = simulate_with_transfer(p, V0, DT, SupplyOptions())
    b = simulate_with_transfer(p, V0, DT, SupplyOptions(capacitor_initial_V=2.5, boost_gain=23.5 / 2.65))
    assert a.converged and b.converged and b.strides > a.strides
    assert a.battery_energy == pytest.approx(b.battery_energy, rel=1e-4)
    np.testing.assert_allclose(a.capacitor_voltage, b.capacitor_voltage, atol=1e-5)


def test_zero_power_costs_nothing():
    m = simulate_with_transfer(np.zeros(N), V0, DT, SupplyOptions())
    assert m.battery_energy == 0.0 and m.strides == 1 and m.converged
    np.testing.assert_allclose(m.capacitor_voltage, 2.65)


def test_purely_regenerative_profile_charges_the_capacitor_and_never_draws_from_the_battery():
    p = -20.0 * (1 - np.cos(2 * np.pi * T / PERIOD))  # 21 J regenerated per stride
    with pytest.warns(SupplyNotSteadyWarning, match="regenerates more than it consumes"):
        m = simulate_with_transfer(p, V0, DT, SupplyOptions())
    assert m.battery_energy == 0.0
    assert np.all(m.battery_current == 0.0)
    assert m.capacitor_voltage[-1] > m.capacitor_voltage[0] >= 2.65
    # the energy went into the capacitor, minus the converter loss
    assert m.capacitor_energy_change == pytest.approx(-m.bus_energy * 0.95, rel=1e-6)
    w = simulate_without_transfer({"knee": p, "ankle": np.zeros(N)}, V0, DT, SupplyOptions())
    assert w.battery_energy == 0.0 and w.dumped_energy == pytest.approx(-np.sum(p) * DT)


def test_capacitor_overvoltage_warns():
    p = -400.0 * (1 - np.cos(2 * np.pi * T / PERIOD))  # 424 J into a cell holding 40 J between 2.65 and 2.7 V
    with pytest.warns(CapacitorOvervoltageWarning, match="above its rated 2.7 V"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SupplyNotSteadyWarning)
            m = simulate_with_transfer(p, V0, DT, SupplyOptions())
    assert m.capacitor_peak_voltage_seen > 2.7


def test_no_warning_in_normal_operation(result):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        run_electrical(stride(), design(), stages=("supply",))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"capacitance_F": -300.0}, "SupplyOptions.capacitance_F"),
        ({"boost_efficiency": 1.05}, "SupplyOptions.boost_efficiency"),
        ({"supply_resistance_ohm": 0.0}, "SupplyOptions.supply_resistance_ohm"),
        ({"boost_gain": -2.0}, "SupplyOptions.boost_gain"),
        ({"diode_threshold_V": 30.0}, "SupplyOptions.diode_threshold_V"),
        ({"capacitor_initial_V": float("nan")}, "SupplyOptions.capacitor_initial_V"),
    ],
)
def test_bad_supply_parameters_name_the_field(kwargs, field):
    with pytest.raises(DesignError, match=field):
        SupplyOptions(**kwargs)


def test_driver_saturation_warns():
    from mjleg.electrical.supply import DriverSaturationWarning

    with pytest.warns(DriverSaturationWarning, match=r"knee 1\.19"):
        simulate_without_transfer(
            {"knee": np.full(N, 10.0), "ankle": np.zeros(N)},
            {"knee": np.full(N, 28.0), "ankle": np.zeros(N)},
            DT,
            SupplyOptions(),
        )


def test_a_depleted_capacitor_is_a_result_with_where_and_when_not_an_error():
    """Constant 2 kW on the bus, above the (u_b - u_ft)^2/(4 R_s) = 1381 W the battery can give: the capacitor
    runs empty. The capacitor's output power u_bus·i_bc/eta_b lies
    between (P - p_max)/eta_b and P/eta_b, so its stored ½C(u0² - u_empty²) lasts between those closed-form
    times; the mode comes back depleted with every figure NaN (not computed), never a number."""
    from mjleg.electrical.supply import DEPLETED_V, CapacitorDepletedWarning

    o = SupplyOptions()
    p, p_max = 2000.0, (o.battery_voltage_V - o.diode_threshold_V) ** 2 / (4 * o.supply_resistance_ohm)
    with pytest.warns(CapacitorDepletedWarning, match=r"ran empty in stride \d at t = [\d.]+ s .*2000 W"):
        m = simulate_with_transfer(np.full(N, p), V0, DT, o)
    assert m.depleted and not m.converged
    assert 0.0 <= m.depleted_time < PERIOD and m.depleted_fraction == pytest.approx(m.depleted_time / PERIOD)
    assert m.depleted_bus_power == pytest.approx(p)
    elapsed = (m.depleted_stride - 1) * PERIOD + m.depleted_time
    stored = 0.5 * o.capacitance_F * (o.capacitor_initial_V ** 2 - DEPLETED_V ** 2)
    assert stored * o.boost_efficiency / p <= elapsed <= stored * o.boost_efficiency / (p - p_max)
    assert math.isnan(m.battery_energy) and np.isnan(m.capacitor_voltage).all()
    assert m.summary()["battery_energy"] is None and m.summary()["depleted_stride"] == m.depleted_stride
    # a profile the battery covers is not depleted and carries no where/when
    ok = simulate_with_transfer(np.full(N, 0.5 * p_max), V0, DT, o)
    assert not ok.depleted and ok.depleted_stride is None and ok.depleted_time is None
