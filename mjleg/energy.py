"""Electrical energy report: run the default post-processing pipeline on a trace and present its figures.

This is the entry point for the CLI (``mjleg replay``). The stages are chosen by *name* from the plugin
registry (:mod:`mjleg.plugins`); the report reads results through their summary dictionaries, so a stage
replaced by a user's plugin with the same summary keys is reported the same way.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .motors import Motor
from .params import LegDesign
from .plugins import JOINTS, PipelineResult, run_pipeline
from .trace import StrideTrace

__all__ = ["DEFAULT_STAGES", "ElectricalResult", "run_electrical", "summary_dict", "trace_extra",
           "format_energy_table"]

#: Stages run by :func:`run_electrical` unless told otherwise.
DEFAULT_STAGES: tuple[str, ...] = ("drivetrain", "motor", "thermal", "supply", "energy")

#: The pipeline result is the electrical result.
ElectricalResult = PipelineResult

#: Key of the JSON summary stored in the trace file by :func:`trace_extra`.
SUMMARY_KEY = "electrical/summary_json"


def run_electrical(
    trace: StrideTrace,
    design: LegDesign,
    *,
    options: Mapping[str, Any] | None = None,
    motors: Mapping[str, Motor] | None = None,
    stages: Sequence[str] = DEFAULT_STAGES,
) -> ElectricalResult:
    """Run the electrical stages on a rollout trace.

    Args:
        trace: one periodic stride from the rollout.
        design: the design the trace was simulated with.
        options: ``{stage name: options}``, e.g. ``{"drivetrain": DrivetrainOptions(gearhead_ratio_basis=
            "gearhead")}``; omitted stages use their defaults (the paper's choices).
        motors: user motor catalogue ``{key: Motor}`` (e.g. :func:`mjleg.motors.load_catalogue`), overriding
            built-in motors of the same key.
        stages: stage names to run (their dependencies are added).

    Raises:
        PluginError: unknown stage, missing dependency or wrong options type.
        MotorError: a joint's motor is unknown.
        DesignError: bad option values (raised when the options are built).
    """
    return run_pipeline(trace, design, stages, options=options, motors=motors)


def summary_dict(result: ElectricalResult) -> dict[str, Any]:
    """JSON-able summary: ``{"stages": [...], "<stage>": {...}, "gearhead_ratio_basis": ...}``."""
    out: dict[str, Any] = {"stages": list(result.order)}
    out.update(result.summary())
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


def _fmt(value: Any, spec: str) -> str:
    if value is None or isinstance(value, float) and not math.isfinite(value):
        return "-"
    return format(value, spec)


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    line = lambda r: "  ".join(str(c).rjust(w) if i else str(c).ljust(w)  # noqa: E731
                               for i, (c, w) in enumerate(zip(r, widths, strict=True)))
    return [line(header), "  ".join("-" * w for w in widths), *(line(r) for r in rows)]


def format_energy_table(result: ElectricalResult) -> str:
    """Plain-text energy report: per joint, then the supply with and without energy transfer."""
    s = summary_dict(result)
    energy, thermal, supply = s.get("energy", {}), s.get("thermal", {}), s.get("supply", {})
    drive = s.get("drivetrain", {})
    lines = ["Electrical energy per stride"]
    if drive:
        o = drive["options"]
        lines.append(
            f"  drivetrain: gearhead efficiency looked up at the {o['gearhead_ratio_basis']} ratio "
            f"({'N_red' if o['gearhead_ratio_basis'] == 'total' else 'N_red/150'}), model {o['gearhead_model']}, "
            f"eta_s = {o['screw_efficiency']:g}, efficiency by {o['efficiency_mode']}"
        )
    rows = []
    for j in JOINTS:
        e = energy.get(j, {})
        t = thermal.get(j, {})
        eta_g = drive.get(j, {}).get("gearhead_efficiency")
        rows.append([
            j, _fmt(e.get("electrical_energy"), ".2f"), _fmt(e.get("mechanical_energy"), ".2f"),
            _fmt(e.get("joint_work"), ".2f"), _fmt(e.get("peak_electrical_power"), ".1f"),
            _fmt(None if e.get("rms_motor_torque") is None else 1e3 * e["rms_motor_torque"], ".1f"),
            _fmt(e.get("peak_motor_speed"), ".0f"), _fmt(e.get("peak_voltage"), ".2f"), _fmt(eta_g, ".3f"),
            f"{_fmt(t.get('peak_winding_temperature'), '.1f')} / {_fmt(t.get('max_winding_temperature'), '.0f')}"
            + ("" if not t or t.get("within_limit") else " OVER"),
        ])
    lines += _table(["joint", "E_elec J", "E_mech J", "W_joint J", "peak p_e W", "RMS tau mNm",
                     "peak w rad/s", "peak u V", "eta_g", "T_w peak/max C"], rows)
    if energy:
        lines.append(
            f"  total E_elec (eq. 19) {_fmt(energy.get('total_electrical_energy'), '.2f')} J; theoretical "
            f"minimum (net joint work) {_fmt(energy.get('theoretical_minimum'), '.2f')} J; global efficiency "
            f"{_fmt(None if energy.get('global_efficiency') is None else 100 * energy['global_efficiency'], '.1f')} %"
        )
    if supply:
        lines += ["", f"Power supply (G_cap = {supply['boost_gain']:.3f}, u_batt = "
                      f"{supply['options']['battery_voltage_V']:g} V, u_ft = {supply['options']['diode_threshold_V']:g}"
                      f" V, R_s = {supply['options']['supply_resistance_ohm']:g} ohm)"]
        minimum = energy.get("theoretical_minimum")
        rows = []
        for key, label in (("with_transfer", "with transfer"), ("without_transfer", "without transfer")):
            m = supply[key]
            eff = (100 * minimum / m["battery_energy"]
                   if minimum is not None and m["battery_energy"] and m["battery_energy"] > 0 else None)
            u_rng = ("-" if m["capacitor_min_voltage"] is None
                     else f"{m['capacitor_min_voltage']:.4f}-{m['capacitor_max_voltage']:.4f}")
            rows.append([
                label, _fmt(m["battery_energy"], ".2f"), _fmt(m["battery_rms_current"], ".3f"),
                _fmt(m["dumped_energy"], ".2f"), u_rng, str(m["strides"]), _fmt(m["drift"], ".1e"),
                _fmt(eff, ".1f"), "yes" if m["converged"] else "NO",
            ])
        lines += _table(["mode", "E_batt J", "RMS i_batt A", "dumped J", "u_cap range V", "strides",
                         "drift V", "eff %", "steady"], rows)
    return "\n".join(lines)
