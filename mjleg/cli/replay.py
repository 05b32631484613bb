"""``mjleg replay``: simulate a design on a gait to the periodic state and summarise it."""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

import numpy as np

from mjleg.cli.config_flags import add_config_args, add_limits_args, apply_limit_flags, resolve_config
from mjleg.cli.design_flags import add_design_args
from mjleg.cli.gait_flags import GAIT_FORMAT_HELP, add_activities_arg, add_gait_args, gait_provenance
from mjleg.cli.output_flags import (
    add_strides_arg,
    check_screenshot_flag,
    claimed_outputs,
    inputs_of,
    output_file,
    recorder,
    screenshot_recording,
)
from mjleg.cli.power_args import add_power_args


def add_parser(sub: Any) -> None:
    """Register ``mjleg replay`` on the subparsers ``sub``."""
    p = sub.add_parser("replay", help="simulate a design on a gait to the periodic state and summarise it",
                       description="Simulate a design on a gait to the periodic state and summarise it.",
                       epilog=GAIT_FORMAT_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_design_args(p)
    add_config_args(p)
    add_gait_args(p)
    add_limits_args(p, relax=True)
    p.add_argument("--out", type=output_file, default=None, help="write the trace (.npz) here")
    p.add_argument("--csv", type=output_file, default=None,
                   help="write the stride's trace as CSV here: one row per sample, the unit in every column "
                        "name (angles in deg): kinematics, torques, lock states, contacts, and each joint's "
                        "motor current, voltage, electrical power and winding temperature and the supply's "
                        "battery current and bus voltage (with transfer)")
    p.add_argument("--json", type=output_file, default=None, help="write the summary as JSON here")
    p.add_argument("--rrd", type=output_file, default=None, help="write a Rerun recording (.rrd) here")
    add_strides_arg(p)
    p.add_argument("--spawn", action="store_true",
                   help="with --rrd: also spawn a Rerun viewer and stream the recording to it "
                        "(needs a display)")
    p.add_argument("--connect", default=None, metavar="URL",
                   help="with --rrd: also stream to a running Rerun viewer, e.g. rerun+http://127.0.0.1:9876/proxy")
    p.add_argument("--no-fallback", action="store_true",
                   help="skip the passive-fallback rollouts (drivers off, open and shorted winding)")
    add_power_args(p)
    add_activities_arg(p)
    p.set_defaults(func=run)


#: Legend of the abbreviations in the replay output (printed under the tables).
ABBREVIATIONS = """\
Abbreviations:
  E_elec   electrical energy drawn by the motor per stride (negative: regenerated) [J]
  E_mech   mechanical energy at the motor shaft per stride [J];  W_joint  net joint work of the gait [J]
  p_e      motor electrical power [W];  tau  motor torque (RMS in mN·m);  w  motor speed [rad/s]
  u        motor terminal voltage [V];  eta_g  gearhead efficiency, at the ratio the drivetrain line names [-]
  eta_s    ball-screw efficiency [-];  T_w  winding temperature, peak over the stride / allowed maximum [°C]
  G_cap    boost-converter gain u_bus/u_cap [-];  u_batt  battery voltage [V];  u_ft  diode forward drop [V]
  R_s      supply wiring resistance [ohm];  C  ultracapacitor capacitance [F];  u_cap  capacitor voltage [V]
  E_batt   energy drawn from the battery per stride [J];  i_batt  battery current [A]
  dumped   regenerated energy burnt in the brake resistors (no transfer) [J]
  strides  strides integrated until the capacitor voltage repeats;  drift  its change over the last stride [V]
  eff      net joint work / battery energy [%];  gamma k/a  peak driver gain |u_mot|/u_bus, knee/ankle [-]
           (> 1: the driver cannot make the motor voltage from the bus)"""


def replay_summary(trace: Any) -> dict[str, Any]:
    """Per-joint summary of a stride: peak/RMS actuator torque (MuJoCo's lossless motor-shaft force; the lossy
    motor torque the RMS-torque limit bounds is the electrical summary's ``rms_lossy_motor_torque``), peak
    speed, torque-delivery error, locks."""
    out: dict[str, Any] = {"period_s": trace.period, "strides_run": trace.strides_run,
                           "periodicity_residual_Nm": trace.periodicity_residual, "joints": {}}
    out["joints_simulated"] = [j for j in ("knee", "ankle") if getattr(trace, j) is not None]
    for name in out["joints_simulated"]:
        jt = trace.joint(name)
        peak_gait = float(np.max(np.abs(jt.gait_torque)))
        out["joints"][name] = {
            "peak_actuator_torque_lossless_Nm": float(np.max(np.abs(jt.motor_torque))),
            "rms_actuator_torque_lossless_Nm": float(np.sqrt(np.mean(jt.motor_torque**2))),
            "peak_motor_speed_rad_s": float(np.max(np.abs(jt.motor_speed))),
            "peak_gait_torque_Nm": peak_gait,
            "torque_error_rms_Nm": jt.torque_error_rms,
            "torque_error_rms_percent_of_peak": percent_of_peak(jt.torque_error_rms, peak_gait),
            "tracking_error_rms_deg": math.degrees(jt.tracking_error_rms),
            "peak_parallel_torque_Nm": float(np.max(np.abs(jt.parallel_torque))),
            "peak_limit_torque_Nm": float(np.max(np.abs(jt.limit_torque))),
            "config": trace.meta.get("design", {}).get(name, {}).get("config"),
            "lock_events": [
                {"percent_stride": 100.0 * e.time / trace.period, "time_s": e.time, "from": e.source,
                 "to": e.target, "cause": e.cause, "load_Nm": e.load, "angle_deg": math.degrees(e.angle)}
                for e in trace.events if e.joint == name
            ],
        }
    return out


def percent_of_peak(value: float, peak: float) -> float | None:
    """``value`` as a percentage of the peak gait torque ``peak`` [%], ``None`` for an unloaded joint (peak
    below :data:`mjleg.electrical.feasibility.MIN_GAIT_TORQUE_NM`, nothing to divide by)."""
    from mjleg.electrical.feasibility import MIN_GAIT_TORQUE_NM

    return None if peak < MIN_GAIT_TORQUE_NM else 100.0 * value / peak


def _cell(fmt: str, value: Any) -> str:  # noqa: ANN401 - a number or None
    return "n/a" if value is None else fmt.format(value)


def format_replay_table(summary: dict[str, Any]) -> str:
    """Plain-text table of :func:`replay_summary`."""
    rows = [
        ("peak actuator torque, lossless [N·m]", "peak_actuator_torque_lossless_Nm", "{:.4f}"),
        ("RMS actuator torque, lossless [N·m]", "rms_actuator_torque_lossless_Nm", "{:.4f}"),
        ("peak motor speed [rad/s]", "peak_motor_speed_rad_s", "{:.0f}"),
        ("peak gait torque [N·m]", "peak_gait_torque_Nm", "{:.1f}"),
        ("torque delivery error RMS [% of peak]", "torque_error_rms_percent_of_peak", "{:.3f}"),
        ("joint tracking error RMS [deg]", "tracking_error_rms_deg", "{:.2g}"),
        ("peak parallel-spring torque [N·m]", "peak_parallel_torque_Nm", "{:.1f}"),
        ("peak knee-stop torque [N·m]", "peak_limit_torque_Nm", "{:.1f}"),
    ]
    j = summary["joints"]
    names = list(j)
    lines = [f"{'':40s}" + "".join(f"{n:>12s}" for n in names)]
    for label, key, fmt in rows:
        lines.append(f"{label:40s}" + "".join(f"{_cell(fmt, j[n][key]):>12s}" for n in names))
    lines.append("")
    lines.append("lock transitions (% of stride):")
    for name in names:
        evs = j[name]["lock_events"]
        if not evs:
            lockable = j[name].get("config") == "lps"
            lines.append(f"  {name}: " + ("none (the lock did not switch during the stride)" if lockable
                                          else "none (no lockable spring)"))
        for e in evs:
            lines.append(f"  {name:5s} {e['percent_stride']:6.1f} %  {e['from']:>6s} -> {e['to']:<6s} "
                         f"at {e['angle_deg']:6.1f} deg, load {e['load_Nm']:.2f} N·m ({e['cause']})")
    lines.append(f"strides simulated: {summary['strides_run']}, periodicity residual "
                 f"{summary['periodicity_residual_Nm']:.2e} N·m")
    return "\n".join(lines)


def _signed_ms(value: float | None) -> str:
    return "not detected" if value is None else f"{value:+.0f} ms"


def _contact_line(gait: Any, c: dict[str, Any]) -> str:  # noqa: ANN401 - mjleg.sim.gait.Gait
    return (
        f"foot contact ({gait.kinematics} kinematics, torques from {gait.torques}): heel strike "
        f"{_signed_ms(c['heel_strike_error_ms'])}, toe-off {_signed_ms(c['toe_off_error_ms'])} vs the force "
        f"plate; in stance the foot's lowest point is at most {c['stance_max_foot_height_mm']:.1f} mm "
        f"above the floor, in contact {100 * c['stance_contact_fraction']:.0f} % of the time"
        " (--rrd draws the gap; docs/viz.md, 'The foot and the floor')")


def gait_line(gait: Any) -> str:  # noqa: ANN401 - mjleg.sim.gait.Gait
    """One line saying which gait is simulated: source, joints, stride period and where it came from."""
    line = (f"gait: {gait.source}: {' + '.join(gait.joints)}, stride period {gait.period:.3f} s "
            f"({gait.period_source}), moments scaled to {gait.subject_mass_kg:g} kg")
    o = gait.origin
    if o is None:
        return line
    return (f"{line}\n  {o.layout} data: mean of {o.cycles} cycle(s) of {', '.join(o.subjects)}; stance "
            f"from {o.toe_off_source}" + "".join(f"; {n}" for n in o.notes))


def _contact(gait: Any, trace: Any) -> tuple[dict[str, Any] | None, str | None]:  # noqa: ANN401
    """The MuJoCo contact against the data's stance (``summary["contact"]``), or ``None`` and a note saying
    what the gait lacks for the comparison (``summary["contact_note"]``)."""
    from mjleg.checks.foot_events import contact_note, contact_summary
    from mjleg.sim.rollout import ContactSchedule

    note = contact_note(gait)
    if note is not None:
        return None, note
    contacts = ContactSchedule(time=trace.time, heel=trace.heel_contact, toe=trace.toe_contact)
    return contact_summary(contacts, gait), None


def _passive_fallback(args: argparse.Namespace, design: Any, gait: Any,  # noqa: ANN401
                      config: Any) -> tuple[dict[str, Any] | None, str]:  # noqa: ANN401
    """The ``passive_fallback`` summary and its table, or ``None`` and a note saying why it was skipped
    (``--no-fallback``; a one-joint gait: the fallback rollouts drive both joints)."""
    if args.no_fallback:
        return None, "Passive fallback: skipped (--no-fallback)."
    if tuple(gait.joints) != ("knee", "ankle"):
        return None, (f"Passive fallback: skipped, the gait has {list(gait.joints)} only (the drivers-off "
                      "rollouts need both joints' kinematics and torques).")
    from mjleg.sim.fallback import format_fallback_table, passive_fallback

    fallback = passive_fallback(design, gait, timestep=config.rollout.timestep,
                                catalogue=config.catalogue()).to_dict()
    return fallback, format_fallback_table(fallback)


def run(args: argparse.Namespace) -> int:
    check_screenshot_flag(args)
    with claimed_outputs({"--out": args.out, "--csv": args.csv, "--json": args.json, "--rrd": args.rrd,
                          "--screenshot": args.screenshot}, inputs=inputs_of(args)):
        return _run(args)


def evaluate_gait(args: argparse.Namespace, config: Any, gait: Any,  # noqa: ANN401
                  ) -> tuple[dict[str, Any], list[str], Any, Any]:  # noqa: ANN401
    """The design of ``config`` on ``gait``: the replay summary (stride, contact, electrical figures,
    verdicts, autonomy), its tables, the trace and the electrical results."""
    from mjleg.cli.power_args import power_options
    from mjleg.electrical.autonomy import format_autonomy_table
    from mjleg.electrical.energy import DEFAULT_STAGES, format_energy_table, run_electrical, summary_dict
    from mjleg.electrical.feasibility import design_feasibility, format_verdicts
    from mjleg.electrical.pipeline import resolve_motors
    from mjleg.electrical.validity import engagement_flags, stride_flags, validity_dict, validity_flags
    from mjleg.sim.rollout import simulate_design

    design = config.design
    catalogue = config.catalogue()
    trace = simulate_design(design, gait, timestep=config.rollout.timestep,
                            settings=config.rollout_settings(),
                            catalogue=catalogue)
    summary = replay_summary(trace)
    summary["gait"] = gait_provenance(gait)
    lines = [gait_line(gait), format_replay_table(summary)]
    summary["contact"], summary["contact_note"] = _contact(gait, trace)
    lines.append(f"foot contact: not compared: {summary['contact_note']}" if summary["contact"] is None
                 else _contact_line(gait, summary["contact"]))
    limits = config.limit_set()
    options = {**config.electrical_options().for_stages(DEFAULT_STAGES), **power_options(args)}
    electrical = run_electrical(trace, design, options=options, motors=catalogue)
    flags = engagement_flags(design, gait) + stride_flags(trace) + validity_flags(electrical)
    summary["electrical"] = summary_dict(electrical, flags=flags)
    summary["validity"] = validity_dict(flags)
    verdicts = design_feasibility(trace, summary["electrical"], resolve_motors(design, catalogue), limits)
    summary["limits"] = limits.to_dict()
    summary["feasibility"] = {j: v.to_dict() for j, v in verdicts.items()}
    summary["autonomy"] = summary["electrical"]["autonomy"]
    summary["lock_actuation"] = summary["electrical"]["lock_actuation"]
    tables = ["\n".join(lines), format_energy_table(electrical, flags=flags), format_verdicts(verdicts),
              format_autonomy_table(summary["autonomy"], summary["lock_actuation"])]
    return summary, tables, trace, electrical


def _run(args: argparse.Namespace) -> int:
    from mjleg.config import provenance
    from mjleg.electrical.energy import csv_series, trace_extra
    from mjleg.files import atomic_write_text

    config = apply_limit_flags(resolve_config(args, "replay"), args)
    if args.activities is not None:
        from mjleg.cli.activities import replay_day

        return replay_day(args, config, evaluate_gait)
    gait = config.load_gait()
    design = config.design
    catalogue = config.catalogue()
    summary, tables, trace, electrical = evaluate_gait(args, config, gait)
    summary["passive_fallback"], note = _passive_fallback(args, design, gait, config)
    tables.append(note)
    summary.update(provenance(config))
    written = []  # the files first: a stdout that fails later loses no result
    if args.out is not None:
        trace.save(args.out, extra=trace_extra(electrical))
        written.append(f"trace written to {args.out}")
    if args.csv is not None:
        from mjleg.sim.trace_csv import trace_csv

        atomic_write_text(args.csv, trace_csv(trace, extra=csv_series(electrical)))
        written.append(f"trace written to {args.csv} ({trace.time.size} rows, one per sample)")
    if args.json is not None:
        atomic_write_text(args.json, json.dumps(summary, indent=2))
        written.append(f"summary written to {args.json}")
    print("\n\n".join(tables) + "\n\n" + ABBREVIATIONS)
    for line in written:
        print(line)
    if args.rrd is not None:
        record = recorder(gait, catalogue)
        record(args.rrd, trace, design=design, gait=gait, electrical=electrical, spawn=args.spawn,
               connect=args.connect, strides=args.strides, active_tab=args.tab)
        print(f"recording written to {args.rrd}")
        screenshot_recording(args)
    return 0


