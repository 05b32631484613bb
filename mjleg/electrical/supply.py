"""Power-supply stage (paper eqs. 20–28): LiPo battery behind a diode, ultracapacitor behind a boost
converter.

With electrical energy transfer (the paper's system)::

    u_bus = G_cap·u_cap                                       # eq. 20
    i_bus = sum_j p_e,j / u_bus                               # eqs. 21–23 (see below)
    i_d   = (u_batt - u_bus - u_ft)/R_s if > 0 else 0          # eqs. 24–25, battery current through the diode
    i_bc  = i_bus - i_d                                        # eq. 26, converter current to the bus
    i_cap = G_cap·i_bc/eta_b if i_bc > 0 else G_cap·i_bc·eta_b # eq. 27
    du_cap/dt = -i_cap / C                                     # eq. 28

Eq. 21–22 give gamma_j = u_mot,j/u_bus and i_bj = gamma_j·i_j. The bus current is formed from the motors'
electrical power p_e (which carries the eta_me factor when that
option is on) so that the bus power equals sum_j p_e,j and the energy bookkeeping closes; with the factor off
it is exactly eq. 22. Regenerated power (p_e < 0) flows back onto the bus, charges the capacitor and feeds
the other joint.

Without energy transfer: each motor driver dumps its own regenerated power in a brake resistor
(p_bus = sum_j max(p_e,j, 0)), and there is no capacitor: the battery feeds the bus through the diode and the
wiring resistance, ``u_bus·i_d = p_bus`` with ``u_bus = u_batt - u_ft - R_s·i_d``.

The capacitor ODE (:mod:`mjleg.electrical.capacitor_ode`) is integrated on the trace's own grid, the bus power
linear between samples: one RK4 step per sample (more if ``rtol`` asks for them), split exactly where the
diode or the converter switches, so no step straddles a kink; stride after stride until the capacitor voltage
drifts less than a tolerance over a stride. Loss and energy integrals are extra ODE states, so the
bookkeeping closes to the integration error (~1e-11 relative on the default design).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import warnings

import numpy as np

from mjleg.electrical.capacitor_ode import DEPLETED_V, CapacitorBus, integrate_stride, substeps_for
from mjleg.electrical.pipeline import PipelineContext, ResultBase, StageBase
from mjleg.errors import DesignError
from mjleg.options import set_range
from mjleg.sim.signals import rms, stride_integral

__all__ = [
    "SupplyOptions",
    "SupplyMode",
    "SupplyResult",
    "SupplyStage",
    "CapacitorOvervoltageWarning",
    "SupplyNotSteadyWarning",
    "SupplyOverloadWarning",
    "DriverSaturationWarning",
    "CapacitorDepletedWarning",
    "simulate_with_transfer",
    "simulate_without_transfer",
    "DEPLETED_V",
]

log = logging.getLogger(__name__)


class CapacitorOvervoltageWarning(RuntimeWarning):
    """The ultracapacitor voltage exceeded its rated voltage."""


class SupplyNotSteadyWarning(RuntimeWarning):
    """The capacitor voltage did not reach a periodic steady state."""


class DriverSaturationWarning(RuntimeWarning):
    """A motor needs more voltage than the bus gives (driver gain gamma_j > 1)."""


class SupplyOverloadWarning(RuntimeWarning):
    """The bus demands more power than the battery can deliver through the diode and wiring."""


class CapacitorDepletedWarning(RuntimeWarning):
    """The ultracapacitor ran empty: the bus demands more than battery and capacitor can give."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class SupplyOptions:
    """Parameters of the power supply (see ``docs/electrical.md`` for each default's source).

    Attributes:
        battery_voltage_V: u_batt [V]; 24 V LiPo (paper V.C).
        diode_threshold_V: u_ft, diode forward threshold [V]; 0.5 V (SDB2045P Schottky, V_F at 10 A).
        supply_resistance_ohm: R_s, battery internal + wiring + diode slope resistance [Ω]; 0.1 Ω (estimate).
        capacitance_F: C [F]; 300 F (paper).
        capacitor_initial_V: u_cap at the first stride [V]; 2.65 V (paper).
        capacitor_rated_V: rated cell voltage [V]; 2.7 V (Maxwell BCAP0310); exceeding it warns.
        boost_gain: G_cap [-]; ``None`` (default) gives (u_batt − u_ft)/u_cap0 = 8.87, which puts the initial
            state at the diode threshold, the rest equilibrium of the supply.
        boost_efficiency: eta_b [-]; 0.95 (paper).
        max_strides: most strides integrated while seeking the periodic steady state.
        drift_tolerance_V: steady state when u_cap changes less than this over one stride [V].
        rtol: relative tolerance of the ODE solution: the RK4 steps per trace sample are doubled (from one,
            at most 64) until halving them changes a stride's final capacitor voltage and energies by less
            than this.
    """

    battery_voltage_V: float = 24.0
    diode_threshold_V: float = 0.5
    supply_resistance_ohm: float = 0.1
    capacitance_F: float = 300.0
    capacitor_initial_V: float = 2.65
    capacitor_rated_V: float = 2.7
    boost_gain: float | None = None
    boost_efficiency: float = 0.95
    max_strides: int = 400
    drift_tolerance_V: float = 1e-6
    rtol: float = 1e-9

    def __post_init__(self) -> None:
        set_range(self, "battery_voltage_V", low=0.0, high=1000.0, low_inclusive=False)
        set_range(self, "diode_threshold_V", low=0.0, high=5.0)
        set_range(self, "supply_resistance_ohm", low=0.0, high=100.0, low_inclusive=False)
        set_range(self, "capacitance_F", low=0.0, high=1e5, low_inclusive=False)
        set_range(self, "capacitor_initial_V", low=0.0, high=1000.0, low_inclusive=False)
        set_range(self, "capacitor_rated_V", low=0.0, high=1000.0, low_inclusive=False)
        if self.boost_gain is not None:
            set_range(self, "boost_gain", low=0.0, high=1000.0, low_inclusive=False)
        set_range(self, "boost_efficiency", low=0.0, high=1.0, low_inclusive=False)
        set_range(self, "max_strides", low=1, high=100000)
        object.__setattr__(self, "max_strides", int(self.max_strides))
        set_range(self, "drift_tolerance_V", low=0.0, low_inclusive=False)
        set_range(self, "rtol", low=1e-13, high=1e-3)
        if self.diode_threshold_V >= self.battery_voltage_V:
            raise DesignError(
                f"SupplyOptions.diode_threshold_V = {self.diode_threshold_V:g} must be below "
                f"battery_voltage_V = {self.battery_voltage_V:g}"
            )

    @property
    def gain(self) -> float:
        """G_cap in use [-]."""
        if self.boost_gain is not None:
            return self.boost_gain
        return (self.battery_voltage_V - self.diode_threshold_V) / self.capacitor_initial_V


