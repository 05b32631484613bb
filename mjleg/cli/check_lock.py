"""``mjleg check-lock``: the overcenter lock's timing against the foot contact (exit 1 if a criterion
fails)."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from typing import Any

from mjleg.cli.config_flags import add_config_args, add_limits_args, apply_limit_flags, resolve_config
from mjleg.cli.design_flags import add_design_args, parse_value
from mjleg.cli.gait_flags import add_gait_args
from mjleg.cli.output_flags import (
    add_strides_arg,
    check_screenshot_flag,
    claimed_outputs,
    inputs_of,
    output_file,
    recorder,
    screenshot_recording,
)
from mjleg.errors import MjlegError


def add_parser(sub: Any) -> None:
    """Register ``mjleg check-lock`` on the subparsers ``sub``."""
    p = sub.add_parser("check-lock", help="check the overcenter lock's timing against the foot contact; "
                                          "exit 1 if a criterion fails")
    add_design_args(p)
    add_config_args(p)
    add_gait_args(p, kinematics="segments")
    add_limits_args(p, relax=True)
    p.add_argument("--json", type=output_file, default=None, help="write the report as JSON here")
    p.add_argument("--rrd", type=output_file, default=None,
                   help="write a Rerun recording of the checked stride here, with the verdict, the "
                        "criteria and the gait data's own contact events as markers")
    add_strides_arg(p)
    p.add_argument("--shift-ms", type=float, default=10.0,
                   help="rerun with the heel-contact signal advanced and delayed by this [ms] "
                        "(default 10; 0: off)")
    p.add_argument("--threshold", dest="thresholds", action="append", default=[], metavar="NAME=VALUE",
                   help="override a criterion threshold, e.g. --threshold unload_threshold=2 (repeatable; "
                        "see docs/check-lock.md)")
    p.set_defaults(func=run)


def _parse_thresholds(items: Sequence[str]) -> dict[str, Any]:
    """``NAME=VALUE`` pairs of :class:`mjleg.checks.lock_timing.CheckLockSettings` fields."""
    import dataclasses

    from mjleg.checks.lock_timing import CheckLockSettings

    fields = {f.name for f in dataclasses.fields(CheckLockSettings)}
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or key not in fields:
            raise MjlegError(f"--threshold {item!r}: expected NAME=VALUE with NAME one of {sorted(fields)}")
        out[key] = parse_value(value)
    return out


def run(args: argparse.Namespace) -> int:
    check_screenshot_flag(args)
    with claimed_outputs({"--json": args.json, "--rrd": args.rrd, "--screenshot": args.screenshot},
                         inputs=inputs_of(args)):
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    from mjleg.checks.lock_timing import CheckLockSettings, check_lock, format_report, report_dict
    from mjleg.config import provenance
    from mjleg.files import atomic_write_text

    config = apply_limit_flags(resolve_config(args, "check-lock"), args)
    gait = config.load_gait()
    from mjleg.checks.foot_events import force_plate_note

    missing = force_plate_note(gait)
    if missing is not None:  # the lock is judged against the data's heel contact and toe-off
        raise MjlegError(f"mjleg check-lock: {missing}")
    design = config.design
    try:
        settings = CheckLockSettings(**_parse_thresholds(args.thresholds))
    except TypeError as exc:
        raise MjlegError(f"--threshold: {exc}") from None
    from mjleg.electrical.validity import engagement_flags

    engagement_flags(design, gait)  # warns naming the gait's range of motion
    shifts = () if args.shift_ms == 0 else (-abs(args.shift_ms), abs(args.shift_ms))
    report = check_lock(design, gait, settings=settings, shifts_ms=shifts, timestep=config.rollout.timestep,
                        rollout_settings=config.rollout_settings(), motors=config.catalogue(),
                        electrical_options=config.electrical_options(), limits=config.limit_set())
    print(format_report(report))
    if args.json is not None:
        payload = {**report_dict(report), **provenance(config),
                   "check_lock_settings": {k: v for k, v in vars(settings).items()},
                   "shifts_ms": list(shifts)}
        atomic_write_text(args.json, json.dumps(payload, indent=2, allow_nan=False))
        print(f"report written to {args.json}")
    if args.rrd is not None:
        from mjleg.checks.lock_timing import rerun_check_markdown, rerun_entries, rerun_markers

        record = recorder(gait, config.catalogue())
        record(args.rrd, report.trace, design=design, gait=gait, notes=rerun_entries(report),
               markers=rerun_markers(report), check_markdown=rerun_check_markdown(report),
               title=f"mjleg check-lock ({'PASS' if report.passed else 'FAIL'})", strides=args.strides,
               active_tab=args.tab)
        print(f"recording written to {args.rrd}")
        screenshot_recording(args)
    return 0 if report.passed else 1
