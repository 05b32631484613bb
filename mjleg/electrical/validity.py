"""Results outside the model's validity: flagged with their cause, never printed as plain answers.

These are not design constraints (a constraint says a valid result is not good enough: RMS torque above the
motor's nominal torque, say); a *validity flag* says the number itself is not a physical operating point of
the model, so it must not be read as an answer:

* ``winding_temperature``: the periodic winding temperature is above the motor's insulation class
  (``max_winding_temperature_C``) or there is no periodic temperature (thermal runaway). The insulation
  fails there, and the constant thermal resistances and the linear copper-resistance law no longer hold.
* ``bus_power`` (without transfer): the bus demands more than the battery can physically deliver through
  R_s and the diode, (u_batt − u_ft)²/(4 R_s); the supply model clipped the current.
* ``bus_voltage`` (with transfer): the bus sagged below half the battery's source voltage, i.e. past the
  battery's maximum-power point: the battery current exceeds (u_batt − u_ft)/(2 R_s).
* ``capacitor_depleted`` (with transfer): the ultracapacitor ran empty (the bus demands more than the battery
  and the capacitor can give): there is no steady state, so the with-transfer energies, currents and autonomy
  are not computed (``None`` in JSON, ``-`` in the table); the flag says in which stride and when.
* ``driver_gain``: a motor needs more voltage than the bus gives (gamma_j > 1, eq. 21): the driver
  saturates, so the modelled current, torque and energy cannot be delivered.
* ``global_efficiency`` / ``gearhead_efficiency``: an efficiency below 0 or above 1 (e.g. a gait whose net
  joint work is negative) is not an efficiency.
* ``engagement_angle``: an LPS/FSS engagement angle outside the gait's range of motion for that joint (the
  stride never reaches it, so the spring never loads or is loaded all stride).
* ``lock_not_periodic``: the overcenter lock ends the measured stride in another state than it started it in,
  so the stride does not repeat and its energies are not those of steady walking.
* ``torque_delivery``: the delivered torque misses the gait's by more than
  :data:`~mjleg.electrical.feasibility.TORQUE_DELIVERY_LIMIT` (5 %) RMS of the peak gait torque, so the joint
  does not get the torque its energies are computed for.

The last two make the feasibility verdict not FEASIBLE (they are the optimiser's too).

The flags read the stages' summaries (so a user stage with the same summary keys is judged the same way);
the supply's bus power is recomputed from the motor stage's electrical power.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from mjleg.electrical.feasibility import TORQUE_DELIVERY_LIMIT, torque_delivery_error
from mjleg.electrical.pipeline import JOINTS, PipelineResult
from mjleg.params import Config, LegDesign
from mjleg.sim.gait import Gait
from mjleg.sim.lock import LockState
from mjleg.sim.trace import StrideTrace

__all__ = ["ValidityFlag", "EngagementRangeWarning", "validity_flags", "engagement_flags", "stride_flags",
           "validity_dict"]


class EngagementRangeWarning(RuntimeWarning):
    """An engagement angle lies outside the gait's range of motion for its joint."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class ValidityFlag:
    """One result outside the model's validity.

    Attributes:
        quantity: what is flagged (``winding_temperature``, ``bus_power``, ``bus_voltage``,
            ``capacitor_depleted``, ``driver_gain``,
            ``global_efficiency``, ``gearhead_efficiency``, ``engagement_angle``).
        where: ``knee``, ``ankle``, ``supply with transfer``, ``supply without transfer`` or ``total``.
        value: the flagged value (SI units, angles in degrees for ``engagement_angle``).
        limit: the bound it crosses (same unit).
        unit: unit of value and limit.
        cause: why the number is not an answer, in one sentence.
    """

    quantity: str
    where: str
    value: float
    limit: float
    unit: str
    cause: str

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["value"] = self.value if math.isfinite(self.value) else ("inf" if self.value > 0 else "-inf")
        return d

    def line(self) -> str:
        if self.unit == "state":  # a lock state code: the cause says it in words
            return f"{self.where} {self.quantity}: {self.cause}"
        value = f"{self.value:.4g}" if math.isfinite(self.value) else "none (runaway)"
        unit = "" if self.unit in ("-", "") else f" {self.unit}"  # a ratio has no unit to print
        return f"{self.where} {self.quantity} = {value}{unit} (limit {self.limit:.4g}{unit}): {self.cause}"


