"""``mjleg optimize``: PSO of one joint's design on the MuJoCo rollout (exit 1 if no feasible design)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from mjleg.cli.config_flags import (
    add_config_args,
    add_limits_args,
    apply_limit_flags,
    parse_relax,
    problem_settings,
    resolve_config,
)
from mjleg.cli.gait_flags import (
    add_activities_arg,
    add_gait_args,
    gait_provenance,
    gait_set_provenance,
    load_gaits,
)
from mjleg.cli.output_flags import claimed_outputs, inputs_of, output_file
from mjleg.cli.run_flags import (
    add_executor_args,
    add_store_args,
    check_store_flags,
    cpus,
    executor_from_args,
    interrupted,
    progress_bar,
    stale_checkpoint,
    task_store,
)
from mjleg.cli.unit_flags import ACTUATORS, accept_old_config_flag
from mjleg.errors import MjlegError


def add_parser(sub: Any) -> None:
    """Register ``mjleg optimize`` on the subparsers ``sub``."""
    p = sub.add_parser("optimize", help="PSO of one joint's design (configuration, motor) on the MuJoCo "
                                        "rollout; exit 1 if no feasible design")
    p.add_argument("--joint", default=None, choices=["knee", "ankle"],
                   help="joint to optimise (default: [optimise] joint, ankle)")
    p.add_argument("--actuator", default=None, choices=ACTUATORS,
                   help="actuation configuration: ankle sea, fss, lps; knee sea (SEA+FSS stop), lps "
                        "(default: [optimise] actuator, sea)")
    add_config_args(p)
    add_limits_args(p)
    p.add_argument("--motor", default=None,
                   help="motor key (EC30_4p, EC22_4p, FH3274_BP4, or a --motors key) or the paper's name "
                        "(EC30-4p, EC22-4p, BP3274-4p); default EC30_4p")
    p.add_argument("--swarm", type=int, default=None, help="particles (default 40)")
    p.add_argument("--iterations", type=int, default=None, help="iterations (default 100)")
    p.add_argument("--seed", type=int, default=None, help="random seed (default 0): same seed, same result")
    p.add_argument("--seeds", type=int, default=1, metavar="K",
                   help="run the optimisation from K seeds (SEED, SEED+1, ...), one task each on the local "
                        "pool or the cluster; the result file is the winning seed's, with every seed's "
                        "figures and the spread under 'seeds' (default 1)")
    p.add_argument("--energy-weight", type=float, default=None,
                   help="weight of the energy per stride [1/J] (default 1)")
    p.add_argument("--power-weight", type=float, default=None,
                   help="weight of the peak electrical power [1/W] (default 0.01)")
    p.add_argument("--supply-voltage", type=float, default=None,
                   help="bus voltage limit [V] (default: [supply] battery_voltage_V, 24)")
    p.add_argument("--bound", dest="bounds", action="append", default=[], metavar="[JOINT.]NAME=LOW:HIGH",
                   help="override a parameter's bounds in SI units (stiffness N·m/rad, angles rad, not "
                        "degrees), e.g. ankle.series_stiffness=200:2000 or ankle.engagement_angle=-0.35:0.1 "
                        "(-20 to 5.7 deg)")
    p.add_argument("--relax", action="append", default=[], metavar="CONSTRAINT=FACTOR",
                   help="multiply a limit of the set, e.g. rms_torque=1.2 (repeatable)")
    p.add_argument("--relax-if-infeasible", action="append", default=[], metavar="CONSTRAINT=F1[,F2...]",
                   help="if no feasible design is found, rerun with these relaxations in turn (e.g. "
                        "rms_torque=1.2,1.4, as the paper did for the ankle SEA)")
    p.add_argument("--workers", type=int, default=cpus(),
                   help=f"worker processes (default: the CPUs available, here {cpus()}; result independent)")
    p.add_argument("--out", type=output_file, default=None,
                   help="result JSON (default optimise-JOINT-ACTUATOR-MOTOR.json)")
    p.add_argument("--checkpoint", type=output_file, default=None,
                   help="checkpoint file (default OUT.ckpt.npz)")
    p.add_argument("--log", type=output_file, default=None,
                   help="per-iteration JSON-lines log (default OUT.log.jsonl)")
    p.add_argument("--resume", action="store_true",
                   help="continue from the checkpoint of an interrupted run (with --seeds: reuse the "
                        "finished seeds in OUT.tasks)")
    add_store_args(p, "work (an unfinished checkpoint; with --seeds, the seeds in OUT.tasks)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_executor_args(p)
    p.add_argument("--robustness", action="store_true",
                   help="with several gaits: also optimise on each gait alone and evaluate every design on "
                        "every gait (writes OUT.robustness.csv)")
    add_gait_args(p, several=True)
    add_activities_arg(p)
    p.set_defaults(func=run)


def _optimise_config(args: argparse.Namespace) -> Any:  # noqa: ANN401 - mjleg.config.RunConfig
    """The resolved configuration with the optimisation flags applied."""
    accept_old_config_flag(args)
    cfg = resolve_config(args, "optimize")
    opt = {"joint": args.joint, "actuator": args.actuator, "motor": args.motor, "swarm_size": args.swarm,
           "iterations": args.iterations, "seed": args.seed, "energy_weight": args.energy_weight,
           "power_weight": args.power_weight}
    opt = {k: v for k, v in opt.items() if v is not None}
    if "joint" in opt and "actuator" not in opt and cfg.optimise.actuator == "fss" and opt["joint"] == "knee":
        opt["actuator"] = "sea"
    if args.bounds:
        from mjleg.optimise.optimiser import parse_bound

        bounds = dict((k, (lo, hi)) for k, lo, hi in cfg.optimise.bounds)
        bounds.update(dict(parse_bound(b) for b in args.bounds))
        opt["bounds"] = tuple((k, lo, hi) for k, (lo, hi) in bounds.items())
    if args.relax_if_infeasible:
        steps = parse_relax(args.relax_if_infeasible, "--relax-if-infeasible")
        n = max(len(v) for v in steps.values())
        opt["relax_if_infeasible"] = tuple(tuple((k, v[min(i, len(v) - 1)]) for k, v in steps.items())
                                           for i in range(n))
    cfg = cfg.with_values("optimise", **opt)
    return apply_limit_flags(cfg, args)


def _optimise_stages(cfg: Any) -> list[dict[str, float]]:  # noqa: ANN401 - mjleg.config.RunConfig
    """Relaxations to try in order: the [limits] factors, then each relax_if_infeasible step on top."""
    base = cfg.limits.relax()
    return [base] + [{**base, **dict(step)} for step in cfg.optimise.relax_if_infeasible]


def format_optimisation(result: Any) -> str:
    """Plain-text summary of an :class:`~mjleg.optimise.optimiser.OptimisationResult`."""
    p = result.problem
    lines = [f"{p.joint} {p.space.config.value} with {p.space.motor}: {result.message}",
             f"  cost {result.cost:.6g} (objective {result.objective:.6g} = {p.energy_weight:g}/J x E "
             f"+ {p.power_weight:g}/W x P_peak)", "  parameters:"]
    for par in p.space.parameters:
        value = result.parameters[par.name]
        deg = f" = {math.degrees(value):.1f} deg" if par.unit == "rad" else ""
        lines.append(f"    {par.name:20s} {value:12.5g} {par.unit:8s} "
                     f"bounds [{par.low:g}, {par.high:g}] {par.unit}{deg}")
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


def _activities(args: argparse.Namespace, result: Any, gaits: Any, ev: Any) -> dict[str, Any]:  # noqa: ANN401
    """``--activities``: the optimised design on each activity (printed, and the result JSON's
    ``activities`` and ``activity_mix``)."""
    from mjleg.cli.activities import optimised_activities
    from mjleg.datasets.mix import TRANSITIONS_NOTE, load_mix

    best = result.problem.space.vector(result.design.joint(result.problem.joint))
    rows = optimised_activities(result.problem, best, gaits, ev)
    for r in rows:  # the figures and verdicts are the table below; the stride flags are not
        if r["flags"]:
            print(f"activity {r['name']}: {'; '.join(r['flags'])}: its energies are not those of steady "
                  "walking")
    print(f"activities ({len(rows)}, verdicts in the JSON's 'activities'): {TRANSITIONS_NOTE}")
    return {"activities": rows, "activity_mix": load_mix(args.activities).to_dict()}


def _several_gaits(args: argparse.Namespace, result: Any, gaits: Any, ev: Any, settings: Any,
                   out: Path) -> str:
    """Each gait's figures for the chosen design (and, with ``--robustness``, the design-A-on-gait-B table);
    written next to the result as ``OUT.gaits.csv`` / ``OUT.robustness.csv``. Returns the text to print."""
    from mjleg.files import atomic_write_text
    from mjleg.optimise.gaits import format_robustness, robustness_csv, robustness_table
    from mjleg.optimise.optimiser import optimise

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


def _stage_paths(args: argparse.Namespace, out: Path, stages: int) -> list[tuple[Path, Path]]:
    """(checkpoint, log) of each relaxation stage: stage 0 as given, stage i with a ``.relax<i>`` suffix."""
    log_path = Path(args.log) if args.log is not None else out.with_name(out.name + ".log.jsonl")
    ckpt0 = Path(args.checkpoint) if args.checkpoint is not None else out.with_name(out.name + ".ckpt.npz")
    paths = [(ckpt0, log_path)]
    for i in range(1, stages):
        suffix = f".relax{i}"
        paths.append((ckpt0.with_name(ckpt0.name.replace(".npz", f"{suffix}.npz")),
                      log_path.with_name(log_path.name + suffix)))
    return paths


def run(args: argparse.Namespace) -> int:
    check_store_flags(args)
    cfg = _optimise_config(args)
    o = cfg.optimise
    default_out = f"optimise-{o.joint}-{o.actuator}-{o.motor}.json"
    out = Path(args.out) if args.out is not None else Path(default_out)
    stages = _optimise_stages(cfg)
    paths = _stage_paths(args, out, len(stages))
    files: dict[str, Path | None] = {"--out": out}
    for i, (ckpt, logp) in enumerate(paths):
        files[f"checkpoint (stage {i})" if i else "--checkpoint"] = ckpt
        files[f"log (stage {i})" if i else "--log"] = logp
    # every output checked and locked before the gait or a rollout
    with claimed_outputs(files, inputs=inputs_of(args)):
        return _run(args, cfg, out, stages, paths)


def _run(args: argparse.Namespace, cfg: Any, out: Path, stages: list[dict[str, float]],
         paths: list[tuple[Path, Path]]) -> int:
    from mjleg.optimise.optimiser import PSOSettings, make_problem

    o = cfg.optimise
    gaits = load_gaits(cfg, args)
    gait = gaits.gaits[0]
    settings = PSOSettings(swarm_size=o.swarm_size, iterations=o.iterations, seed=o.seed)
    problems = [make_problem(o.joint, o.actuator, o.motor, bounds=o.bound_map(),
                             energy_weight=o.energy_weight, power_weight=o.power_weight,
                             **{**problem_settings(cfg), "relax": relax})
                for relax in stages]
    executor = executor_from_args(args)
    if args.seeds != 1 or executor.kind == "dask":
        if len(gaits) > 1:
            raise MjlegError("--seeds and --cluster/--scheduler optimise on one gait; several gaits "
                             "(--gait A B, --gait-variant) run with the local pool (--workers)")
        return _run_seeds(args, cfg, gait, problems, settings, executor, out)
    from mjleg.optimise.gaits import make_evaluator

    with make_evaluator(problems[0], gaits, swarm_size=settings.swarm_size, workers=args.workers) as ev:
        return _run_stages(args, cfg, problems, gaits, ev, settings, out, paths)


def _run_stages(args: argparse.Namespace, cfg: Any, problems: list[Any], gaits: Any, ev: Any,  # noqa: ANN401
                settings: Any, out: Path, paths: list[tuple[Path, Path]]) -> int:  # noqa: ANN401
    """Optimise with each relaxation stage in turn until one is feasible; report and write the result."""
    from mjleg.config import provenance
    from mjleg.optimise.objective import PENALTY_OFFSET
    from mjleg.optimise.optimiser import optimise

    o = cfg.optimise
    result = None
    reused: list[dict[str, str]] = []
    for i, problem in enumerate(problems):
        suffix = "" if i == 0 else f".relax{i}"
        ckpt, logp = paths[i]
        bar = None
        if not args.no_progress:
            from tqdm import tqdm

            bar = tqdm(total=settings.iterations, desc=f"{o.joint} {o.actuator} {o.motor}{suffix}",
                       unit="it", dynamic_ncols=True)

        def progress(rec: Any, bar: Any = bar) -> None:
            if bar is not None:
                bar.n = rec.iteration
                best = (f"{rec.best_cost:.4g}" if rec.best_cost < PENALTY_OFFSET
                        else "no feasible design yet")
                bar.set_postfix(best=best, feasible=f"{100 * rec.feasible_fraction:.0f}%")
                bar.refresh()

        reused += stale_checkpoint(args, ckpt)
        try:
            result = optimise(problem, gaits.gaits[0], settings=settings, checkpoint=ckpt,
                              resume=args.resume, log_path=logp, on_iteration=progress, evaluator=ev,
                              fresh=args.fresh, reuse_stale=args.reuse_stale)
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
    if result is None:
        raise MjlegError("optimize: no optimisation ran")
    print(format_optimisation(result))
    extra = {**provenance(cfg), "gait": gait_provenance(gaits.gaits[0])}
    if len(gaits) > 1:
        extra["gait_set"] = gait_set_provenance(gaits)
    if args.activities is not None:
        extra.update(_activities(args, result, gaits, ev))
    if reused:
        extra["reused_stale_checkpoints"] = reused
    result.write_json(out, extra=extra)
    if len(gaits) > 1:
        print(_several_gaits(args, result, gaits, ev, settings, out))
    print(f"result written to {out} (log {logp}, checkpoint {ckpt})")
    return 0 if result.feasible else 1


def _run_seeds(args: argparse.Namespace, cfg: Any, gait: Any, problems: list[Any], settings: Any,
               executor: Any, out: Path) -> int:
    """``--seeds K`` (or a cluster): one task per seed, finished seeds kept in OUT.tasks for --resume."""
    from mjleg.config import provenance
    from mjleg.optimise.seeds import optimise_seeds

    if args.seeds < 1:
        raise MjlegError(f"--seeds must be ≥ 1, got {args.seeds}")
    seeds = list(range(settings.seed, settings.seed + args.seeds))
    store = task_store(args, out.with_name(out.name + ".tasks"))
    o = cfg.optimise
    try:
        with progress_bar(total=len(seeds), desc=f"{o.joint} {o.actuator} {o.motor} seeds",
                          unit="seed", enabled=not args.no_progress) as step:
            multi = optimise_seeds(
                problems, gait, settings=settings, seeds=seeds, executor=executor, store=store,
                resume=args.resume,
                on_seed=lambda run, done, total: step(1, f"seed {run.seed} cost {run.result.cost:.4g}"))
    except KeyboardInterrupt:
        return interrupted(store, "seeds")
    print("  seed  feasible        cost   E_elec J/stride")
    for r in multi.runs:
        print(f"  {r.seed:4d}  {'yes' if r.result.feasible else 'no':8s} {r.result.cost:11.5g} "
              f"{r.result.metrics['electrical_energy']:12.4f}")
    best = multi.best
    spread = multi.spread()
    print(f"winning seed {best.seed} of {len(seeds)} ({spread['feasible_seeds']} feasible; objective "
          f"min/median/max {spread['objective']['min']:.5g}/{spread['objective']['median']:.5g}/"
          f"{spread['objective']['max']:.5g}; {multi.executor}"
          + (f", {multi.resumed} seeds resumed" if multi.resumed else "") + ")")
    print(format_optimisation(best.result))
    extra = {**provenance(cfg), "gait": gait_provenance(gait), "seeds": multi.to_dict(), **store.provenance()}
    best.result.write_json(out, extra=extra)
    print(f"result written to {out} (finished seeds in {store.folder})")
    return 0 if best.result.feasible else 1
