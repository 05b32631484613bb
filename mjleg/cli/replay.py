"""``mjleg replay``: simulate a design on a gait to the periodic state and summarise it."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from mjleg.cli.common import (
    add_design_args,
    add_gait_args,
    add_limits_args,
    gait_provenance,
    limits_from_args,
    load_design_from_args,
    load_gait_from_args,
    recorder,
)
from mjleg.cli.power_args import add_power_args, power_options


def add_parser(sub: Any) -> None:
    """Register ``mjleg replay`` on the subparsers ``sub``."""
    p = sub.add_parser("replay", help="simulate a design on a gait to the periodic state and summarise it")
    add_design_args(p)
    add_gait_args(p)
    add_limits_args(p, relax=True)
    p.add_argument("--out", type=Path, default=None, help="write the trace (.npz) here")
    p.add_argument("--json", type=Path, default=None, help="write the summary as JSON here")
    p.add_argument("--rrd", type=Path, default=None, help="write a Rerun recording (.rrd) here")
    p.add_argument("--spawn", action="store_true",
                   help="with --rrd: also spawn a Rerun viewer and stream the recording to it "
                        "(needs a display)")
    p.add_argument("--connect", default=None, metavar="URL",
                   help="with --rrd: also stream to a running Rerun viewer, e.g. rerun+http://127.0.0.1:9876/proxy")
    p.add_argument("--no-fallback", action="store_true",
                   help="skip the passive-fallback rollouts (drivers off, open and shorted winding)")
    add_power_args(p)
    p.set_defaults(func=run)


def replay_summary(trace: Any) -> dict[str, Any]:
    """Per-joint summary of a stride: peak/RMS actuator torque (MuJoCo's lossless motor-shaft force; the lossy
    motor torque the RMS-torque limit bounds is the electrical summary's ``rms_lossy_motor_torque``), peak
    speed, torque-delivery error, locks."""
    out: dict[str, Any] = {"period_s": trace.period, "strides_run": trace.strides_run,
                           "periodicity_residual_Nm": trace.periodicity_residual, "joints": {}}
    for name in ("knee", "ankle"):
        jt = trace.joint(name)
        peak_gait = float(np.max(np.abs(jt.gait_torque)))
        out["joints"][name] = {
            "peak_actuator_torque_lossless_Nm": float(np.max(np.abs(jt.motor_torque))),
            "rms_actuator_torque_lossless_Nm": float(np.sqrt(np.mean(jt.motor_torque**2))),
            "peak_motor_speed_rad_s": float(np.max(np.abs(jt.motor_speed))),
            "peak_gait_torque_Nm": peak_gait,
            "torque_error_rms_Nm": jt.torque_error_rms,
            "torque_error_rms_percent_of_peak": 100.0 * jt.torque_error_rms / peak_gait,
            "tracking_error_rms_deg": math.degrees(jt.tracking_error_rms),
            "peak_parallel_torque_Nm": float(np.max(np.abs(jt.parallel_torque))),
            "peak_limit_torque_Nm": float(np.max(np.abs(jt.limit_torque))),
            "lock_events": [
                {"percent_stride": 100.0 * e.time / trace.period, "time_s": e.time, "from": e.source,
                 "to": e.target, "cause": e.cause, "load_Nm": e.load, "angle_deg": math.degrees(e.angle)}
                for e in trace.events if e.joint == name
            ],
        }
    return out


def format_replay_table(summary: dict[str, Any]) -> str:
    """Plain-text table of :func:`replay_summary`."""
    rows = [
        ("peak actuator torque, lossless [N·m]", "peak_actuator_torque_lossless_Nm", "{:.4f}"),
        ("RMS actuator torque, lossless [N·m]", "rms_actuator_torque_lossless_Nm", "{:.4f}"),
        ("peak motor speed [rad/s]", "peak_motor_speed_rad_s", "{:.0f}"),
        ("peak gait torque [N·m]", "peak_gait_torque_Nm", "{:.1f}"),
        ("torque delivery error RMS [% of peak]", "torque_error_rms_percent_of_peak", "{:.3f}"),
        ("joint tracking error RMS [deg]", "tracking_error_rms_deg", "{:.4f}"),
        ("peak parallel-spring torque [N·m]", "peak_parallel_torque_Nm", "{:.1f}"),
        ("peak knee-stop torque [N·m]", "peak_limit_torque_Nm", "{:.1f}"),
    ]
    j = summary["joints"]
    lines = [f"{'':40s}{'knee':>12s}{'ankle':>12s}"]
    for label, key, fmt in rows:
        lines.append(f"{label:40s}{fmt.format(j['knee'][key]):>12s}{fmt.format(j['ankle'][key]):>12s}")
    lines.append("")
    lines.append("lock transitions (% of stride):")
    for name in ("knee", "ankle"):
        evs = j[name]["lock_events"]
        if not evs:
            lines.append(f"  {name}: none (no lockable spring)")
        for e in evs:
            lines.append(f"  {name:5s} {e['percent_stride']:6.1f} %  {e['from']:>6s} -> {e['to']:<6s} "
                         f"at {e['angle_deg']:6.1f} deg, load {e['load_Nm']:.2f} N·m ({e['cause']})")
    lines.append(f"strides simulated: {summary['strides_run']}, periodicity residual "
                 f"{summary['periodicity_residual_Nm']:.2e} N·m")
    return "\n".join(lines)


def _signed_ms(value: float | None) -> str:
    return "not detected" if value is None else f"{value:+.0f} ms"


def run(args: argparse.Namespace) -> int:
    from mjleg.files import atomic_write_text
    from mjleg.sim.rollout import simulate_design

    gait = load_gait_from_args(args)
    design = load_design_from_args(args)
    trace = simulate_design(design, gait, timestep=args.timestep)
    summary = replay_summary(trace)
    from mjleg.checks.foot_events import contact_summary
    from mjleg.sim.rollout import ContactSchedule

    contacts = ContactSchedule(time=trace.time, heel=trace.heel_contact, toe=trace.toe_contact)
    summary["gait"] = gait_provenance(gait)
    summary["contact"] = contact_summary(contacts, gait)
    from mjleg.electrical.autonomy import format_autonomy_table
    from mjleg.electrical.energy import format_energy_table, run_electrical, summary_dict, trace_extra
    from mjleg.electrical.feasibility import design_feasibility, format_verdicts
    from mjleg.electrical.pipeline import resolve_motors
    from mjleg.sim.fallback import format_fallback_table, passive_fallback

    limits = limits_from_args(args)
    electrical = run_electrical(trace, design, options=power_options(args))
    summary["electrical"] = summary_dict(electrical)
    verdicts = design_feasibility(trace, summary["electrical"], resolve_motors(design), limits)
    summary["limits"] = limits.to_dict()
    summary["feasibility"] = {j: v.to_dict() for j, v in verdicts.items()}
    c = summary["contact"]
    contact_line = (
        f"foot contact ({gait.kinematics} kinematics, torques from {gait.torques}): heel strike "
        f"{_signed_ms(c['heel_strike_error_ms'])}, toe-off {_signed_ms(c['toe_off_error_ms'])} vs the force "
        f"plate; in stance the foot's lowest point is at most {c['stance_max_foot_height_mm']:.1f} mm "
        f"above the floor, in contact {100 * c['stance_contact_fraction']:.0f} % of the time")
    summary["autonomy"] = summary["electrical"]["autonomy"]
    summary["lock_actuation"] = summary["electrical"]["lock_actuation"]
    tables = [format_replay_table(summary) + "\n" + contact_line, format_energy_table(electrical),
              format_verdicts(verdicts),
              format_autonomy_table(summary["autonomy"], summary["lock_actuation"])]
    if not args.no_fallback:
        summary["passive_fallback"] = passive_fallback(design, gait, timestep=args.timestep).to_dict()
        tables.append(format_fallback_table(summary["passive_fallback"]))
    print("\n\n".join(tables))
    if args.out is not None:
        trace.save(args.out, extra=trace_extra(electrical))
        print(f"trace written to {args.out}")
    if args.json is not None:
        atomic_write_text(args.json, json.dumps(summary, indent=2))
        print(f"summary written to {args.json}")
    if args.rrd is not None:
        record = recorder()
        record(args.rrd, trace, design=design, gait=gait, electrical=electrical, spawn=args.spawn,
               connect=args.connect)
        print(f"recording written to {args.rrd}")
    return 0


