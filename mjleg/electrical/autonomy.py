"""Autonomy stage ``autonomy``: how far one battery charge takes the user, with and without energy transfer.

Per stride, the battery gives (for each supply mode of the ``supply`` stage)::

    E_stride = E_motors,batt + E_lock / eta_conv + P_standby / eta_conv · T

with ``E_motors,batt`` the supply's battery energy (motors, drivers, diode, wiring, converter and capacitor;
eqs. 20–28), ``E_lock`` the solenoid pulses of the ``lock_actuation`` stage, ``P_standby`` the electronics'
standby power at its rails and ``eta_conv`` the efficiency of the converter feeding those rails. A charge
gives ``E_usable = E_nominal × depth of discharge × pack efficiency`` (:class:`~mjleg.electrical.parts.
BatteryPack`), hence::

    strides = E_usable / E_stride;  steps = 2 strides;  distance = strides × stride length;
    walking hours = strides × T / 3600

Days of use at ``steps_per_day`` steps and ``worn_hours_per_day`` hours on: a day costs the walking strides
plus the standby power for the hours worn but not walking; ``days = E_usable / E_day``. Standby power, battery
and solenoid defaults are ESTIMATES (``mjleg/data/power-sources.md``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

from mjleg.electrical.parts import (
    HOUR_S,
    BatteryPack,
    StandbyLoad,
    UsageProfile,
    builtin_battery,
    builtin_standby,
    builtin_usage,
)
from mjleg.electrical.pipeline import PipelineContext, ResultBase, StageBase
from mjleg.errors import DesignError

__all__ = ["AutonomyOptions", "AutonomyMode", "AutonomyResult", "AutonomyStage", "autonomy_figures",
           "format_autonomy_table", "DayTotals", "day_totals"]

#: Supply modes of the ``supply`` stage, in report order.
MODES = ("with_transfer", "without_transfer")


@dataclasses.dataclass(frozen=True, kw_only=True)
class AutonomyOptions:
    """Battery, standby load and usage the autonomy is quoted for.

    Attributes:
        battery: the pack (default ``power.toml`` ``[battery]``).
        standby: electronics standby load and converter efficiency (default ``[standby]``).
        usage: steps per day and hours worn (default ``[usage]``).
        stride_length_m: stride length [m]; ``None`` (default) takes the gait's (stored in the trace's
            provenance); distance is NaN if neither is known.
    """

    battery: BatteryPack = dataclasses.field(default_factory=builtin_battery)
    standby: StandbyLoad = dataclasses.field(default_factory=builtin_standby)
    usage: UsageProfile = dataclasses.field(default_factory=builtin_usage)
    stride_length_m: float | None = None

    def __post_init__(self) -> None:
        if self.stride_length_m is not None and not (
            math.isfinite(self.stride_length_m) and 0.0 < self.stride_length_m <= 10.0
        ):
            raise DesignError(
                f"AutonomyOptions.stride_length_m = {self.stride_length_m!r} is out of (0, 10] m")


@dataclasses.dataclass(frozen=True, kw_only=True)
class AutonomyMode(ResultBase):
    """Autonomy for one supply mode. Energies per stride at the battery [J].

    Attributes:
        motor_energy: the supply's battery energy (motors and power electronics).
        lock_energy: solenoid pulses through the converter.
        standby_energy: standby power through the converter over one stride period.
        energy_per_stride: their sum.
        lock_fraction: lock_energy / energy_per_stride [-].
        strides, steps: per charge [-] (inf if a stride costs nothing).
        distance_km: per charge [km]; walking_hours: per charge [h].
        day_energy: energy of one day of use [J]; days: charges last this many days [-].
    """

    transfer: bool
    motor_energy: float
    lock_energy: float
    standby_energy: float
    energy_per_stride: float
    lock_fraction: float
    strides: float
    steps: float
    distance_km: float
    walking_hours: float
    day_energy: float
    days: float


@dataclasses.dataclass(frozen=True, kw_only=True)
class AutonomyResult(ResultBase):
    """Autonomy with and without energy transfer.

    Attributes:
        usable_energy: energy one charge gives [J]; usable_energy_Wh: the same [Wh].
        standby_power: standby power drawn from the pack [W].
        stride_period: [s]; stride_length: [m] (NaN: unknown).
        walking_hours_per_day: walking time the usage profile implies [h]; usage_consistent: that time fits
            in the hours worn.
    """

    with_transfer: AutonomyMode
    without_transfer: AutonomyMode
    usable_energy: float
    usable_energy_Wh: float
    standby_power: float
    stride_period: float
    stride_length: float
    walking_hours_per_day: float
    usage_consistent: bool
    options: AutonomyOptions


def _per(total: float, each: float) -> float:
    if math.isnan(each):  # not computed (e.g. a depleted capacitor): unknown, not unlimited
        return math.nan
    return total / each if each > 0.0 else math.inf


def autonomy_figures(
    *, motor_energy: float, lock_energy: float, period: float, stride_length: float, options: AutonomyOptions,
    transfer: bool,
) -> AutonomyMode:
    """Autonomy of one supply mode from the per-stride energies [J] (motor: at the battery; lock: at the
    coil), the stride period [s] and stride length [m] (NaN: unknown)."""
    conv = options.standby.converter_efficiency
    lock = lock_energy / conv
    standby = options.standby.battery_power_W * period
    per_stride = motor_energy + lock + standby
    usable = options.battery.usable_energy_J
    strides = _per(usable, per_stride)
    u = options.usage
    walking_s = 0.5 * u.steps_per_day * period
    idle_s = max(u.worn_hours_per_day * HOUR_S - walking_s, 0.0)
    day = 0.5 * u.steps_per_day * per_stride + idle_s * options.standby.battery_power_W
    return AutonomyMode(
        transfer=transfer,
        motor_energy=motor_energy,
        lock_energy=lock,
        standby_energy=standby,
        energy_per_stride=per_stride,
        lock_fraction=lock / per_stride if per_stride > 0.0 else math.nan,
        strides=strides,
        steps=2.0 * strides,
        distance_km=strides * stride_length / 1e3,
        walking_hours=strides * period / HOUR_S,
        day_energy=day,
        days=_per(usable, day),
    )


@dataclasses.dataclass(frozen=True, kw_only=True)
class DayTotals:
    """A day of several activities at the battery (one supply mode).

    Attributes:
        strides: strides in the day [-]; walking_hours: their time [h]; idle_hours: hours worn, not walking.
        walking_energy: the strides' energy (motors, lock, standby while walking) [J].
        idle_energy: standby power over the idle hours [J]; day_energy: their sum [J] (day_energy_Wh: [Wh]).
        days: days one charge lasts [-]; usage_consistent: the walking fits in the hours worn.
    """

    strides: float
    walking_hours: float
    idle_hours: float
    walking_energy: float
    idle_energy: float
    day_energy: float
    day_energy_Wh: float
    days: float
    usage_consistent: bool


def day_totals(*, strides_per_day: float, shares: Sequence[float], periods_s: Sequence[float],
               energies_per_stride_J: Sequence[float], standby_power_W: float, worn_hours: float,
               usable_energy_J: float) -> DayTotals:
    """The battery energy of a day whose strides are split among activities by ``shares`` (summing to 1),
    each with its stride period [s] and battery energy per stride [J] (:attr:`AutonomyMode.
    energy_per_stride`: motors, lock and standby over the stride), plus the standby power [W] over the hours
    worn but not walking; ``days`` = usable energy / day energy. With one activity of share 1 it is
    :func:`autonomy_figures`'s day."""
    strides = [strides_per_day * s for s in shares]
    walking_s = sum(n * t for n, t in zip(strides, periods_s, strict=True))
    walking = sum(n * e for n, e in zip(strides, energies_per_stride_J, strict=True))
    idle_s = max(worn_hours * HOUR_S - walking_s, 0.0)
    day = walking + idle_s * standby_power_W
    return DayTotals(strides=strides_per_day, walking_hours=walking_s / HOUR_S, idle_hours=idle_s / HOUR_S,
                     walking_energy=walking, idle_energy=idle_s * standby_power_W, day_energy=day,
                     day_energy_Wh=day / HOUR_S, days=_per(usable_energy_J, day),
                     usage_consistent=walking_s <= worn_hours * HOUR_S)


