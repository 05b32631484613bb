"""``mjleg study``: the paper's 15 optimisations, the supply, tables, figures and the comparison."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from mjleg.cli.common import (
    add_config_args,
    add_gait_args,
    add_limits_args,
    claimed_outputs,
    cpus,
    parse_relax_factors,
    resolve_config,
)
from mjleg.errors import MjlegError


def add_parser(sub: Any) -> None:
    """Register ``mjleg study`` on the subparsers ``sub``."""
    p = sub.add_parser("study", help="the paper's study: every optimisation, the supply with and without "
                                     "transfer, tables, figures and the comparison with the paper")
    p.add_argument("--out", default="study-report", help="report directory (default study-report)")
    p.add_argument("--quick", action="store_true", help="small swarm (6 x 4 iterations, 2 ms): a smoke run")
    p.add_argument("--swarm", type=int, default=None, help="particles per optimisation (default 40; quick 6)")
    p.add_argument("--iterations", type=int, default=None,
                   help="iterations per optimisation (default 100, the paper's; quick 4)")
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
                   help="only this motor (repeatable; default EC30-4p, EC22-4p, BP3274-4p)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_config_args(p)
    add_gait_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    with claimed_outputs({}, folders={"--out": Path(args.out)}):
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    from mjleg.config import provenance
    from mjleg.motors import builtin_catalogue
    from mjleg.search.study import StudySettings, run_study
    from mjleg.search.study_report import write_report

    cfg = resolve_config(args, "study-quick" if args.quick else "study")
    opt = {"swarm_size": args.swarm, "iterations": args.iterations, "seed": args.seed,
           "study_motors": tuple(args.study_motors) if args.study_motors else None}
    cfg = cfg.with_values("optimise", **{k: v for k, v in opt.items() if v is not None})
    cfg = cfg.with_values("limits", **parse_relax_factors(args.relax))
    o = cfg.optimise
    gait = cfg.load_gait()
    if tuple(gait.joints) != ("knee", "ankle"):
        raise MjlegError(
            f"{gait.source}: the study needs a gait with both joints (its supply comparison is about energy "
            f"transfer between the knee and the ankle); this gait has {list(gait.joints)} only. Use mjleg "
            "optimize (and replay) for a one-joint gait")
    catalogue = cfg.catalogue() or {}
    user = tuple(m for k, m in sorted(catalogue.items()) if builtin_catalogue().get(k) != m)
    settings = StudySettings(
        swarm_size=o.swarm_size, iterations=o.iterations, seed=o.seed, timestep=cfg.rollout.timestep,
        workers=args.workers, relax_steps=({},) + tuple(dict(s) for s in o.relax_if_infeasible),
        energy_weight=o.energy_weight, power_weight=o.power_weight, motors=o.study_motors,
        user_motors=user, electrical=cfg.electrical_options(), seeds=args.seeds, limits=cfg.limits.set,
        compare_limits=() if args.compare_limits in ("none", cfg.limits.set) else (args.compare_limits,))
    relax = cfg.limits.relax()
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
            if done == total:
                bar.set_postfix_str("optimisations done; simulating the supply (SEA, FSS, LPS: 1 ms rollouts "
                                    "and the capacitor to its steady state)")
                bar.refresh()

    result = run_study(gait, settings=settings, on_case=progress)
    if bar is not None:
        bar.close()
    if not args.no_progress:
        print(f"writing tables, figures (Fig. 8-11) and study.json to {args.out} ...", file=sys.stderr,
              flush=True)
    written = write_report(result, args.out, extra=provenance(cfg))
    print((Path(args.out) / "report.md").read_text(encoding="utf-8").split("## Why")[0])
    print(f"report written to {args.out} ({len(written)} files, {result.wall_time_s:.0f} s)")
    return 0
