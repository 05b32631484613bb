"""The capacitor ODE on the trace grid (RK4 split at the diode and converter switches) against an independent
tight-tolerance integration, its step convergence and its tolerance control."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mjleg.electrical.capacitor_ode import DEPLETED_V, CapacitorBus, integrate_stride, substeps_for
from mjleg.electrical.supply import SupplyOptions

N, PERIOD = 200, 0.8
DT = PERIOD / N
T = np.arange(N) * DT


def _bus(power: np.ndarray, **options: float) -> CapacitorBus:
    o = SupplyOptions(**options)
    return CapacitorBus(power=tuple(power) + (float(power[0]),), dt=DT, gain=o.gain,
                        battery_V=o.battery_voltage_V, diode_V=o.diode_threshold_V,
                        resistance=o.supply_resistance_ohm, efficiency=o.boost_efficiency,
                        capacitance=o.capacitance_F)


def _reference(bus: CapacitorBus, u0: float) -> np.ndarray:
    """The same ODE with max() switches, integrated cell by cell by scipy's DOP853 at rtol 1e-13 (each cell
    is smooth in time except at the switches, which the tight tolerance resolves)."""
    y = np.array([u0, 0, 0, 0, 0, 0, 0], dtype=float)

    def rhs(t: float, y: np.ndarray, k: int) -> list[float]:
        p = bus.power[k] + (bus.power[k + 1] - bus.power[k]) * t / bus.dt
        u_bus = bus.gain * y[0]
        i_d = max(bus.battery_V - u_bus - bus.diode_V, 0.0) / bus.resistance
        i_bc = p / u_bus - i_d
        eta = bus.efficiency
        i_cap, conv = ((bus.gain * i_bc / eta, u_bus * i_bc * (1 / eta - 1)) if i_bc > 0
                       else (bus.gain * i_bc * eta, -u_bus * i_bc * (1 - eta)))
        return [-i_cap / bus.capacitance, bus.battery_V * i_d, bus.diode_V * i_d, bus.resistance * i_d ** 2,
                conv, i_d ** 2, p]

    for k in range(bus.n):
        y = solve_ivp(rhs, (0.0, bus.dt), y, method="DOP853", rtol=1e-13, atol=1e-15, args=(k,)).y[:, -1]
    return y


# A stride that switches both ways: the diode conducts under the large demand, regeneration charges the
# capacitor above the diode threshold (diode off) and reverses the converter.
SWITCHING = 150.0 * np.sin(2 * np.pi * T / PERIOD) + 60.0 * np.sin(6 * np.pi * T / PERIOD) + 30.0


def test_one_stride_equals_a_tight_independent_integration_through_every_switch():
    bus = _bus(SWITCHING)
    for u0 in (2.65, 2.64, 2.66):
        ours = integrate_stride(bus, u0)
        ref = _reference(bus, u0)
        assert ours.u_cap[-1] == pytest.approx(ref[0], rel=1e-11)
        substeps, sol = substeps_for(bus, u0, 1e-9)
        for got, want in zip(ours.totals, ref[1:], strict=True):
            assert got == pytest.approx(want, rel=3e-8)  # one RK4 step per cell
        for got, want in zip(sol.totals, ref[1:], strict=True):
            assert got == pytest.approx(want, rel=2e-9)  # the steps the default tolerance chooses


def test_the_profile_crosses_both_switches():
    bus = _bus(SWITCHING)
    sol = integrate_stride(bus, 2.65)
    branches = {bus.branch(float(u), p) for u, p in zip(sol.u_cap[:-1], bus.power[:-1], strict=True)}
    assert {b[0] for b in branches} == {True, False} and {b[1] for b in branches} == {True, False}


def test_halving_the_steps_changes_a_stride_by_rk4s_truncation_error_only():
    bus = _bus(SWITCHING)
    one, two, four = (integrate_stride(bus, 2.65, substeps=s) for s in (1, 2, 4))
    d12 = abs(one.totals[0] - two.totals[0])
    d24 = abs(two.totals[0] - four.totals[0])
    assert d12 < 1e-9 * abs(four.totals[0])
    assert d24 <= d12  # converging (fourth order: ~16x per halving, down to rounding)


def test_the_tolerance_chooses_the_steps():
    bus = _bus(SWITCHING)
    loose, _ = substeps_for(bus, 2.65, 1e-6)
    tight, sol = substeps_for(bus, 2.65, 1e-15)
    assert loose == 1 and tight > loose
    assert sol.depleted_at is None and np.all(np.isfinite(sol.u_cap))


def test_depletion_is_located_inside_the_cell_where_the_capacitor_runs_empty():
    bus = _bus(np.full(N, 40_000.0))
    sol = integrate_stride(bus, 2.65)
    assert sol.depleted_at is not None and 0.0 < sol.depleted_at < PERIOD
    k = int(sol.depleted_at // DT)
    assert np.all(np.isfinite(sol.u_cap[: k + 1])) and np.all(sol.u_cap[: k + 1] > DEPLETED_V)
    assert np.all(np.isnan(sol.u_cap[k + 2:]))
    assert math.isfinite(sum(sol.totals))


def test_the_bus_energy_is_the_exact_integral_of_the_piecewise_linear_power():
    """RK4 integrates the power, linear in each cell (and in each part of a split cell), exactly."""
    bus = _bus(SWITCHING)
    sol = integrate_stride(bus, 2.65)
    assert sol.totals[5] == pytest.approx(float(np.sum(SWITCHING)) * DT, rel=1e-13)


def test_a_non_finite_bus_power_is_refused_naming_the_sample():
    from mjleg.electrical.supply import simulate_with_transfer

    power = np.full(N, 50.0)
    power[37] = np.nan
    with pytest.raises(ValueError, match=r"not finite at 1 sample\(s\) \(first: sample 37"):
        simulate_with_transfer(power, {"knee": np.full(N, 10.0)}, DT, SupplyOptions())