def _thermal_flags(summary: dict[str, Any]) -> list[ValidityFlag]:
    out = []
    for j in JOINTS:
        t = summary.get("thermal", {}).get(j)
        if not t:
            continue
        peak, limit = t.get("peak_winding_temperature"), t.get("max_winding_temperature")
        runaway = bool(t.get("runaway")) or peak is None
        if limit is None or (not runaway and peak <= limit):
            continue
        cause = ("no periodic winding temperature exists (thermal runaway: the copper loss grows faster with "
                 "temperature than the motor sheds heat)" if runaway else
                 "above the winding's insulation class: the insulation fails, and the model's constant "
                 "thermal resistances and linear copper resistance no longer hold, so this is not an "
                 "operating point")
        out.append(ValidityFlag(quantity="winding_temperature", where=j,
                                value=math.inf if runaway else float(peak), limit=float(limit), unit="°C",
                                cause=cause))
    return out


def _supply_flags(result: PipelineResult, summary: dict[str, Any]) -> list[ValidityFlag]:
    supply = summary.get("supply")
    if not supply:
        return []
    o = supply["options"]
    v = o["battery_voltage_V"] - o["diode_threshold_V"]
    rs = o["supply_resistance_ohm"]
    out = []
    if "motor" in result:
        present = [j for j in JOINTS if j in summary.get("motor", {})]  # a one-joint gait has one motor
        p_bus = sum(np.maximum(np.asarray(result["motor"].joint(j).electrical_power), 0.0) for j in present)
        peak, p_max = float(np.max(p_bus)), v * v / (4.0 * rs)
        if peak > p_max:
            out.append(ValidityFlag(
                quantity="bus_power", where="supply without transfer", value=peak, limit=p_max, unit="W",
                cause="more than the battery can deliver through R_s and the diode, (u_batt - u_ft)^2/"
                      "(4 R_s); the model clipped the current, so the supply figures are not what the "
                      "motors asked for"))
    mode = supply.get("with_transfer", {})
    if mode.get("depleted"):
        out.append(_depletion_flag(mode, p_max=v * v / (4.0 * rs)))
    u_bus = mode.get("capacitor_min_voltage")
    if u_bus is not None:
        u_bus_min = u_bus * supply["boost_gain"]
        if u_bus_min < 0.5 * v:
            out.append(ValidityFlag(
                quantity="bus_voltage", where="supply with transfer", value=u_bus_min, limit=0.5 * v,
                unit="V",
                cause="the bus sagged past the battery's maximum-power point (battery current above "
                      "(u_batt - u_ft)/(2 R_s)): the supply cannot give this power in steady operation"))
    modes = (("supply with transfer", "with_transfer"), ("supply without transfer", "without_transfer"))
    for label, key in modes:
        m = supply.get(key, {})
        for j in JOINTS:
            g = m.get(f"peak_driver_gain_{j}")
            if g is not None and g > 1.0:
                out.append(ValidityFlag(
                    quantity="driver_gain", where=f"{j} ({label})", value=float(g), limit=1.0, unit="-",
                    cause="the motor needs more voltage than the bus gives: the driver saturates, so the "
                          "modelled current, torque and energy cannot be delivered"))
    return out


def _depletion_flag(mode: dict[str, Any], *, p_max: float) -> ValidityFlag:
    """The with-transfer capacitor ran empty: value = bus power at that instant [W], limit = the most the
    battery can give through R_s and the diode [W] (the capacitor covered the rest until it was empty)."""
    t, stride, p = mode["depleted_time"], mode["depleted_stride"], mode["depleted_bus_power"]
    share = f" ({100 * mode['depleted_fraction']:.0f} % of the stride)"
    return ValidityFlag(
        quantity="capacitor_depleted", where="supply with transfer", value=float(p), limit=p_max, unit="W",
        cause=f"the ultracapacitor ran empty in stride {stride} at t = {t:.3f} s{share}: the bus demands "
              "more than the battery and the capacitor can give, so there is no steady state and the "
              "with-transfer energies, currents and autonomy are not computed")