@dataclasses.dataclass(frozen=True, kw_only=True)
class SupplyMode(ResultBase):
    """Supply figures of one mode over the steady-state stride (energies per stride, J).

    Attributes:
        transfer: whether regenerated energy is kept (capacitor present) or dumped.
        capacitor_voltage: u_cap [V] (NaN without transfer: no capacitor).
        bus_voltage: u_bus [V].
        battery_current: i_d [A].
        bus_current: i_bus [A].
        capacitor_current: i_cap [A] (NaN without transfer).
        battery_energy: ∫u_batt·i_d [J].
        bus_energy: ∫p_bus, the electrical energy the motors draw from the bus [J].
        dumped_energy: regenerated energy burnt in brake resistors [J] (0 with transfer).
        diode_loss, wiring_loss, converter_loss: [J].
        capacitor_energy_change: ½C(u_end² − u_start²) over the stride [J].
        bookkeeping_error: relative error of battery = bus + losses + Δ(capacitor energy) [-].
        battery_rms_current, battery_peak_current: [A].
        capacitor_min_voltage, capacitor_max_voltage: over the steady stride [V] (NaN without transfer).
        capacitor_peak_voltage_seen: highest u_cap over every simulated stride [V].
        peak_driver_gain_knee, peak_driver_gain_ankle: max gamma_j = |u_mot,j|/u_bus [-] (``None``: the
            stride has no such joint; > 1: the driver
            cannot produce the motor voltage from the bus).
        strides: strides integrated to reach the steady state (1 without transfer).
        drift: |u_cap(end) − u_cap(start)| of the last stride [V].
        converged: the drift is below the tolerance.
        depleted: the capacitor ran empty (with transfer only): the bus demands more than the battery and the
            capacitor can give, so there is no steady state; every array and energy of this mode is then NaN
            (``None`` in JSON): not computed, not zero (``dumped_energy`` stays 0: no brake resistor).
        depleted_stride: the stride (1-based) in which it ran empty (``None``: not depleted).
        depleted_time: time into that stride at which it ran empty [s] (``None``: not depleted).
        depleted_fraction: the same as a fraction of the stride period [-] (``None``: not depleted).
        depleted_bus_power: bus power demanded at that instant [W] (``None``: not depleted).
    """

    transfer: bool
    capacitor_voltage: np.ndarray
    bus_voltage: np.ndarray
    battery_current: np.ndarray
    bus_current: np.ndarray
    capacitor_current: np.ndarray
    battery_energy: float
    bus_energy: float
    dumped_energy: float
    diode_loss: float
    wiring_loss: float
    converter_loss: float
    capacitor_energy_change: float
    bookkeeping_error: float
    battery_rms_current: float
    battery_peak_current: float
    capacitor_min_voltage: float
    capacitor_max_voltage: float
    capacitor_peak_voltage_seen: float
    peak_driver_gain_knee: float | None
    peak_driver_gain_ankle: float | None
    strides: int
    drift: float
    converged: bool
    depleted: bool = False
    depleted_stride: int | None = None
    depleted_time: float | None = None
    depleted_fraction: float | None = None
    depleted_bus_power: float | None = None


