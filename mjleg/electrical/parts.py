"""Power-budget parts beyond the motors: battery pack, electronics standby load, lock solenoid, usage profile.

The built-in values are in ``mjleg/data/power.toml`` with every figure's source in
``mjleg/data/power-sources.md`` (most are marked ESTIMATE there: no datasheet was at hand). Each part is a
frozen, keyword-only dataclass validated at construction, so a user's own part is one constructor call, and a
run-configuration file can fill them from a ``[battery]`` / ``[solenoid]`` table with :func:`part_from_table`.
"""

from __future__ import annotations

import dataclasses
import functools
import tomllib
from collections.abc import Mapping
from importlib import resources
from typing import Any, TypeVar

from mjleg.errors import DesignError
from mjleg.options import set_range

__all__ = [
    "BatteryPack",
    "StandbyLoad",
    "SolenoidPulse",
    "UsageProfile",
    "power_data",
    "builtin_battery",
    "builtin_standby",
    "builtin_solenoid",
    "builtin_usage",
    "part_from_table",
]

#: Seconds per hour (Ah and Wh to SI).
HOUR_S = 3600.0


@dataclasses.dataclass(frozen=True, kw_only=True)
class BatteryPack:
    """A battery pack. Give its capacity either as charge (``capacity_Ah``) or as energy (``energy_Wh``).

    Attributes:
        nominal_voltage_V: nominal pack voltage [V].
        capacity_Ah: rated charge [Ah] (``None`` when ``energy_Wh`` is given).
        energy_Wh: rated energy [Wh] (``None`` when ``capacity_Ah`` is given).
        usable_depth_of_discharge: fraction of the rated capacity the device may use [-], (0, 1].
        pack_efficiency: energy at the terminals per nominal energy over a discharge [-], (0, 1].
        name, source: what the figures are and where they come from.
    """

    nominal_voltage_V: float
    capacity_Ah: float | None = None
    energy_Wh: float | None = None
    usable_depth_of_discharge: float = 0.8
    pack_efficiency: float = 1.0
    name: str = ""
    source: str = ""

    def __post_init__(self) -> None:
        set_range(self, "nominal_voltage_V", low=0.0, high=1000.0, low_inclusive=False)
        if (self.capacity_Ah is None) == (self.energy_Wh is None):
            raise DesignError(
                "BatteryPack: give exactly one of capacity_Ah and energy_Wh, got "
                f"capacity_Ah={self.capacity_Ah!r}, energy_Wh={self.energy_Wh!r}"
            )
        if self.capacity_Ah is not None:
            set_range(self, "capacity_Ah", low=0.0, high=1e4, low_inclusive=False)
        if self.energy_Wh is not None:
            set_range(self, "energy_Wh", low=0.0, high=1e6, low_inclusive=False)
        set_range(self, "usable_depth_of_discharge", low=0.0, high=1.0, low_inclusive=False)
        set_range(self, "pack_efficiency", low=0.0, high=1.0, low_inclusive=False)

    @property
    def nominal_energy_J(self) -> float:
        """Rated energy [J]: V_nom × Ah × 3600, or Wh × 3600."""
        if self.energy_Wh is not None:
            return self.energy_Wh * HOUR_S
        return self.nominal_voltage_V * float(self.capacity_Ah or 0.0) * HOUR_S

    @property
    def usable_fraction(self) -> float:
        """Depth of discharge × pack efficiency [-]."""
        return self.usable_depth_of_discharge * self.pack_efficiency

    @property
    def usable_energy_J(self) -> float:
        """Energy one charge gives the device [J]: nominal energy × usable fraction."""
        return self.nominal_energy_J * self.usable_fraction


