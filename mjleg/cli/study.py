"""``mjleg study``: the paper's 15 optimisations, the supply, tables, figures and the comparison."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from mjleg.cli.config_flags import add_config_args, add_limits_args, apply_limit_flags, resolve_config
from mjleg.cli.gait_flags import add_activities_arg, add_gait_args, load_gaits
from mjleg.cli.output_flags import claimed_outputs, inputs_of
from mjleg.cli.run_flags import (
    add_executor_args,
    add_store_args,
    cpus,
    executor_from_args,
    interrupted,
    progress_bar,
    task_store,
)
from mjleg.errors import MjlegError


def add_parser(sub: Any) -> None:
    """Register ``mjleg study`` on the subparsers ``sub``."""
    p = sub.add_parser("study", help="the paper's study: every optimisation, the supply with and without "
                                     "transfer, tables, figures and the comparison with the paper",
                       description="The paper's study. A one-joint gait (ankle or knee columns only) runs "
                                   "that joint's optimisations only; the supply, energy transfer and "
                                   "Fig. 10-11 need both joints and are not computed (report.md says so)")
    p.add_argument("--out", default="study-report", help="report directory (default study-report)")
    p.add_argument("--quick", action="store_true", help="small swarm (6 x 4 iterations, 2 ms): a smoke run")
    p.add_argument("--swarm", type=int, default=None, help="particles per optimisation (default 40; quick 6)")
    p.add_argument("--iterations", type=int, default=None,
                   help="iterations per optimisation (default 100, mjleg's choice: the paper states no "
                        "budget; quick 4)")
    p.add_argument("--seed", type=int, default=None, help="first seed (default 0)")
    p.add_argument("--seeds", type=int, default=1, metavar="K",
                   help="optimise every case from K seeds (seed, seed+1, ...); the tables give the best, the "
                        "spread and the winning seed (default 1)")
    add_limits_args(p)
    p.add_argument("--compare-limits", default="strict", choices=["strict", "paper", "none"],
                   help="a second limit set reported side by side (default strict; a case whose best design "
                        "already satisfies it is not re-optimised); none: skip")
    p.add_argument("--workers", type=int, default=cpus(),
                   help=f"optimisations run in parallel (default: the CPUs available, here {cpus()})")
    p.add_argument("--relax", action="append", default=[], metavar="CONSTRAINT=FACTOR",
                   help="multiply a constraint's limit in every optimisation, on top of the RMS-torque "
                        "relaxation steps, e.g. gearhead_speed=1.5 (repeatable)")
    p.add_argument("--motor", dest="study_motors", action="append", default=[],
                   help="only this motor (repeatable; a catalogue or --motors key, or the paper's "
                        "name; default EC30_4p, EC22_4p, FH3274_BP4)")
    p.add_argument("--sensitivity", action=argparse.BooleanOptionalAction, default=None,
                   help="add the sensitivity table (the headline ratios under each choice the paper leaves "
                        "open, every variant optimised at 16 particles x 30 iterations on the EC30-4p, about "
                        "1 min on 2 idle cores); default: on, off with --quick")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted study in --out: reuse its finished optimisations "
                        "(OUT/tasks) and run only the others")
    add_store_args(p, "optimisations")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_executor_args(p)
    add_config_args(p)
    add_gait_args(p, several=True)
    add_activities_arg(p)
    p.set_defaults(func=run)


def _run_with_sensitivity(gaits: Any, gait: Any, settings: Any, sens_settings: Any, *, executor: Any,
                          store: Any, resume: bool, step: Any, follow: Any, progress: Any) -> Any:
    """The study and (``sens_settings``) its sensitivity's optimised variants as one batch of tasks, so no
    worker waits for the study's last optimisation while the sensitivity's wait; the study's result with
    its sensitivity table."""
    import dataclasses
    import time

    from mjleg.study.runner import run_studies
    from mjleg.study.sensitivity import sensitivity_plans, sensitivity_result

    plans = sensitivity_plans(gaits.gaits[0], sens_settings) if sens_settings is not None else []

    def on_study_case(study: int, case: Any, done: int, total: int) -> None:  # noqa: ANN401
        if study == 0:
            progress(step, follow, case, done, total)
        else:
            step(1, f"sensitivity {case.key}")

    started = time.perf_counter()
    results = run_studies([(gait, settings), *plans], executor=executor, store=store, resume=resume,
                          fallback=[True] + [False] * len(plans), on_study_case=on_study_case)
    if not plans:
        return results[0]
    sens = sensitivity_result(results[1:], gaits.gaits[0], sens_settings, started=started,
                              on_variant=lambda key, i, n: step(0, f"sensitivity {i + 1}/{n}: {key}"),
                              with_study=True)
    return dataclasses.replace(results[0], sensitivity=sens)


def run(args: argparse.Namespace) -> int:
    with claimed_outputs({}, folders={"--out": Path(args.out)}, inputs=inputs_of(args)):
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    from mjleg.config import provenance
    from mjleg.motors import base_catalogue
    from mjleg.study.report import QUICK_BANNER, write_report
    from mjleg.study.runner import StudySettings, cases_for

    cfg = resolve_config(args, "study-quick" if args.quick else "study")
    opt = {"swarm_size": args.swarm, "iterations": args.iterations, "seed": args.seed,
           "study_motors": tuple(args.study_motors) if args.study_motors else None}
    cfg = cfg.with_values("optimise", **{k: v for k, v in opt.items() if v is not None})
    cfg = apply_limit_flags(cfg, args)
    o = cfg.optimise
    gaits = load_gaits(cfg, args)
    gait = gaits if len(gaits) > 1 else gaits.gaits[0]
    joints = tuple(gaits.gaits[0].joints)
    for one in gaits.gaits[1:]:
        if tuple(one.joints) != joints:
            raise MjlegError(
                f"{one.source}: every gait of a gait set needs the same joints as the first "
                f"({list(joints)}); this one has {list(one.joints)}")
    base = base_catalogue(cfg.motors.data)
    user = tuple(m for k, m in sorted(cfg.catalogue().items()) if base.get(k) != m)
    settings = StudySettings(
        swarm_size=o.swarm_size, iterations=o.iterations, seed=o.seed, timestep=cfg.rollout.timestep,
        workers=args.workers, relax_steps=({},) + tuple(dict(s) for s in o.relax_if_infeasible),
        energy_weight=o.energy_weight, power_weight=o.power_weight, motors=o.study_motors,
        user_motors=user, electrical=cfg.electrical_options(), seeds=args.seeds, limits=cfg.limits.set,
        motor_data=cfg.motors.data,
        compare_limits=() if args.compare_limits in ("none", cfg.limits.set) else (args.compare_limits,))
    relax = cfg.limits.relax()
    if relax:
        settings = settings.relaxed(relax)
    executor = executor_from_args(args)
    store = task_store(args, Path(args.out) / "tasks")
    supply_note = ("optimisations done; simulating the supply (SEA, FSS, LPS: 1 ms rollouts and the "
                   "capacitor to its steady state)")

    from mjleg.study.sensitivity import SENSITIVITY_MOTOR

    possible = len(joints) == 2 and len(gaits.gaits) == 1 and SENSITIVITY_MOTOR in settings.motors
    sensitivity = (not args.quick and possible) if args.sensitivity is None else args.sensitivity
    sens_settings = None
    if sensitivity:
        from mjleg.study.sensitivity import VARIANTS, sensitivity_settings

        if not possible:
            raise MjlegError(f"--sensitivity needs one gait with both joints and the {SENSITIVITY_MOTOR} "
                             "(the comparison "
                             "rows need the knee, the ankle and the supply); use --no-sensitivity")
        sens_settings = (sensitivity_settings(settings, swarm_size=settings.swarm_size,
                                              iterations=settings.iterations) if args.quick
                         else sensitivity_settings(settings))
        n_sens = sum(v.method == "optimised" for v in VARIANTS) * len(cases_for(joints))
    else:
        n_sens = 0
    n_main = len(cases_for(joints)) * len(settings.motors) * settings.seeds
    if args.quick:
        print(QUICK_BANNER.replace("**", ""), flush=True)

    def progress(step: Any, follow: Any, case: Any, done: int, total: int) -> None:
        verdict = "ok" if case.result.feasible else "infeasible"
        text = f"{case.key} seed {case.seed} {case.limits}: {verdict}"
        if case.limits != settings.limits:  # a compared limit set's follow-up: its own bar
            follow(1, text)
        else:
            step(1, text)
        if done == total and len(joints) == 2:
            step(0, supply_note)

    try:
        bar = not args.no_progress
        with progress_bar(total=n_main + n_sens, desc="study", unit="opt", enabled=bar) as step, \
                progress_bar(total=None, desc="follow-ups under compared limits", unit="opt",
                             enabled=bar and bool(settings.compare_limits)) as follow:
            result = _run_with_sensitivity(gaits, gait, settings, sens_settings, executor=executor,
                                           store=store, resume=args.resume, step=step, follow=follow,
                                           progress=progress)
    except KeyboardInterrupt:
        return interrupted(store, "optimisations")
    if len(joints) == 1:
        print(f"note: {joints[0]} only: {result.supply_note}", file=sys.stderr)
    if not args.no_progress:
        print(f"writing tables, figures (Fig. 8-11) and study.json to {args.out} ...", file=sys.stderr,
              flush=True)
    extra = {**provenance(cfg), **store.provenance()}
    if args.activities is not None:
        from mjleg.datasets.mix import load_mix

        extra["activity_mix"] = load_mix(args.activities).to_dict()
    written = write_report(result, args.out, extra=extra)
    report = (Path(args.out) / "report.md").read_text(encoding="utf-8")
    head = report.split("## Why")[0].split("## Sensitivity")[0]
    print(head.replace(QUICK_BANNER, "") if args.quick else head)
    if args.activities is not None:
        from mjleg.datasets.mix import TRANSITIONS_NOTE

        table = (Path(args.out) / "gaits.md").read_text(encoding="utf-8")
        print(f"The paper's configurations on each activity (gaits.md; optimised on the share-weighted mix, "
              f"constraints on the worst activity):\n{table}note: {TRANSITIONS_NOTE}")
    print(f"report written to {args.out} ({len(written)} files, {result.wall_time_s:.0f} s)")
    return 0