@dataclasses.dataclass(frozen=True, kw_only=True)
class SupplyResult(ResultBase):
    with_transfer: SupplyMode
    without_transfer: SupplyMode
    options: SupplyOptions
    boost_gain: float
    joints: tuple[str, ...] = ("knee", "ankle")
    transfer_note: str = ""


def _relative_error(lhs: float, rhs: float) -> float:
    scale = max(abs(lhs), abs(rhs))
    return 0.0 if scale == 0.0 else abs(lhs - rhs) / scale


def _bus(power: np.ndarray, dt: float, o: SupplyOptions) -> CapacitorBus:
    """The capacitor ODE's parameters for the stride's bus power (closed periodically)."""
    return CapacitorBus(power=tuple(float(v) for v in power) + (float(power[0]),), dt=dt, gain=o.gain,
                        battery_V=o.battery_voltage_V, diode_V=o.diode_threshold_V,
                        resistance=o.supply_resistance_ohm, efficiency=o.boost_efficiency,
                        capacitance=o.capacitance_F)


def _driver_gains(voltages: dict[str, np.ndarray], u_bus: np.ndarray, mode: str) -> dict[str, float]:
    """Peak driver gain gamma_j = |u_mot,j| / u_bus (eq. 21) of each joint; warns when above 1."""
    gains = {j: float(np.max(np.abs(voltages[j]) / u_bus)) for j in voltages}
    over = {j: g for j, g in gains.items() if g > 1.0}
    if over:
        warnings.warn(
            f"supply {mode}: motor voltage exceeds the bus voltage (peak driver gain "
            + ", ".join(f"{j} {g:.2f}" for j, g in over.items())
            + "): a real driver would saturate and the joint would not get the commanded torque. The "
            "printed energies, currents and power are computed as if the driver delivered that voltage (no "
            "saturation is modelled), so they are not achievable as printed; lower the motor speed (a "
            "smaller reduction N_red), raise the bus voltage or choose a motor with a larger speed constant "
            "(see the feasibility verdict's 'voltage' line)",
            DriverSaturationWarning,
            stacklevel=4,
        )
    return gains


