"""``mjleg validate-dynamics``: inverse dynamics with Winter's anthropometrics against his tabulated moments,
and what the prosthesis's own segments change (exit 1 if a joint misses the tolerance)."""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np

from mjleg.cli.config_flags import add_motor_args, motor_catalogue
from mjleg.cli.design_flags import add_design_args, load_design_from_args
from mjleg.cli.output_flags import claimed_outputs, inputs_of, output_file

#: RMS error a joint may have, in % of its tabulated peak moment.
TOLERANCE_PERCENT = 3.0


def add_parser(sub: Any) -> None:
    """Register ``mjleg validate-dynamics`` on the subparsers ``sub``."""
    p = sub.add_parser(
        "validate-dynamics",
        help="check MuJoCo inverse dynamics with Winter's segments against his tabulated moments; "
        "compare the prosthesis's own segments",
    )
    add_design_args(p, config=False)
    add_motor_args(p)
    p.add_argument("--json", type=output_file, default=None, help="write the figures as JSON here")
    p.set_defaults(func=run)


def _stance_swing_peaks(torque: np.ndarray, time: np.ndarray, toe_off: float) -> tuple[float, float]:
    stance = time < toe_off
    return float(np.max(np.abs(torque[stance]))), float(np.max(np.abs(torque[~stance])))


def prosthesis_comparison(design: Any, motors: dict[str, Any]) -> dict[str, Any]:
    """Peak stance/swing torques of the prosthesis's inverse dynamics vs Winter's segments (both at the
    paper's 75 kg and 1.06 s, segment kinematics) and the change [%]; ``motors``: ``{joint: Motor}`` of
    ``design``."""
    from mjleg.sim.dynamics import inverse_dynamics, prosthesis_segments, winter_segments
    from mjleg.sim.kinematics import GROUNDED_FOOT, load_stride
    from mjleg.sim.model import JOINTS

    gait = load_stride(None, kinematics="segments", torques="dynamics")
    t = np.arange(1000) * gait.period / 1000
    toe_off = gait.events.toe_off or gait.period
    own = inverse_dynamics(gait, t, geometry=GROUNDED_FOOT, motors=motors)
    anthropometric = inverse_dynamics(
        gait,
        t,
        geometry=GROUNDED_FOOT,
        motors=motors,
        segments=winter_segments(gait.subject_mass_kg, GROUNDED_FOOT),
    )
    segs = prosthesis_segments(GROUNDED_FOOT, motors)
    out: dict[str, Any] = {
        "subject_mass_kg": gait.subject_mass_kg,
        "period_s": gait.period,
        "prosthesis_segments": {
            k: {"mass_kg": v.mass, "com_m": list(v.com), "inertia_kg_m2": v.inertia} for k, v in segs.items()
        },
        "winter_segments": {
            k: {"mass_kg": v.mass, "com_m": list(v.com), "inertia_kg_m2": v.inertia}
            for k, v in winter_segments(gait.subject_mass_kg, GROUNDED_FOOT).items()
        },
        "joints": {},
    }
    for j in JOINTS:
        st_p, sw_p = _stance_swing_peaks(own.torque(j), t, toe_off)
        st_w, sw_w = _stance_swing_peaks(anthropometric.torque(j), t, toe_off)
        out["joints"][j] = {
            "stance_peak_Nm": st_p,
            "swing_peak_Nm": sw_p,
            "stance_peak_winter_segments_Nm": st_w,
            "swing_peak_winter_segments_Nm": sw_w,
            "stance_peak_change_percent": 100.0 * (st_p - st_w) / st_w,
            "swing_peak_change_percent": 100.0 * (sw_p - sw_w) / sw_w,
        }
    return out


def run(args: argparse.Namespace) -> int:
    # checked and locked before the inverse dynamics
    with claimed_outputs({"--json": args.json}, inputs=inputs_of(args)):
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    from mjleg.electrical.pipeline import resolve_motors
    from mjleg.files import atomic_write_text
    from mjleg.sim.dynamics import validate
    from mjleg.sim.kinematics import GROUNDED_FOOT
    from mjleg.sim.model import JOINTS

    design = load_design_from_args(args)
    motors = resolve_motors(design, motor_catalogue(args))
    result = validate(geometry=GROUNDED_FOOT, motors=motors)
    comparison = prosthesis_comparison(design, motors)
    passed = all(a.rms_error_percent_of_peak <= TOLERANCE_PERCENT for a in result.joints.values())
    lines = [
        f"Inverse dynamics (MuJoCo mj_inverse) with Winter's anthropometrics (Table 4.1, "
        f"{result.body_mass_kg:g} kg) vs Winter's tabulated moments, {result.frames.size} frames",
        f"{'':30s}{'RMS % of peak':>15s}{'max % of peak':>15s}{'peak N·m':>10s}",
    ]
    for label, table in (("marker chain", result.joints), ("rigid segment chain", result.rigid_chain)):
        for j in JOINTS:
            a = table[j]
            lines.append(
                f"{label + ' ' + j:30s}{a.rms_error_percent_of_peak:15.2f}"
                f"{a.max_error_percent_of_peak:15.2f}{a.peak_Nm:10.1f}"
            )
    lines.append("")
    lines.append(
        f"Prosthesis segments vs Winter's, {comparison['subject_mass_kg']:g} kg, "
        f"{comparison['period_s']:g} s "
        "(peak |torque|, N·m)"
    )
    for j in JOINTS:
        c = comparison["joints"][j]
        lines.append(
            f"  {j:5s} stance {c['stance_peak_Nm']:6.1f} vs {c['stance_peak_winter_segments_Nm']:6.1f} "
            f"({c['stance_peak_change_percent']:+.1f} %), swing {c['swing_peak_Nm']:6.1f} vs "
            f"{c['swing_peak_winter_segments_Nm']:6.1f} ({c['swing_peak_change_percent']:+.1f} %)"
        )
    verdict = "PASS" if passed else "FAIL"
    lines.append(
        f"{verdict}: marker-chain RMS error ≤ {TOLERANCE_PERCENT:g} % of peak at every joint"
        if passed
        else f"{verdict}: a joint's RMS error exceeds {TOLERANCE_PERCENT:g} % of its peak"
    )
    print("\n".join(lines))
    if args.json is not None:
        data = {
            "passed": passed,
            "tolerance_rms_percent_of_peak": TOLERANCE_PERCENT,
            "body_mass_kg": result.body_mass_kg,
            "frames": result.frames.tolist(),
            "joints": {
                j: {
                    "rms_error_percent_of_peak": a.rms_error_percent_of_peak,
                    "max_error_percent_of_peak": a.max_error_percent_of_peak,
                    "peak_Nm": a.peak_Nm,
                }
                for j, a in result.joints.items()
            },
            "rigid_chain": {
                j: {
                    "rms_error_percent_of_peak": a.rms_error_percent_of_peak,
                    "max_error_percent_of_peak": a.max_error_percent_of_peak,
                }
                for j, a in result.rigid_chain.items()
            },
            "prosthesis": comparison,
            "design": design.to_dict(),
        }
        atomic_write_text(args.json, json.dumps(data, indent=2, allow_nan=False))
        print(f"figures written to {args.json}")
    return 0 if passed else 1
