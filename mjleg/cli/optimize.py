"""``mjleg optimize``: PSO of one joint's design on the MuJoCo rollout (exit 1 if no feasible design)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from mjleg.cli.common import (
    add_gait_args,
    add_limits_args,
    add_problem_args,
    cpus,
    gait_provenance,
    load_gaits_from_args,
    parse_relax,
)


def add_parser(sub: Any) -> None:
    """Register ``mjleg optimize`` on the subparsers ``sub``."""
    p = sub.add_parser("optimize", help="PSO of one joint's design (configuration, motor) on the MuJoCo "
                                        "rollout; exit 1 if no feasible design")
    add_problem_args(p)
    p.add_argument("--swarm", type=int, default=40, help="particles (default 40)")
    p.add_argument("--iterations", type=int, default=100, help="iterations (default 100)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0): same seed, same result")
    p.add_argument("--energy-weight", type=float, default=1.0, help="weight of the energy per stride [1/J]")
    p.add_argument("--power-weight", type=float, default=0.01,
                   help="weight of the peak electrical power [1/W]")
    p.add_argument("--supply-voltage", type=float, default=24.0, help="bus voltage limit [V] (default 24)")
    p.add_argument("--bound", dest="bounds", action="append", default=[], metavar="[JOINT.]NAME=LOW:HIGH",
                   help="override a parameter's bounds (SI units, rad), e.g. ankle.series_stiffness=200:2000")
    add_limits_args(p)
    p.add_argument("--relax", action="append", default=[], metavar="CONSTRAINT=FACTOR",
                   help="multiply a limit of the set, e.g. rms_torque=1.2 (repeatable)")
    p.add_argument("--relax-if-infeasible", action="append", default=[], metavar="CONSTRAINT=F1[,F2...]",
                   help="if no feasible design is found, rerun with these relaxations in turn (e.g. "
                        "rms_torque=1.2,1.4, as the paper did for the ankle SEA)")
    p.add_argument("--workers", type=int, default=cpus(),
                   help=f"worker processes (default: the CPUs available, here {cpus()}; result independent)")
    p.add_argument("--out", default=None, help="result JSON (default optimise-JOINT-CONFIG-MOTOR.json)")
    p.add_argument("--checkpoint", default=None, help="checkpoint file (default OUT.ckpt.npz)")
    p.add_argument("--log", default=None, help="per-iteration JSON-lines log (default OUT.log.jsonl)")
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint of an interrupted run")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--robustness", action="store_true",
                   help="with several gaits: also optimise on each gait alone and evaluate every design on "
                        "every gait (writes OUT.robustness.csv)")
    add_gait_args(p)
    p.set_defaults(func=run)


def _optimise_stages(args: argparse.Namespace) -> list[dict[str, float]]:
    """Relaxations to try in order: the ``--relax`` set, then each ``--relax-if-infeasible`` step on top."""
    base = {k: v[-1] for k, v in parse_relax(args.relax, "--relax").items()}
    steps = parse_relax(args.relax_if_infeasible, "--relax-if-infeasible")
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
    lines.append(f"  convergence: best cost improved {100 * result.convergence:.2g} % over the last 20 % "
                 "of the iterations")
    lines.append(f"  constraints (limit set {p.limits!r}):  value        limit       margin")
    for c in result.constraints:
        relax = f"  (limit x{c.relaxation:g})" if c.relaxation != 1.0 else ""
        status = "n/a (no gearhead)" if not c.applies else ("ok" if c.satisfied else "VIOLATED")
        lines.append(f"    {c.name:20s} {c.value:12.5g} {c.limit:12.5g} {c.margin:12.5g} {c.unit:6s} "
                     f"{status}{relax}")
    lines.append(f"  verdict: {result.verdict.line}")
    return "\n".join(lines)


def _several_gaits(args: argparse.Namespace, result: Any, gaits: Any, ev: Any, settings: Any,
                   out: Path) -> str:
    """Each gait's figures for the chosen design (and, with ``--robustness``, the design-A-on-gait-B table);
    written next to the result as ``OUT.gaits.csv`` / ``OUT.robustness.csv``. Returns the text to print."""
    from mjleg.files import atomic_write_text
    from mjleg.search.gaits import format_robustness, robustness_csv, robustness_table
    from mjleg.search.optimise import optimise

    best = result.problem.space.vector(result.design.joint(result.problem.joint))
    designs = {"weighted set": best}
    if args.robustness:
        for name, single in zip(gaits.names, ev.evaluators, strict=True):
            alone = optimise(result.problem, single.gait, settings=settings, evaluator=single)
            designs[name] = alone.problem.space.vector(alone.design.joint(alone.problem.joint))
    rows = robustness_table(result.problem, designs, gaits, evaluator=ev)
    name = ".robustness.csv" if args.robustness else ".gaits.csv"
    atomic_write_text(out.with_name(out.name + name), robustness_csv(rows))
    weights = ", ".join(f"{n} {w:.2f}" for n, w in zip(gaits.names, gaits.weights, strict=True))
    return (f"design on each gait (weights {weights}; objective = weighted mean, constraints on the worst "
            f"gait):\n{format_robustness(rows)}\n(table written to {out.with_name(out.name + name)})")


def run(args: argparse.Namespace) -> int:
    from mjleg.search.gaits import make_evaluator
    from mjleg.search.optimise import PSOSettings, make_problem, parse_bound

    gaits = load_gaits_from_args(args)
    bounds = dict(parse_bound(b) for b in args.bounds)
    settings = PSOSettings(swarm_size=args.swarm, iterations=args.iterations, seed=args.seed)
    default_out = f"optimise-{args.joint}-{args.config}-{args.motor}.json"
    out = Path(args.out) if args.out is not None else Path(default_out)
    log_path = Path(args.log) if args.log is not None else out.with_name(out.name + ".log.jsonl")
    stages = _optimise_stages(args)
    problems = [make_problem(args.joint, args.config, args.motor, bounds=bounds,
                             energy_weight=args.energy_weight, power_weight=args.power_weight,
                             supply_voltage=args.supply_voltage, relax=relax, timestep=args.timestep,
                             limits=args.limits)
                for relax in stages]
    with make_evaluator(problems[0], gaits, swarm_size=settings.swarm_size, workers=args.workers) as ev:
        return _run_stages(args, problems, gaits, ev, settings, out, log_path)


def _run_stages(args: argparse.Namespace, problems: list[Any], gaits: Any, ev: Any, settings: Any, out: Path,
                log_path: Path) -> int:
    """Optimise with each relaxation stage in turn until one is feasible; report and write the result."""
    from mjleg.search.optimise import optimise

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
            result = optimise(problem, gaits.gaits[0], settings=settings, checkpoint=ckpt,
                              resume=args.resume, log_path=logp, on_iteration=progress, evaluator=ev)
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
    from mjleg.files import atomic_write_text

    atomic_write_text(out, json.dumps({**result.to_dict(), "gait": gait_provenance(gaits.gaits[0])}, indent=2,
                                      allow_nan=False))
    if len(gaits) > 1:
        print(_several_gaits(args, result, gaits, ev, settings, out))
    print(f"result written to {out} (log {logp}, checkpoint {ckpt})")
    return 0 if result.feasible else 1
