"""Command line: ``mjleg replay`` and the other subcommands.

Each subcommand is a ``_cmd_<name>(args) -> int`` function registered in :func:`build_parser`. Exit codes:
0 success, 1 a check failed (e.g. ``check-lock`` criteria), 2 bad input (a
:class:`~mjleg.errors.MjlegError`).
Only this module configures logging; the library logs through per-module loggers.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mjleg.errors import MjlegError

__all__ = ["main", "build_parser", "replay_summary", "format_replay_table"]

log = logging.getLogger("mjleg")


def _add_gait_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--gait", type=Path, default=None,
                   help="stride CSV (default: embedded Winter 2009 stride)")
    p.add_argument("--mass", type=float, default=75.0, help="subject mass [kg] (default 75)")
    p.add_argument("--period", type=float, default=1.06, help="stride period [s] (default 1.06)")
    p.add_argument("--data-mass", type=float, default=None, help="mass of the gait file's subject [kg]")
    p.add_argument("--cutoff", type=float, default=None,
                   help="low-pass cut-off [Hz] (default 8; 0 disables the filter)")
    p.add_argument("--timestep", type=float, default=1e-3, help="MuJoCo timestep [s] (default 0.001)")


def _add_design_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("design", nargs="?", type=Path, default=None,
                   help="design file (TOML or JSON with [knee] and [ankle] tables; "
                        "default: built-in LPS design)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="JOINT.FIELD=VALUE",
                   help="override one design parameter, e.g. --set ankle.series_stiffness=800 (repeatable)")


def _load_gait_from_args(args: argparse.Namespace):  # noqa: ANN202 - returns mjleg.sim.gait.Gait
    from mjleg.sim.gait import DEFAULT_CUTOFF_HZ, load_gait

    cutoff = DEFAULT_CUTOFF_HZ if args.cutoff is None else (None if args.cutoff == 0 else args.cutoff)
    return load_gait(args.gait, subject_mass_kg=args.mass, period_s=args.period, data_mass_kg=args.data_mass,
                     cutoff_hz=cutoff)


def _parse_value(text: str) -> Any:
    try:
        return json.loads(text)
    except ValueError:
        return text


def _load_design_from_args(args: argparse.Namespace):  # noqa: ANN202 - returns mjleg.params.LegDesign
    from mjleg.params import LegDesign, default_design, load_design

    design = default_design() if args.design is None else load_design(args.design)
    if args.overrides:
        data = design.to_dict()
        for item in args.overrides:
            key, sep, value = item.partition("=")
            joint, dot, field = key.partition(".")
            if not sep or not dot or joint not in data:
                raise MjlegError(f"--set {item!r}: expected JOINT.FIELD=VALUE with JOINT knee or ankle")
            if field not in data[joint] or field == "joint":
                raise MjlegError(f"--set {item!r}: unknown field {field!r}; allowed: "
                                 f"{sorted(k for k in data[joint] if k != 'joint')}")
            data[joint][field] = _parse_value(value)
        design = LegDesign.from_dict(data, source="--set")
    return design


def replay_summary(trace: Any) -> dict[str, Any]:
    """Per-joint summary of a stride: peak/RMS motor torque, peak speed, torque-delivery error, locks."""
    out: dict[str, Any] = {"period_s": trace.period, "strides_run": trace.strides_run,
                           "periodicity_residual_Nm": trace.periodicity_residual, "joints": {}}
    for name in ("knee", "ankle"):
        jt = trace.joint(name)
        peak_gait = float(np.max(np.abs(jt.gait_torque)))
        out["joints"][name] = {
            "peak_motor_torque_Nm": float(np.max(np.abs(jt.motor_torque))),
            "rms_motor_torque_Nm": float(np.sqrt(np.mean(jt.motor_torque**2))),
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
        ("peak motor torque [N·m]", "peak_motor_torque_Nm", "{:.4f}"),
        ("RMS motor torque [N·m]", "rms_motor_torque_Nm", "{:.4f}"),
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


def _cmd_replay(args: argparse.Namespace) -> int:
    from mjleg.files import atomic_write_text
    from mjleg.sim.rollout import simulate_design

    gait = _load_gait_from_args(args)
    design = _load_design_from_args(args)
    trace = simulate_design(design, gait, timestep=args.timestep)
    summary = replay_summary(trace)
    from mjleg.electrical.energy import format_energy_table, run_electrical, summary_dict, trace_extra

    electrical = run_electrical(trace, design)
    summary["electrical"] = summary_dict(electrical)
    print(format_replay_table(summary) + "\n\n" + format_energy_table(electrical))
    if args.out is not None:
        trace.save(args.out, extra=trace_extra(electrical))
        print(f"trace written to {args.out}")
    if args.json is not None:
        atomic_write_text(args.json, json.dumps(summary, indent=2))
        print(f"summary written to {args.json}")
    if args.rrd is not None:
        record = _recorder()
        record(args.rrd, trace, design=design, gait=gait, electrical=electrical, spawn=args.spawn,
               connect=args.connect)
        print(f"recording written to {args.rrd}")
    return 0


def _recorder() -> Any:
    """:func:`viz.recorder.record_stride`, or a clear error when the viz package or rerun-sdk is missing."""
    try:
        from viz.recorder import record_stride
    except ImportError as exc:
        raise MjlegError(f"--rrd needs the viz package and rerun-sdk ({exc})") from None
    return record_stride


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
        out[key] = _parse_value(value)
    return out


def _cmd_check_lock(args: argparse.Namespace) -> int:
    from mjleg.checks.lock_timing import CheckLockSettings, check_lock, format_report, report_dict
    from mjleg.files import atomic_write_text

    gait = _load_gait_from_args(args)
    design = _load_design_from_args(args)
    try:
        settings = CheckLockSettings(**_parse_thresholds(args.thresholds))
    except TypeError as exc:
        raise MjlegError(f"--threshold: {exc}") from None
    shifts = () if args.shift_ms == 0 else (-abs(args.shift_ms), abs(args.shift_ms))
    report = check_lock(design, gait, settings=settings, shifts_ms=shifts, timestep=args.timestep)
    print(format_report(report))
    if args.json is not None:
        atomic_write_text(args.json, json.dumps(report_dict(report), indent=2, allow_nan=False))
        print(f"report written to {args.json}")
    if args.rrd is not None:
        from mjleg.checks.lock_timing import rerun_entries

        record = _recorder()
        record(args.rrd, report.trace, design=design, gait=gait, notes=rerun_entries(report))
        print(f"recording written to {args.rrd}")
    return 0 if report.passed else 1


def _parse_relax(items: Sequence[str], flag: str) -> dict[str, list[float]]:
    """``NAME=F1[,F2...]`` pairs (constraint name and relaxation factors)."""
    out: dict[str, list[float]] = {}
    for item in items:
        key, sep, value = item.partition("=")
        try:
            factors = [float(v) for v in value.split(",")] if sep else []
        except ValueError:
            factors = []
        if not key or not factors:
            raise MjlegError(
                f"{flag} {item!r}: expected CONSTRAINT=FACTOR[,FACTOR...], e.g. rms_torque=1.2,1.4")
        out[key] = factors
    return out


def _optimise_stages(args: argparse.Namespace) -> list[dict[str, float]]:
    """Relaxations to try in order: the ``--relax`` set, then each ``--relax-if-infeasible`` step on top."""
    base = {k: v[-1] for k, v in _parse_relax(args.relax, "--relax").items()}
    steps = _parse_relax(args.relax_if_infeasible, "--relax-if-infeasible")
    stages = [base]
    for i in range(max((len(v) for v in steps.values()), default=0)):
        stages.append({**base, **{k: v[min(i, len(v) - 1)] for k, v in steps.items()}})
    return stages


def format_optimisation(result: Any) -> str:
    """Plain-text summary of an :class:`~mjleg.search.optimise.OptimisationResult`."""
    p = result.problem
    lines = [f"{p.joint} {p.space.config.value} with {p.space.motor}: {result.message}",
             f"  cost {result.cost:.6g} (objective {result.objective:.6g} = {p.energy_weight:g}/J x E "
             f"+ {p.power_weight:g}/W x P_peak)", "  parameters:"]
    for par in p.space.parameters:
        lines.append(f"    {par.name:20s} {result.parameters[par.name]:12.5g} {par.unit:8s} "
                     f"bounds [{par.low:g}, {par.high:g}]")
    m = result.metrics
    lines.append(f"  electrical energy {m['electrical_energy']:.3f} J/stride, peak electrical power "
                 f"{m['peak_electrical_power']:.1f} W, joint work {m['joint_work']:.2f} J")
    lines.append("  constraints:              value        limit       margin")
    for c in result.constraints:
        relax = f"  (limit x{c.relaxation:g})" if c.relaxation != 1.0 else ""
        lines.append(f"    {c.name:20s} {c.value:12.5g} {c.limit:12.5g} {c.margin:12.5g} {c.unit:6s} "
                     f"{'ok' if c.satisfied else 'VIOLATED'}{relax}")
    return "\n".join(lines)


def _cmd_optimize(args: argparse.Namespace) -> int:
    from mjleg.search.optimise import PSOSettings, make_problem, optimise, parse_bound

    gait = _load_gait_from_args(args)
    bounds = dict(parse_bound(b) for b in args.bounds)
    settings = PSOSettings(swarm_size=args.swarm, iterations=args.iterations, seed=args.seed)
    default_out = f"optimise-{args.joint}-{args.config}-{args.motor}.json"
    out = Path(args.out) if args.out is not None else Path(default_out)
    log_path = Path(args.log) if args.log is not None else out.with_name(out.name + ".log.jsonl")
    stages = _optimise_stages(args)
    problems = [make_problem(args.joint, args.config, args.motor, bounds=bounds,
                             energy_weight=args.energy_weight, power_weight=args.power_weight,
                             supply_voltage=args.supply_voltage, relax=relax, timestep=args.timestep)
                for relax in stages]
    result = None
    for i, problem in enumerate(problems):
        suffix = "" if i == 0 else f".relax{i}"
        ckpt = (Path(args.checkpoint) if args.checkpoint is not None
                else out.with_name(out.name + ".ckpt.npz"))
        ckpt = ckpt.with_name(ckpt.name.replace(".npz", f"{suffix}.npz")) if suffix else ckpt
        logp = log_path.with_name(log_path.name + suffix) if suffix else log_path
        bar = None
        if not args.no_progress:
            from tqdm import tqdm

            bar = tqdm(total=settings.iterations, desc=f"{args.joint} {args.config} {args.motor}{suffix}",
                       unit="it", dynamic_ncols=True)

        def progress(rec: Any, bar: Any = bar) -> None:
            if bar is not None:
                bar.n = rec.iteration
                bar.set_postfix(best=f"{rec.best_cost:.4g}", feasible=f"{100 * rec.feasible_fraction:.0f}%")
                bar.refresh()

        try:
            result = optimise(problem, gait, settings=settings, workers=args.workers, checkpoint=ckpt,
                              resume=args.resume, log_path=logp, on_iteration=progress)
        except KeyboardInterrupt:
            if bar is not None:
                bar.close()
            print(f"mjleg: interrupted; checkpoint {ckpt} kept, rerun the same command with --resume",
                  file=sys.stderr)
            return 130
        if bar is not None:
            bar.close()
        if result.feasible or i == len(problems) - 1:
            break
        print(f"{result.message}\n  retrying with relaxation {problems[i + 1].relax}")
    assert result is not None
    print(format_optimisation(result))
    result.write_json(out)
    print(f"result written to {out} (log {logp}, checkpoint {ckpt})")
    return 0 if result.feasible else 1


def _cmd_study(args: argparse.Namespace) -> int:
    from mjleg.search.study import StudySettings, quick_settings, run_study
    from mjleg.search.study_report import write_report

    gait = _load_gait_from_args(args)
    over: dict[str, Any] = {"workers": args.workers, "seed": args.seed}
    for key in ("swarm", "iterations"):
        if getattr(args, key) is not None:
            over["swarm_size" if key == "swarm" else key] = getattr(args, key)
    if args.timestep is not None:
        over["timestep"] = args.timestep
    if args.motors:
        over["motors"] = tuple(args.motors)
    settings = quick_settings(**over) if args.quick else StudySettings(**over)
    relax = {k: v[-1] for k, v in _parse_relax(args.relax, "--relax").items()}
    if relax:
        settings = settings.relaxed(relax)
    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(total=5 * len(settings.motors), desc="study", unit="opt", dynamic_ncols=True)

    def progress(case: Any, done: int, total: int) -> None:
        if bar is not None:
            bar.set_postfix_str(f"{case.key} {'ok' if case.result.feasible else 'infeasible'}")
            bar.update(1)

    result = run_study(gait, settings=settings, on_case=progress)
    if bar is not None:
        bar.close()
    written = write_report(result, args.out)
    print((Path(args.out) / "report.md").read_text(encoding="utf-8").split("## Why")[0])
    print(f"report written to {args.out} ({len(written)} files, {result.wall_time_s:.0f} s)")
    return 0



def _cpus() -> int:
    """CPUs this process may run on (the default worker count)."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # not Linux
        return max(os.cpu_count() or 1, 1)