def simulate_with_transfer(
    power: np.ndarray, voltages: dict[str, np.ndarray], dt: float, options: SupplyOptions
) -> SupplyMode:
    """Integrate the capacitor supply over strides of the periodic bus power ``power`` [W] to steady state.

    Args:
        power: bus power sum_j p_e,j at each sample of the stride [W] (negative = regeneration).
        voltages: motor voltage of each joint [V] (for the driver gains gamma_j).
        dt: sample spacing [s].
        options: supply parameters.

    A capacitor that runs empty (the bus demands more than battery and capacitor can give) is not an error:
    the mode comes back with ``depleted=True``, where and when it happened, and NaN figures (see
    :func:`_depleted_mode`), and a :class:`CapacitorDepletedWarning` is emitted; the validity flag
    ``capacitor_depleted`` (:mod:`mjleg.electrical.validity`) carries it to the table and JSON.
    """
    bad = np.flatnonzero(~np.isfinite(power))
    if bad.size:
        raise ValueError(f"supply with transfer: the bus power is not finite at {bad.size} sample(s) (first: "
                         f"sample {bad[0]}, t = {bad[0] * dt:.4f} s); the stride's electrical power must be "
                         "finite")
    bus = _bus(power, dt, options)
    u0 = options.capacitor_initial_V
    substeps, sol = substeps_for(bus, u0, options.rtol)
    peak_seen = u0
    strides = 1
    while True:
        if sol.depleted_at is not None:
            return _depleted_mode(bus, voltages, stride=strides, time=sol.depleted_at, peak_seen=peak_seen)
        u_end = float(sol.u_cap[-1])
        peak_seen = max(peak_seen, float(np.max(sol.u_cap)))
        drift = abs(u_end - u0)
        no_battery = sol.totals[0] == 0.0
        if drift < options.drift_tolerance_V or strides >= options.max_strides or (no_battery and u_end > u0):
            break
        u0 = u_end
        strides += 1
        sol = integrate_stride(bus, u0, substeps=substeps)
    converged = drift < options.drift_tolerance_V
    if peak_seen > options.capacitor_rated_V:
        warnings.warn(
            f"supply: capacitor voltage reached {peak_seen:.4f} V, above its rated "
            f"{options.capacitor_rated_V:g} V",
            CapacitorOvervoltageWarning,
            stacklevel=3,
        )
    if not converged:
        why = (
            "the stride regenerates more than it consumes, so the capacitor keeps charging"
            if no_battery and u_end > u0
            else f"max_strides = {options.max_strides} reached"
        )
        warnings.warn(
            f"supply: no periodic steady state after {strides} strides (drift {drift:.3g} V): {why}",
            SupplyNotSteadyWarning,
            stacklevel=3,
        )
    u_cap = sol.u_cap[:-1]
    samples = [bus.currents(float(u), float(p)) for u, p in zip(u_cap, power, strict=True)]
    u_bus, i_bus, i_d, i_bc = (np.array(v) for v in zip(*samples, strict=True))
    g, eta = bus.gain, bus.efficiency
    i_cap = np.where(i_bc > 0.0, g * i_bc / eta, g * i_bc * eta)
    e_batt, e_diode, e_wire, e_conv, q2, e_bus = (float(v) for v in sol.totals)
    de_cap = 0.5 * options.capacitance_F * (sol.u_cap[-1] ** 2 - sol.u_cap[0] ** 2)
    gains = _driver_gains(voltages, u_bus, "with transfer")
    return SupplyMode(
        transfer=True,
        capacitor_voltage=u_cap.copy(),
        bus_voltage=u_bus,
        battery_current=i_d,
        bus_current=i_bus,
        capacitor_current=i_cap,
        battery_energy=e_batt,
        bus_energy=e_bus,
        dumped_energy=0.0,
        diode_loss=e_diode,
        wiring_loss=e_wire,
        converter_loss=e_conv,
        capacitor_energy_change=float(de_cap),
        bookkeeping_error=_relative_error(e_batt, e_bus + e_diode + e_wire + e_conv + de_cap),
        battery_rms_current=math.sqrt(max(q2, 0.0) / bus.period),
        battery_peak_current=float(np.max(i_d)),
        capacitor_min_voltage=float(np.min(u_cap)),
        capacitor_max_voltage=float(np.max(u_cap)),
        capacitor_peak_voltage_seen=peak_seen,
        peak_driver_gain_knee=gains.get("knee"),
        peak_driver_gain_ankle=gains.get("ankle"),
        strides=strides,
        drift=drift,
        converged=converged,
    )


def _depleted_mode(bus: CapacitorBus, voltages: dict[str, np.ndarray], *, stride: int, time: float,
                   peak_seen: float) -> SupplyMode:
    """The with-transfer mode of a capacitor that ran empty at ``time`` [s] into stride ``stride``: no
    steady state exists, so every array and energy is NaN (not computed), never a number to read; only
    ``dumped_energy`` stays 0, as in every with-transfer mode (the regenerated energy goes to the capacitor,
    there is no brake resistor to burn it in)."""
    p_dep = bus.power_at(time)
    warnings.warn(
        f"supply with transfer: the ultracapacitor ran empty in stride {stride} at t = {time:.4f} s of the "
        f"stride (bus power {p_dep:.0f} W): the bus demands more than the battery and the capacitor can "
        "give; the with-transfer figures are not computed (check battery_voltage_V, supply_resistance_ohm, "
        "boost_gain or the design's power demand)",
        CapacitorDepletedWarning,
        stacklevel=4,
    )
    nan = np.full(bus.n, np.nan)
    return SupplyMode(
        transfer=True, capacitor_voltage=nan, bus_voltage=nan.copy(), battery_current=nan.copy(),
        bus_current=nan.copy(), capacitor_current=nan.copy(), battery_energy=math.nan, bus_energy=math.nan,
        dumped_energy=0.0, diode_loss=math.nan, wiring_loss=math.nan, converter_loss=math.nan,
        capacitor_energy_change=math.nan, bookkeeping_error=math.nan, battery_rms_current=math.nan,
        battery_peak_current=math.nan, capacitor_min_voltage=math.nan, capacitor_max_voltage=math.nan,
        capacitor_peak_voltage_seen=peak_seen,
        peak_driver_gain_knee=math.nan if "knee" in voltages else None,
        peak_driver_gain_ankle=math.nan if "ankle" in voltages else None,
        strides=stride, drift=math.nan, converged=False,
        depleted=True, depleted_stride=stride, depleted_time=time,
        depleted_fraction=time / bus.period, depleted_bus_power=p_dep,
    )


