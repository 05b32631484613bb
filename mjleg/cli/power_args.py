"""Command-line options of the power budget (battery, standby, solenoid, usage) shared by ``replay``."""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

from mjleg.errors import MjlegError


def add_power_args(p: argparse.ArgumentParser) -> None:
    """Battery, standby, solenoid and usage overrides (defaults: ``mjleg/data/power.toml``, mostly
    estimates)."""
    g = p.add_argument_group("power budget (defaults: mjleg/data/power.toml; see power-sources.md)")
    size = g.add_mutually_exclusive_group()
    size.add_argument("--battery-Ah", type=float, default=None, help="battery capacity [Ah] (default 2.0)")
    size.add_argument("--battery-Wh", type=float, default=None, help="battery energy [Wh] instead of Ah")
    g.add_argument("--battery-V", type=float, default=None, help="battery nominal voltage [V] (default 24)")
    g.add_argument("--depth-of-discharge", type=float, default=None, help="usable fraction [-] (default 0.8)")
    g.add_argument("--standby-W", type=float, default=None,
                   help="electronics standby power at the rails [W] (default 1.5, an estimate)")
    g.add_argument("--solenoid-pulse", default=None, metavar="V,A,S",
                   help="lock solenoid pulse voltage [V], current [A], duration [s] (default 12,0.8,0.015)")
    g.add_argument("--steps-per-day", type=float, default=None, help="steps per day (default 3000)")
    g.add_argument("--worn-hours", type=float, default=None, help="hours worn per day (default 12)")


def power_options(args: argparse.Namespace) -> dict[str, Any]:
    """``{stage name: options}`` for ``lock_actuation`` and ``autonomy`` from :func:`add_power_args`'
    flags."""
    from mjleg.electrical.autonomy import AutonomyOptions
    from mjleg.electrical.parts import (
        SolenoidPulse,
        StandbyLoad,
        builtin_battery,
        builtin_standby,
        builtin_usage,
    )
    from mjleg.electrical.solenoid import LockActuationOptions

    battery = builtin_battery()
    changes: dict[str, Any] = {}
    if args.battery_Ah is not None:
        changes.update(capacity_Ah=args.battery_Ah, energy_Wh=None)
    if args.battery_Wh is not None:
        changes.update(energy_Wh=args.battery_Wh, capacity_Ah=None)
    if args.battery_V is not None:
        changes["nominal_voltage_V"] = args.battery_V
    if args.depth_of_discharge is not None:
        changes["usable_depth_of_discharge"] = args.depth_of_discharge
    if changes:
        given = ", ".join(sorted(changes))
        source = f"command line ({given}); rest: {battery.source}"
        battery = dataclasses.replace(battery, **changes, source=source)
    standby = builtin_standby()
    if args.standby_W is not None:
        standby = StandbyLoad(controller_W=args.standby_W, converter_efficiency=standby.converter_efficiency,
                              name="--standby-W",
                              source=f"command line (standby power); converter efficiency: {standby.source}")
    usage = builtin_usage()
    if args.steps_per_day is not None:
        usage = dataclasses.replace(usage, steps_per_day=args.steps_per_day)
    if args.worn_hours is not None:
        usage = dataclasses.replace(usage, worn_hours_per_day=args.worn_hours)
    out: dict[str, Any] = {"autonomy": AutonomyOptions(battery=battery, standby=standby, usage=usage)}
    if args.solenoid_pulse is not None:
        try:
            v, a, s = (float(x) for x in args.solenoid_pulse.split(","))
        except ValueError:
            raise MjlegError(
                f"--solenoid-pulse {args.solenoid_pulse!r}: expected V,A,S, e.g. 12,0.8,0.015") from None
        out["lock_actuation"] = LockActuationOptions(
            solenoid=SolenoidPulse(pulse_voltage_V=v, pulse_current_A=a, pulse_duration_s=s,
                                   source="command line"))
    return out