def _efficiency_flags(summary: dict[str, Any]) -> list[ValidityFlag]:
    out = []
    energy = summary.get("energy", {})
    eta = energy.get("global_efficiency")
    if eta is not None and not 0.0 <= eta <= 1.0:
        work = energy.get("theoretical_minimum")
        negative_work = work is not None and work < 0
        cause = (f"the gait's net joint work is negative ({work:.3g} J): the stride absorbs energy at the "
                 "joints, so work out over energy in is not an efficiency" if negative_work else
                 "more work out than electrical energy in: the energy bookkeeping does not hold")
        out.append(ValidityFlag(quantity="global_efficiency", where="total", value=float(eta),
                                limit=0.0 if eta < 0 else 1.0, unit="-", cause=cause))
    for j in JOINTS:
        g = summary.get("drivetrain", {}).get(j, {}).get("gearhead_efficiency")
        if g is not None and not 0.0 < g <= 1.0:
            out.append(ValidityFlag(quantity="gearhead_efficiency", where=j, value=float(g),
                                    limit=0.0 if g <= 0 else 1.0, unit="-",
                                    cause="outside (0, 1]: the gearhead efficiency model is extrapolated"))
    return out


def validity_flags(result: PipelineResult) -> tuple[ValidityFlag, ...]:
    """Every electrical result of ``result`` outside the model's validity (see the module docstring)."""
    summary = result.summary()
    return tuple(_thermal_flags(summary) + _supply_flags(result, summary) + _efficiency_flags(summary))


def engagement_flags(design: LegDesign, gait: Gait, *, warn: bool = True) -> tuple[ValidityFlag, ...]:
    """LPS/FSS engagement angles outside the gait's range of motion of their joint.

    Args:
        design: the leg design.
        gait: the stride it is simulated on.
        warn: also emit an :class:`EngagementRangeWarning` naming the range.
    """
    out = []
    for j in JOINTS:
        unit = design.joint(j)
        if unit.config not in (Config.LPS, Config.FSS):
            continue
        if j not in gait.joints:  # a one-joint gait: that joint is not simulated, so nothing is said of it
            continue
        angle = np.asarray(gait.channels[f"{j}_angle"])
        lo, hi = float(np.min(angle)), float(np.max(angle))
        theta = unit.engagement_angle
        if lo <= theta <= hi:
            continue
        if theta > hi:
            effect = "the stride never reaches it, so the parallel spring never loads (an SEA in disguise)"
        elif unit.config is Config.FSS:
            effect = "the spring is loaded over the whole stride"
        else:
            effect = "the spring loads from the lock angle on, with no slack"
        rom = f"[{math.degrees(lo):.1f}°, {math.degrees(hi):.1f}°]"
        cause = f"outside the gait's {j} range of motion {rom}: {effect}"
        flag = ValidityFlag(quantity="engagement_angle", where=j, value=math.degrees(theta),
                            limit=math.degrees(hi if theta > hi else lo), unit="deg", cause=cause)
        out.append(flag)
        if warn:
            warnings.warn(
                f"{j}.engagement_angle = {math.degrees(theta):.1f}° ({unit.config.value}) is {cause}",
                EngagementRangeWarning, stacklevel=2)
    return tuple(out)


def stride_flags(trace: StrideTrace) -> tuple[ValidityFlag, ...]:
    """The simulated joints whose stride cannot be reported: a lock that does not repeat, a torque delivery
    error above :data:`~mjleg.electrical.feasibility.TORQUE_DELIVERY_LIMIT`."""
    out = []
    for j in trace.joints:
        jt = trace.joint(j)
        if not jt.lock_periodic:
            start = LockState(int(jt.lock_state[0])).name.lower()
            end = LockState(int(jt.lock_end_state)).name.lower()
            out.append(ValidityFlag(
                quantity="lock_not_periodic", where=j, value=float(jt.lock_end_state),
                limit=float(jt.lock_state[0]), unit="state",
                cause=f"the lock starts the stride {start} and ends it {end}: the stride does not repeat, so "
                      "its energies are not those of steady walking (try another engagement angle or lock "
                      "settings)"))
        err = torque_delivery_error(trace, j)
        if err > TORQUE_DELIVERY_LIMIT:
            out.append(ValidityFlag(
                quantity="torque_delivery", where=j, value=100.0 * err, limit=100.0 * TORQUE_DELIVERY_LIMIT,
                unit="% of peak",
                cause="the delivered torque misses the gait's, so the joint does not get the torque its "
                      "energies are computed for"))
    return tuple(out)


def validity_dict(flags: Sequence[ValidityFlag]) -> dict[str, Any]:
    """JSON form: ``{"valid": bool, "flags": [{quantity, where, value, limit, unit, cause}, ...]}``."""
    return {"valid": not flags, "flags": [f.to_dict() for f in flags]}