@dataclasses.dataclass(frozen=True, kw_only=True)
class StandbyLoad:
    """The electronics that draw power whenever the device is on, walking or not.

    Attributes:
        controller_W, sensors_W, idle_drivers_W: their power at their own rail [W], ≥ 0.
        converter_efficiency: efficiency of the converter that feeds those rails (and the lock solenoid) from
            the pack [-], (0, 1].
        name, source: description and provenance.
    """

    controller_W: float = 0.0
    sensors_W: float = 0.0
    idle_drivers_W: float = 0.0
    converter_efficiency: float = 1.0
    name: str = ""
    source: str = ""

    def __post_init__(self) -> None:
        for f in ("controller_W", "sensors_W", "idle_drivers_W"):
            set_range(self, f, low=0.0, high=1e3)
        set_range(self, "converter_efficiency", low=0.0, high=1.0, low_inclusive=False)

    @property
    def power_W(self) -> float:
        """Standby power at the rails [W]."""
        return self.controller_W + self.sensors_W + self.idle_drivers_W

    @property
    def battery_power_W(self) -> float:
        """Standby power drawn from the pack [W]: rail power / converter efficiency."""
        return self.power_W / self.converter_efficiency


@dataclasses.dataclass(frozen=True, kw_only=True)
class SolenoidPulse:
    """Drive pulse of the bistable solenoid that toggles an overcenter lock.

    Attributes:
        pulse_voltage_V: coil voltage during the pulse [V], > 0.
        pulse_current_A: coil current during the pulse [A], > 0.
        pulse_duration_s: pulse length [s], > 0.
        name, source: description and provenance.
    """

    pulse_voltage_V: float
    pulse_current_A: float
    pulse_duration_s: float
    name: str = ""
    source: str = ""

    def __post_init__(self) -> None:
        set_range(self, "pulse_voltage_V", low=0.0, high=1000.0, low_inclusive=False)
        set_range(self, "pulse_current_A", low=0.0, high=100.0, low_inclusive=False)
        set_range(self, "pulse_duration_s", low=0.0, high=10.0, low_inclusive=False)

    @property
    def energy_J(self) -> float:
        """Coil energy of one toggle [J]: V·I·t (rectangular pulse; an upper bound for an RL coil)."""
        return self.pulse_voltage_V * self.pulse_current_A * self.pulse_duration_s


@dataclasses.dataclass(frozen=True, kw_only=True)
class UsageProfile:
    """How the device is used in a day (for days of use per charge).

    Attributes:
        steps_per_day: steps walked per day (one stride = two steps) [-], > 0.
        worn_hours_per_day: hours the device is on per day [h], ≥ the walking time, ≤ 24.
        source: provenance.
    """

    steps_per_day: float = 3000.0
    worn_hours_per_day: float = 12.0
    source: str = ""

    def __post_init__(self) -> None:
        set_range(self, "steps_per_day", low=0.0, high=1e6, low_inclusive=False)
        set_range(self, "worn_hours_per_day", low=0.0, high=24.0)


@functools.cache
def power_data() -> dict[str, Any]:
    """The built-in part file ``mjleg/data/power.toml``."""
    text = resources.files("mjleg").joinpath("data/power.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)


P = TypeVar("P")


def part_from_table(kind: type[P], table: Mapping[str, Any], *, source: str) -> P:
    """Build a part dataclass from a TOML table, refusing unknown keys (the message names ``source``)."""
    fields = {f.name for f in dataclasses.fields(kind)}  # type: ignore[arg-type]
    unknown = set(table) - fields
    if unknown:
        raise DesignError(f"{source}: unknown key(s) {sorted(unknown)}; allowed: {sorted(fields)}")
    try:
        return kind(**dict(table))
    except TypeError as exc:
        raise DesignError(f"{source}: {exc}") from None


def builtin_battery() -> BatteryPack:
    return part_from_table(BatteryPack, power_data()["battery"], source="power.toml [battery]")


def builtin_standby() -> StandbyLoad:
    return part_from_table(StandbyLoad, power_data()["standby"], source="power.toml [standby]")


def builtin_solenoid() -> SolenoidPulse:
    return part_from_table(SolenoidPulse, power_data()["solenoid"], source="power.toml [solenoid]")


def builtin_usage() -> UsageProfile:
    return part_from_table(UsageProfile, power_data()["usage"], source="power.toml [usage]")
