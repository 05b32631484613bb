"""``mjleg study``: the paper's 15 optimisations, the supply, tables, figures and the comparison."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from mjleg.cli.common import (
    add_gait_args,
    add_limits_args,
    cpus,
    load_gaits_from_args,
    parse_relax,
)


def add_parser(sub: Any) -> None:
    """Register ``mjleg study`` on the subparsers ``sub``."""
    p = sub.add_parser("study", help="the paper's study: every optimisation, the supply with and without "
                                     "transfer, tables, figures and the comparison with the paper")
    p.add_argument("--out", default="study-report", help="report directory (default study-report)")
    p.add_argument("--quick", action="store_true", help="small swarm (6 x 4 iterations, 2 ms): a smoke run")
    p.add_argument("--swarm", type=int, default=None, help="particles per optimisation (default 40; quick 6)")
    p.add_argument("--iterations", type=int, default=None,
                   help="iterations per optimisation (default 100, the paper's; quick 4)")
    p.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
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
    p.add_argument("--motor", dest="motors", action="append", default=[],
                   help="only this motor (repeatable; default EC30-4p, EC22-4p, BP3274-4p)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_gait_args(p)
    p.set_defaults(func=run, timestep=None)  # None: the study's own default (1 ms; quick 2 ms)


def run(args: argparse.Namespace) -> int:
    from mjleg.search.study import StudySettings, quick_settings, run_study
    from mjleg.search.study_report import write_report

    gaits = load_gaits_from_args(args)
    gait = gaits if len(gaits) > 1 else gaits.gaits[0]
    compare = () if args.compare_limits in ("none", args.limits) else (args.compare_limits,)
    over: dict[str, Any] = {"workers": args.workers, "seed": args.seed, "seeds": args.seeds,
                            "limits": args.limits, "compare_limits": compare}
    for key in ("swarm", "iterations"):
        if getattr(args, key) is not None:
            over["swarm_size" if key == "swarm" else key] = getattr(args, key)
    if args.timestep is not None:
        over["timestep"] = args.timestep
    if args.motors:
        over["motors"] = tuple(args.motors)
    settings = quick_settings(**over) if args.quick else StudySettings(**over)
    relax = {k: v[-1] for k, v in parse_relax(args.relax, "--relax").items()}
    if relax:
        settings = settings.relaxed(relax)
    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(total=5 * len(settings.motors) * settings.seeds, desc="study", unit="opt",
                   dynamic_ncols=True)

    def progress(case: Any, done: int, total: int) -> None:
        if bar is not None:
            bar.total = max(bar.total, total)
            bar.set_postfix_str(f"{case.key} seed {case.seed} {case.limits}: "
                                f"{'ok' if case.result.feasible else 'infeasible'}")
            bar.update(1)

    result = run_study(gait, settings=settings, on_case=progress)
    if bar is not None:
        bar.close()
    written = write_report(result, args.out)
    print((Path(args.out) / "report.md").read_text(encoding="utf-8").split("## Why")[0])
    print(f"report written to {args.out} ({len(written)} files, {result.wall_time_s:.0f} s)")
    return 0
