"""``mjleg sweep``: each design of a grid or Latin hypercube over named parameters, as a table and a map."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from mjleg.cli.config_flags import add_limits_args, apply_limit_flags, problem_settings, resolve_config
from mjleg.cli.gait_flags import add_gait_args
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
from mjleg.cli.unit_flags import actuator_from_args, add_unit_args, add_weight_args
from mjleg.errors import MjlegError


def add_parser(sub: Any) -> None:
    """Register ``mjleg sweep`` on the subparsers ``sub``."""
    p = sub.add_parser("sweep", help="evaluate a grid or Latin hypercube of designs of one joint (table, "
                                     "Parquet, energy landscape)")
    add_unit_args(p)
    p.add_argument("--bound", dest="bounds", action="append", default=[], metavar="[JOINT.]NAME=LOW:HIGH",
                   help="a swept parameter and its range, as optimize --bound (SI units, rad; repeatable, "
                        "at least one)")
    p.add_argument("--fix", action="append", default=[], metavar="[JOINT.]NAME=VALUE",
                   help="hold a parameter that is not swept at VALUE (default: the middle of its default "
                        "bounds)")
    method = p.add_mutually_exclusive_group(required=True)
    method.add_argument("--grid", type=int, metavar="N", help="N values per swept parameter (N^d designs)")
    method.add_argument("--lhs", type=int, metavar="N", help="N designs of a seeded Latin hypercube")
    p.add_argument("--seed", type=int, default=0, help="Latin hypercube seed (default 0)")
    p.add_argument("--chunk", type=int, default=128, help="designs per task and MuJoCo bank (default 128)")
    p.add_argument("--plot", default=None, metavar="X,Y",
                   help="the two swept parameters of the landscape (default the first two --bound)")
    add_weight_args(p)
    p.add_argument("--workers", type=int, default=cpus(),
                   help=f"local worker processes (default: the CPUs available, here {cpus()})")
    p.add_argument("--out", default="sweep", help="output directory (default sweep)")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted sweep in --out: reuse its finished chunks (OUT/tasks)")
    add_store_args(p, "chunks")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_limits_args(p, relax=True)
    add_executor_args(p)
    add_gait_args(p)
    p.set_defaults(func=run)


def _fixed(items: list[str]) -> dict[str, float]:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        try:
            out[key.strip()] = float(value)
        except ValueError:
            sep = ""
        if not sep or not key.strip():
            raise MjlegError(f"--fix {item!r}: expected [JOINT.]NAME=VALUE, e.g. reduction=600")
    return out


def run(args: argparse.Namespace) -> int:
    args.config = actuator_from_args(args)  # --config FILE: the run configuration; --config sea: actuator
    # checked and locked before any design
    with claimed_outputs({}, folders={"--out": Path(args.out)}, inputs=inputs_of(args)):
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    from mjleg.config import provenance
    from mjleg.optimise.space import parse_bound
    from mjleg.optimise.sweep import SweepSpec, run_sweep, sweep_problem
    from mjleg.optimise.sweep_report import import_pyarrow, write_sweep

    import_pyarrow()  # a clear error before any work when the extra is missing
    executor = executor_from_args(args)
    cfg = apply_limit_flags(resolve_config(args, "optimize"), args)  # [limits] + --relax, --supply-voltage
    gait = cfg.load_gait()
    bounds = dict(parse_bound(b) for b in args.bounds)
    problem = sweep_problem(args.joint, args.config, args.motor, bounds=bounds, fixed=_fixed(args.fix),
                            energy_weight=args.energy_weight, power_weight=args.power_weight,
                            **problem_settings(cfg))
    spec = SweepSpec(problem=problem, method="grid" if args.grid is not None else "lhs",
                     points=args.grid if args.grid is not None else args.lhs, seed=args.seed,
                     chunk=args.chunk)
    plot = [s.strip() for s in args.plot.split(",")] if args.plot else None
    names = list(problem.space.names)
    for a in plot or ():
        if a not in names:
            raise MjlegError(f"--plot {a!r} is not a swept parameter; swept: {names}")
    store = task_store(args, Path(args.out) / "tasks")
    try:
        with progress_bar(total=spec.size, desc=f"sweep {args.joint} {args.config} {problem.space.motor}",
                          unit="design", enabled=not args.no_progress) as step:
            result = run_sweep(spec, gait, executor=executor, store=store, resume=args.resume,
                               on_chunk=lambda n, done, total: step(n))
    except KeyboardInterrupt:
        return interrupted(store, "chunks")
    written = write_sweep(result, args.out, plot=plot, extra={**provenance(cfg), **store.provenance()})
    best = result.best_feasible()
    n_ok = int(result.columns["feasible"].sum())
    print(f"{result.size} designs, {n_ok} feasible ({result.executor}, {result.wall_time_s:.1f} s"
          + (f", {result.resumed_chunks} chunks resumed" if result.resumed_chunks else "") + ")")
    if best is None:
        print("NO FEASIBLE DESIGN in the sweep: relax a limit, move the bounds or choose a larger motor")
    else:
        c = result.columns
        params = ", ".join(f"{n} = {c[n][best]:.5g}" for n in names)
        print(f"best feasible design (lowest objective): {params}: electrical energy "
              f"{c['electrical_energy'][best]:.3f} J/stride, peak electrical power "
              f"{c['peak_electrical_power'][best]:.1f} W")
    print(f"written to {args.out}: {', '.join(written)}")
    return 0