def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mjleg", description=__doc__.splitlines()[0])
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("replay", help="simulate a design on a gait to the periodic state and summarise it")
    _add_design_args(p)
    _add_gait_args(p)
    p.add_argument("--out", type=Path, default=None, help="write the trace (.npz) here")
    p.add_argument("--json", type=Path, default=None, help="write the summary as JSON here")
    p.add_argument("--rrd", type=Path, default=None, help="write a Rerun recording (.rrd) here")
    p.add_argument("--spawn", action="store_true",
                   help="with --rrd: also spawn a Rerun viewer and stream the recording to it "
                        "(needs a display)")
    p.add_argument("--connect", default=None, metavar="URL",
                   help="with --rrd: also stream to a running Rerun viewer, e.g. rerun+http://127.0.0.1:9876/proxy")
    p.set_defaults(func=_cmd_replay)

    p = sub.add_parser("check-lock", help="check the overcenter lock's timing against the foot contact; "
                                          "exit 1 if a criterion fails")
    _add_design_args(p)
    _add_gait_args(p)
    p.add_argument("--json", type=Path, default=None, help="write the report as JSON here")
    p.add_argument("--rrd", type=Path, default=None,
                   help="write a Rerun recording of the checked stride with the check's events here")
    p.add_argument("--shift-ms", type=float, default=10.0,
                   help="rerun with the heel-contact signal advanced and delayed by this [ms] "
                        "(default 10; 0: off)")
    p.add_argument("--threshold", dest="thresholds", action="append", default=[], metavar="NAME=VALUE",
                   help="override a criterion threshold, e.g. --threshold unload_threshold=2 (repeatable; "
                        "see docs/check-lock.md)")
    p.set_defaults(func=_cmd_check_lock)

    p = sub.add_parser("optimize", help="PSO of one joint's design (configuration, motor) on the MuJoCo "
                                        "rollout; exit 1 if no feasible design")
    p.add_argument("--joint", required=True, choices=["knee", "ankle"])
    p.add_argument("--config", required=True, help="ankle: sea, fss, lps; knee: sea (SEA+FSS stop), lps")
    p.add_argument("--motor", default="EC30-4p", help="motor key or paper name (EC30-4p, EC22-4p, BP3274-4p)")
    p.add_argument("--swarm", type=int, default=40, help="particles (default 40)")
    p.add_argument("--iterations", type=int, default=100, help="iterations (default 100)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0): same seed, same result")
    p.add_argument("--energy-weight", type=float, default=1.0, help="weight of the energy per stride [1/J]")
    p.add_argument("--power-weight", type=float, default=0.01,
                   help="weight of the peak electrical power [1/W]")
    p.add_argument("--supply-voltage", type=float, default=24.0, help="bus voltage limit [V] (default 24)")
    p.add_argument("--bound", dest="bounds", action="append", default=[], metavar="[JOINT.]NAME=LOW:HIGH",
                   help="override a parameter's bounds (SI units, rad), e.g. ankle.series_stiffness=200:2000")
    p.add_argument("--relax", action="append", default=[], metavar="CONSTRAINT=FACTOR",
                   help="multiply a constraint's limit, e.g. rms_torque=1.2 (repeatable)")
    p.add_argument("--relax-if-infeasible", action="append", default=[], metavar="CONSTRAINT=F1[,F2...]",
                   help="if no feasible design is found, rerun with these relaxations in turn (e.g. "
                        "rms_torque=1.2,1.4, as the paper did for the ankle SEA)")
    p.add_argument("--workers", type=int, default=_cpus(),
                   help=f"worker processes (default: the CPUs available, here {_cpus()}; result independent)")
    p.add_argument("--out", default=None, help="result JSON (default optimise-JOINT-CONFIG-MOTOR.json)")
    p.add_argument("--checkpoint", default=None, help="checkpoint file (default OUT.ckpt.npz)")
    p.add_argument("--log", default=None, help="per-iteration JSON-lines log (default OUT.log.jsonl)")
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint of an interrupted run")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_gait_args(p)
    p.set_defaults(func=_cmd_optimize)

    p = sub.add_parser("study", help="the paper's study: every optimisation, the supply with and without "
                                     "transfer, tables, figures and the comparison with the paper")
    p.add_argument("--out", default="study-report", help="report directory (default study-report)")
    p.add_argument("--quick", action="store_true", help="small swarm (6 x 4 iterations, 2 ms): a smoke run")
    p.add_argument("--swarm", type=int, default=None, help="particles per optimisation (default 40; quick 6)")
    p.add_argument("--iterations", type=int, default=None,
                   help="iterations per optimisation (default 50; quick 4)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=_cpus(),
                   help=f"optimisations run in parallel (default: the CPUs available, here {_cpus()})")
    p.add_argument("--relax", action="append", default=[], metavar="CONSTRAINT=FACTOR",
                   help="multiply a constraint's limit in every optimisation, on top of the RMS-torque "
                        "relaxation steps, e.g. gearhead_speed=1.5 (repeatable)")
    p.add_argument("--motor", dest="motors", action="append", default=[],
                   help="only this motor (repeatable; default EC30-4p, EC22-4p, BP3274-4p)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_gait_args(p)
    p.set_defaults(func=_cmd_study, timestep=None)  # None: the study's own default (1 ms; quick 2 ms)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING - 10 * min(args.verbose, 2),
                        format="%(levelname)s: %(message)s")
    logging.captureWarnings(True)  # physics warnings (overheating, driver saturation) as one-line log records
    warnings.formatwarning = lambda message, category, *_: f"{category.__name__}: {message}"
    try:
        return int(args.func(args))
    except MjlegError as exc:
        print(f"mjleg: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
