"""Electrical energy report: run the default post-processing pipeline on a trace and present its figures.

This is the entry point for the CLI (``mjleg replay``). The stages are chosen by *name* from the plugin
registry (:mod:`mjleg.electrical.pipeline`); the report reads results through their summary dictionaries, so
a stage replaced by a user's plugin with the same summary keys is reported the same way.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from mjleg.electrical.pipeline import JOINTS, PipelineResult, run_pipeline
from mjleg.electrical.validity import ValidityFlag, validity_dict, validity_flags
from mjleg.motors import Motor
from mjleg.params import LegDesign
from mjleg.sim.trace import StrideTrace

__all__ = [
    "DEFAULT_STAGES",
    "ElectricalResult",
    "run_electrical",
    "summary_dict",
    "trace_extra",
    "format_energy_table",
    "format_validity",
]

#: Stages run by :func:`run_electrical` unless told otherwise.
DEFAULT_STAGES: tuple[str, ...] = (
    "drivetrain", "motor", "thermal", "supply", "energy", "lock_actuation", "autonomy",
)

#: The pipeline result is the electrical result.
ElectricalResult = PipelineResult

#: Key of the JSON summary stored in the trace file by :func:`trace_extra`.
SUMMARY_KEY = "electrical/summary_json"


def run_electrical(
    trace: StrideTrace,
    design: LegDesign,
    *,
    options: Mapping[str, Any] | Any = None,
    motors: Mapping[str, Motor] | None = None,
    stages: Sequence[str] = DEFAULT_STAGES,
) -> ElectricalResult:
    """Run the electrical stages on a rollout trace.

    Args:
        trace: one periodic stride from the rollout.
        design: the design the trace was simulated with.
        options: ``{stage name: options}``, e.g. ``{"drivetrain": DrivetrainOptions(gearhead_ratio_basis=
            "gearhead")}`` or an :class:`mjleg.electrical.options.ElectricalOptions`; omitted stages use
            their defaults (the paper's choices).
        motors: user motor catalogue ``{key: Motor}`` (e.g. :func:`mjleg.motors.load_catalogue`), overriding
            built-in motors of the same key.
        stages: stage names to run (their dependencies are added).

    Raises:
        PluginError: unknown stage, missing dependency or wrong options type.
        MotorError: a joint's motor is unknown.
        DesignError: bad option values (raised when the options are built).
    """
    if hasattr(options, "for_stages"):  # an ElectricalOptions (not imported here: stages load by name)
        options = options.for_stages(stages)
    return run_pipeline(trace, design, stages, options=options, motors=motors)


def summary_dict(result: ElectricalResult, *, flags: Sequence[ValidityFlag] | None = None) -> dict[str, Any]:
    """JSON-able summary: ``{"stages": [...], "<stage>": {...}, "gearhead_ratio_basis": ..., "validity":
    {"valid": bool, "flags": [...]}}`` (``flags``: default
    :func:`~mjleg.electrical.validity.validity_flags`)."""
    out: dict[str, Any] = {"stages": list(result.order)}
    out.update(result.summary())
    out["validity"] = validity_dict(validity_flags(result) if flags is None else flags)
    basis = out.get("drivetrain", {}).get("options", {}).get("gearhead_ratio_basis")
    if basis is not None:
        out["gearhead_ratio_basis"] = basis
    return out


def trace_extra(result: ElectricalResult) -> dict[str, np.ndarray]:
    """Arrays to store with the trace (``StrideTrace.save(path, extra=trace_extra(result))``): every stage
    array as ``<stage>/...`` plus the JSON summary under ``electrical/summary_json`` (UTF-8 bytes)."""
    extra = result.arrays()
    text = json.dumps(summary_dict(result), allow_nan=False)
    extra[SUMMARY_KEY] = np.frombuffer(text.encode("utf-8"), dtype=np.uint8)
    return extra


#: The electrical series of the replay CSV: (stage/joint array, column suffix with its unit).
_CSV_SERIES = (("motor", "current", "motor_current_A"), ("motor", "voltage", "motor_voltage_V"),
               ("motor", "electrical_power", "electrical_power_W"),
               ("thermal", "winding_temperature", "winding_temperature_C"))


def csv_series(result: ElectricalResult) -> dict[str, np.ndarray]:
    """The electrical series per joint for the replay CSV (``<joint>_motor_current_A``, ``_motor_voltage_V``,
    ``_electrical_power_W``, ``_winding_temperature_C``) and the supply's with transfer
    (``battery_current_A``, ``bus_voltage_V``), where the pipeline computed them."""
    arrays = result.arrays()
    out = {}
    for joint in ("knee", "ankle"):
        for stage, name, column in _CSV_SERIES:
            key = f"{stage}/{joint}/{name}"
            if key in arrays:
                out[f"{joint}_{column}"] = arrays[key]
    for name, column in (("battery_current", "battery_current_A"), ("bus_voltage", "bus_voltage_V")):
        key = f"supply/with_transfer/{name}"
        if key in arrays:
            out[f"supply_with_transfer_{column}"] = arrays[key]
    return out


def _fmt(value: Any, spec: str) -> str:
    if value is None or isinstance(value, float) and not math.isfinite(value):
        return "-"
    return format(value, spec)


def _scaled(value: Any, factor: float) -> Any:
    return None if value is None else factor * value


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]

    def line(cells: Sequence[str]) -> str:
        return "  ".join(
            str(c).rjust(w) if i else str(c).ljust(w)
            for i, (c, w) in enumerate(zip(cells, widths, strict=True))
        )

    return [line(header), "  ".join("-" * w for w in widths), *(line(r) for r in rows)]


JOINT_COLUMNS = (
    "joint",
    "E_elec J",
    "E_mech J",
    "W_joint J",
    "peak p_e W",
    "RMS tau_loss mN·m",
    "peak w rad/s",
    "peak u V",
    "eta_g",
    "T_w peak/max C",
)
SUPPLY_COLUMNS = (
    "mode",
    "E_batt J",
    "RMS i_batt A",
    "dumped J",
    "u_cap range V",
    "strides",
    "drift V",
    "eff %",
    "steady",
    "gamma k/a",
)


#: Marker appended to a table cell whose value is outside the model's validity.
INVALID_MARK = " !"


def _mark(text: str, flagged: bool) -> str:
    return text + INVALID_MARK if flagged else text


def _joint_row(joint: str, e: Mapping[str, Any], t: Mapping[str, Any], d: Mapping[str, Any],
               marks: set[tuple[str, str]] = frozenset()) -> list[str]:  # type: ignore[assignment]
    temp = (
        f"{_fmt(t.get('peak_winding_temperature'), '.1f')} / {_fmt(t.get('max_winding_temperature'), '.0f')}"
    )
    return [
        joint,
        _fmt(e.get("electrical_energy"), ".2f"),
        _fmt(e.get("mechanical_energy"), ".2f"),
        _fmt(e.get("joint_work"), ".2f"),
        _fmt(e.get("peak_electrical_power"), ".1f"),
        _fmt(_scaled(e.get("rms_lossy_motor_torque"), 1e3), ".1f"),
        _fmt(e.get("peak_motor_speed"), ".0f"),
        _fmt(e.get("peak_voltage"), ".2f"),
        _mark(_fmt(d.get("gearhead_efficiency"), ".3f"), ("gearhead_efficiency", joint) in marks),
        _mark(temp + ("" if not t or t.get("within_limit") else " OVER"),
              ("winding_temperature", joint) in marks),
    ]


def _supply_row(label: str, m: Mapping[str, Any], minimum: float | None,
                marks: set[tuple[str, str]] = frozenset()) -> list[str]:  # type: ignore[assignment]
    e_batt = m["battery_energy"]
    eff = 100 * minimum / e_batt if minimum is not None and e_batt and e_batt > 0 else None
    u_rng = (
        "-"
        if m["capacitor_min_voltage"] is None
        else (f"{m['capacitor_min_voltage']:.4f}-{m['capacitor_max_voltage']:.4f}")
    )
    over_supply = ("bus_power", f"supply {label}") in marks or ("bus_voltage", f"supply {label}") in marks
    over_gain = any(("driver_gain", f"{j} (supply {label})") in marks for j in JOINTS)
    if m.get("depleted"):  # no steady state: nothing to print as a figure (the flag says where and when)
        empty = _mark(f"empty in stride {m['depleted_stride']}", True)
        return [label, _mark("depleted", True), "-", "-", empty,
                str(m["strides"]), "-", "-", "NO", "-"]
    return [
        label,
        _mark(_fmt(e_batt, ".2f"), over_supply),
        _fmt(m["battery_rms_current"], ".3f"),
        _fmt(m["dumped_energy"], ".2f"),
        u_rng,
        str(m["strides"]),
        _fmt(m["drift"], ".1e"),
        _mark(_fmt(eff, ".1f"), ("global_efficiency", "total") in marks),
        "yes" if m["converged"] else "NO",
        _mark(f"{_fmt(m['peak_driver_gain_knee'], '.2f')}/{_fmt(m['peak_driver_gain_ankle'], '.2f')}",
              over_gain),
    ]


def format_validity(flags: Sequence[ValidityFlag]) -> list[str]:
    """Lines listing the results outside the model's validity (none: no lines)."""
    if not flags:
        return []
    return ["", f"OUTSIDE THE MODEL'S VALIDITY (marked{INVALID_MARK}; these figures are not answers):",
            *(f"  - {f.line()}" for f in flags)]


def format_energy_table(result: ElectricalResult, *, flags: Sequence[ValidityFlag] | None = None) -> str:
    """Plain-text energy report: per joint, then the supply with and without energy transfer, then the
    results outside the model's validity (``flags``; default
    :func:`~mjleg.electrical.validity.validity_flags`).
    """
    flags = validity_flags(result) if flags is None else tuple(flags)
    marks = {(f.quantity, f.where) for f in flags}
    s = summary_dict(result, flags=flags)
    energy, thermal, supply = s.get("energy", {}), s.get("thermal", {}), s.get("supply", {})
    drive = s.get("drivetrain", {})
    lines = ["Electrical energy per stride"]
    if drive:
        o = drive["options"]
        ratio = "N_red" if o["gearhead_ratio_basis"] == "total" else "N_red/150"
        lines.append(
            f"  drivetrain: gearhead efficiency looked up at the {o['gearhead_ratio_basis']} ratio "
            f"({ratio}), model {o['gearhead_model']}, eta_s = {o['screw_efficiency']:g}, "
            f"efficiency by {o['efficiency_mode']}"
        )
    present = [j for j in JOINTS if j in energy or j in drive or j in thermal]
    rows = [_joint_row(j, energy.get(j, {}), thermal.get(j, {}), drive.get(j, {}), marks) for j in present]
    lines += _table(JOINT_COLUMNS, rows)
    lines.append("  RMS tau_loss: RMS of the lossy motor torque (gearhead and screw losses included), the "
                 "torque the rms_torque limit bounds")
    if energy:
        eff = _mark(_fmt(_scaled(energy.get("global_efficiency"), 100.0), ".1f"),
                    ("global_efficiency", "total") in marks)
        lines.append(
            f"  total E_elec (eq. 19) {_fmt(energy.get('total_electrical_energy'), '.2f')} J; theoretical "
            f"minimum (net joint work) {_fmt(energy.get('theoretical_minimum'), '.2f')} J; "
            f"global efficiency {eff} %"
        )
    if supply:
        o = supply["options"]
        lines += [
            "",
            f"Power supply (G_cap = {supply['boost_gain']:.3f}, u_batt = {o['battery_voltage_V']:g} V, "
            f"u_ft = {o['diode_threshold_V']:g} V, R_s = {o['supply_resistance_ohm']:g} ohm, "
            f"C = {o['capacitance_F']:g} F)",
        ]
        minimum = energy.get("theoretical_minimum")
        rows = [
            _supply_row("with transfer", supply["with_transfer"], minimum, marks),
            _supply_row("without transfer", supply["without_transfer"], minimum, marks),
        ]
        lines += _table(SUPPLY_COLUMNS, rows)
        if supply.get("transfer_note"):
            lines.append(f"  note: {supply['transfer_note']}")
    lines += format_validity(flags)
    return "\n".join(lines)