def _stride_length(context: PipelineContext, options: AutonomyOptions) -> float:
    if options.stride_length_m is not None:
        return options.stride_length_m
    value = context.trace.meta.get("gait", {}).get("stride_length_m")
    # no forward hip progression (e.g. a one-joint gait without hip data): the distance is unknown, not 0
    return float(value) if value is not None and float(value) > 0.0 else math.nan


class AutonomyStage(StageBase):
    """Stage ``autonomy``: strides, steps, distance, walking hours and days of use per battery charge."""

    name = "autonomy"
    requires = ("supply", "lock_actuation")
    provides = ("energy_per_stride", "strides", "steps", "distance_km", "walking_hours", "days")
    options_type = AutonomyOptions

    def run(self, context: PipelineContext) -> AutonomyResult:
        options, _ = self.prepare(context)
        supply, lock = context.result("supply"), context.result("lock_actuation")
        period = float(context.trace.period)
        length = _stride_length(context, options)
        modes = {
            m: autonomy_figures(
                motor_energy=float(getattr(supply, m).battery_energy), lock_energy=float(lock.total_energy),
                period=period, stride_length=length, options=options, transfer=m == "with_transfer",
            )
            for m in MODES
        }
        u = options.usage
        walking_h = 0.5 * u.steps_per_day * period / HOUR_S
        usable = options.battery.usable_energy_J
        return AutonomyResult(
            **modes,
            usable_energy=usable,
            usable_energy_Wh=usable / HOUR_S,
            standby_power=options.standby.battery_power_W,
            stride_period=period,
            stride_length=length,
            walking_hours_per_day=walking_h,
            usage_consistent=walking_h <= u.worn_hours_per_day,
            options=options,
        )