def simulate_without_transfer(
    powers: dict[str, np.ndarray], voltages: dict[str, np.ndarray], dt: float, options: SupplyOptions
) -> SupplyMode:
    """Battery-only supply with regenerated power dumped per joint (algebraic, no state).

    Args:
        powers: electrical power p_e of each joint [W].
        voltages: motor voltage of each joint [V].
        dt: sample spacing [s].
        options: supply parameters (the capacitor and converter ones are unused).
    """
    p_bus = sum(np.maximum(powers[j], 0.0) for j in powers)
    dumped = sum(stride_integral(np.maximum(-powers[j], 0.0), dt) for j in powers)
    v, rs = options.battery_voltage_V - options.diode_threshold_V, options.supply_resistance_ohm
    disc = v * v - 4.0 * rs * p_bus
    if np.any(disc < 0.0):
        warnings.warn(
            f"supply without transfer: bus power peaks at {np.max(p_bus):.0f} W, above the "
            f"{v * v / (4 * rs):.0f} W the battery can deliver through R_s; clipped",
            SupplyOverloadWarning,
            stacklevel=3,
        )
    i_d = (v - np.sqrt(np.maximum(disc, 0.0))) / (2.0 * rs)
    u_bus = v - rs * i_d
    nan = np.full_like(i_d, np.nan)
    e_batt = stride_integral(options.battery_voltage_V * i_d, dt)
    e_bus = stride_integral(u_bus * i_d, dt)
    e_diode = stride_integral(options.diode_threshold_V * i_d, dt)
    e_wire = stride_integral(rs * i_d * i_d, dt)
    gains = _driver_gains(voltages, u_bus, "without transfer")
    return SupplyMode(
        transfer=False,
        capacitor_voltage=nan,
        bus_voltage=u_bus,
        battery_current=i_d,
        bus_current=i_d,
        capacitor_current=nan,
        battery_energy=e_batt,
        bus_energy=e_bus,
        dumped_energy=dumped,
        diode_loss=e_diode,
        wiring_loss=e_wire,
        converter_loss=0.0,
        capacitor_energy_change=0.0,
        bookkeeping_error=_relative_error(e_batt, e_bus + e_diode + e_wire),
        battery_rms_current=rms(i_d),
        battery_peak_current=float(np.max(i_d)),
        capacitor_min_voltage=math.nan,
        capacitor_max_voltage=math.nan,
        capacitor_peak_voltage_seen=math.nan,
        peak_driver_gain_knee=gains.get("knee"),
        peak_driver_gain_ankle=gains.get("ankle"),
        strides=1,
        drift=0.0,
        converged=True,
    )


class SupplyStage(StageBase):
    """Built-in stage ``supply``: battery, diode, boost converter and ultracapacitor, with and without
    energy transfer."""

    name = "supply"
    requires = ("motor",)
    provides = (
        "capacitor_voltage",
        "bus_voltage",
        "battery_current",
        "bus_current",
        "capacitor_current",
        "battery_energy",
        "battery_rms_current",
    )
    options_type = SupplyOptions

    def run(self, context: PipelineContext) -> SupplyResult:
        options, dt = self.prepare(context)
        motor = context.result("motor")
        joints = context.joints
        powers = {j: motor.joint(j).electrical_power for j in joints}
        voltages = {j: motor.joint(j).voltage for j in joints}
        with_t = simulate_with_transfer(sum(powers.values()), voltages, dt, options)
        without_t = simulate_without_transfer(powers, voltages, dt, options)
        log.info("supply: steady state after %d strides (drift %.2g V)", with_t.strides, with_t.drift)
        return SupplyResult(
            with_transfer=with_t, without_transfer=without_t, options=options, boost_gain=options.gain,
            joints=joints,
            transfer_note="" if len(joints) == 2 else (
                f"{joints[0]} only: 'with transfer' stores the {joints[0]}'s own regenerated energy in the "
                "capacitor for its later demand; energy transfer between the knee and the ankle needs both "
                "joints and is not modelled"),
        )
