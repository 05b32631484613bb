"""``mjleg gait check FILE``: validate a gait file and print what was understood from it."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from mjleg.cli.gait_flags import GAIT_FORMAT_HELP
from mjleg.cli.output_flags import claimed_outputs, inputs_of, output_file


def add_parser(sub: Any) -> None:
    """Register ``mjleg gait check`` on the subparsers ``sub``."""
    p = sub.add_parser("gait", help="gait files: check one and print what was understood")
    actions = p.add_subparsers(dest="action", required=True)
    check = actions.add_parser(
        "check",
        help="validate a stride CSV and print its joints, period, mass, ranges, net work, peak moments "
        "and the detected foot events",
        epilog=GAIT_FORMAT_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    check.add_argument("file", type=Path, help="stride CSV")
    check.add_argument("--mass", type=float, default=75.0, help="subject mass to scale to [kg] (default 75)")
    check.add_argument(
        "--period",
        type=float,
        default=None,
        help="stride period [s] (default: the file's '# period_s' line, else its time_s span; as replay)",
    )
    check.add_argument("--data-mass", type=float, default=None, help="mass of the file's subject [kg]")
    check.add_argument(
        "--cutoff", type=float, default=0.0, help="low-pass cut-off [Hz] (default 0: the data as given)"
    )
    check.add_argument("--json", type=output_file, default=None, help="also write the findings as JSON here")
    check.set_defaults(func=run_check)


def gait_findings(gait: Any, contacts: Any | None) -> dict[str, Any]:  # noqa: ANN401 - Gait, ContactSchedule
    """What :func:`run_check` prints, as a JSON-able dictionary (SI units; angles also in degrees)."""
    t = np.linspace(0.0, gait.period, 2000, endpoint=False)
    s = gait.sample(t)
    joints = {}
    for j in gait.joints:
        angle, torque = s.angle(j), s.torque(j)
        joints[j] = {
            "angle_range_deg": [math.degrees(float(angle.min())), math.degrees(float(angle.max()))],
            "net_work_J": gait.net_work(j),
            "peak_positive_torque_Nm": float(torque.max()),
            "peak_negative_torque_Nm": float(torque.min()),
            "peak_power_W": float(np.max(np.abs(torque * s.velocity(j)))),
        }
    events: dict[str, Any] = {
        "data_toe_off_percent": None
        if gait.events.toe_off is None
        else 100.0 * gait.events.toe_off / gait.period
    }
    if contacts is not None:
        for name, flags in (("heel", contacts.heel), ("toe", contacts.toe)):
            on = np.asarray(flags, dtype=bool)
            events[f"simulated_{name}_contact_percent"] = 100.0 * float(np.mean(on))
            off = np.flatnonzero(on[:-1] & ~on[1:])
            events[f"simulated_{name}_off_percent"] = (
                100.0 * float(contacts.time[off[0] + 1]) / gait.period if off.size else None
            )
    return {
        "source": gait.source,
        "joints_present": list(gait.joints),
        "held_fixed": list(gait.standins),
        "contact_from": (
            "kinematics (MuJoCo collision)" if gait.kinematic_contact else "stance phase (toe-off)"
        ),
        "period_s": gait.period,
        "period_source": gait.period_source,
        "subject_mass_kg": gait.subject_mass_kg,
        "cutoff_hz": gait.cutoff_hz,
        "stride_length_m": gait.stride_length,
        "joints": joints,
        "events": events,
    }


def format_findings(f: dict[str, Any]) -> str:
    lines = [
        f"{f['source']}: a valid stride",
        f"  joints: {', '.join(f['joints_present'])}",
        f"  period {f['period_s']:.3f} s ({f['period_source']}), moments scaled to "
        f"{f['subject_mass_kg']:g} kg, filter "
        f"{'none' if f['cutoff_hz'] is None else str(f['cutoff_hz']) + ' Hz'}, stride length "
        f"{f['stride_length_m']:.2f} m",
    ]
    if f["held_fixed"]:
        lines.append(f"  not in the file (held fixed): {', '.join(f['held_fixed'])}")
    j = f["joints"]
    lines.append(f"  {'':34s}" + "".join(f"{n:>12s}" for n in j))
    rows = [
        ("angle range [deg]", lambda d: f"{d['angle_range_deg'][0]:.1f}..{d['angle_range_deg'][1]:.1f}"),
        ("net work per stride [J]", lambda d: f"{d['net_work_J']:+.2f}"),
        ("peak torque along +angle [N·m]", lambda d: f"{d['peak_positive_torque_Nm']:.1f}"),
        ("peak torque along -angle [N·m]", lambda d: f"{d['peak_negative_torque_Nm']:.1f}"),
        ("peak |power| [W]", lambda d: f"{d['peak_power_W']:.0f}"),
    ]
    for label, fmt in rows:
        lines.append(f"  {label:34s}" + "".join(f"{fmt(d):>12s}" for d in j.values()))
    e = f["events"]
    to = e["data_toe_off_percent"]
    lines.append(
        f"  events: heel contact 0 % (by definition), toe-off in the data "
        f"{'not given' if to is None else f'{to:.1f} %'}"
    )
    if "simulated_toe_off_percent" in e:
        sim = e["simulated_toe_off_percent"]
        lines.append(
            f"  foot contact from the {f['contact_from']}: heel on "
            f"{e['simulated_heel_contact_percent']:.0f} % of the stride, "
            f"toe off at {'-' if sim is None else f'{sim:.1f} %'}"
        )
    lines.append(
        "  signs: angles knee flexion / ankle dorsiflexion positive; torque along the positive angle "
        "(minus the extensor / plantarflexor moment)"
    )
    return "\n".join(lines)


def run_check(args: argparse.Namespace) -> int:
    with claimed_outputs({"--json": args.json}, inputs=inputs_of(args)):
        return _run_check(args)


def _run_check(args: argparse.Namespace) -> int:
    from mjleg.datasets import open_gait_source
    from mjleg.files import atomic_write_text
    from mjleg.sim.gait import load_gait
    from mjleg.sim.rollout import contact_schedule

    gait = load_gait(
        open_gait_source(args.file),
        subject_mass_kg=args.mass,
        period_s=args.period,
        data_mass_kg=args.data_mass,
        cutoff_hz=None if args.cutoff == 0 else args.cutoff,
    )
    findings = gait_findings(gait, contact_schedule(gait))
    print(format_findings(findings))
    if args.json is not None:
        atomic_write_text(args.json, json.dumps(findings, indent=2, allow_nan=False))
        print(f"findings written to {args.json}")
    return 0