def _fmt(value: Any, spec: str) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-" if value is None or math.isnan(value) else "inf"
    return format(value, spec)


def format_autonomy_table(summary: dict[str, Any], lock: dict[str, Any] | None = None) -> str:
    """Plain-text autonomy report from the ``autonomy`` stage summary (and ``lock_actuation``'s, if given)."""
    o = summary["options"]
    b, s, u = o["battery"], o["standby"], o["usage"]
    cap = f"{b['capacity_Ah']:g} Ah" if b.get("capacity_Ah") is not None else f"{b['energy_Wh']:g} Wh"
    lines = []
    if lock:
        so, share = lock["options"]["solenoid"], lock["fraction_of_total"]
        lines += [
            "Lock actuation (bistable solenoid, "
            f"{so['pulse_voltage_V']:g} V x {so['pulse_current_A']:g} A x "
            f"{1e3 * so['pulse_duration_s']:g} ms "
            f"= {lock['pulse_energy']:.3f} J per toggle)",
            "  toggles per stride: "
            + ", ".join(f"{j} {lock[j]['toggles']}" for j in ("knee", "ankle") if j in lock) + "; "
            f"energy {lock['total_energy']:.3f} J/stride at the coils = "
            f"{_fmt(None if share is None else 100 * share, '.2f')} % "
            f"of the motors' {lock['motor_energy']:.2f} J + lock",
            "",
        ]
    lines += [
        f"Autonomy per charge ({b['nominal_voltage_V']:g} V, {cap}, "
        f"{100 * b['usable_depth_of_discharge']:.0f} % "
        f"usable, pack eff. {100 * b['pack_efficiency']:.0f} %: {summary['usable_energy_Wh']:.1f} Wh usable; "
        f"standby {summary['standby_power']:.2f} W at the pack)",
    ]
    header = ("mode", "E/stride J", "motors J", "lock J", "standby J", "lock %", "strides", "steps", "km",
              "walk h", f"days @{u['steps_per_day']:g} steps")
    rows = []
    for m in MODES:
        a = summary[m]
        rows.append((m.replace("_", " "), _fmt(a["energy_per_stride"], ".2f"), _fmt(a["motor_energy"], ".2f"),
                     _fmt(a["lock_energy"], ".3f"), _fmt(a["standby_energy"], ".2f"),
                     _fmt(None if a["lock_fraction"] is None else 100 * a["lock_fraction"], ".2f"),
                     _fmt(a["strides"], ".0f"), _fmt(a["steps"], ".0f"), _fmt(a["distance_km"], ".2f"),
                     _fmt(a["walking_hours"], ".2f"), _fmt(a["days"], ".2f")))
    widths = [max(len(r[i]) for r in (header, *rows)) for i in range(len(header))]
    for r in (header, *rows):
        cells = zip(r, widths, strict=True)
        lines.append("  " + "  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(cells)))
    if summary.get("stride_length") is None:
        lines.append("  km: - (the gait has no forward hip progression: stride length and distance unknown; "
                     "AutonomyOptions.stride_length_m sets it)")
    if not summary["usage_consistent"]:
        lines.append(f"  NOTE: {u['steps_per_day']:g} steps/day take "
                     f"{summary['walking_hours_per_day']:.1f} h, "
                     f"more than the {u['worn_hours_per_day']:g} h worn")
    estimated = [name for name, part in (("battery", b), ("standby", s), ("usage", u))
                 if "ESTIMATE" in str(part.get("source", ""))]
    if lock and "ESTIMATE" in str(lock["options"]["solenoid"].get("source", "")):
        estimated.append("solenoid")
    if estimated:
        lines.append(f"  ESTIMATES (no datasheet; mjleg/data/power-sources.md): {', '.join(estimated)}")
    return "\n".join(lines)
