"""``mjleg pareto``: NSGA-II trade-off front of one joint's design, energy per stride vs peak power."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from mjleg.cli.config_flags import (
    add_config_args,
    add_limits_args,
    apply_limit_flags,
    problem_settings,
    resolve_config,
)
from mjleg.cli.gait_flags import add_gait_args, gait_provenance, gait_set_provenance, load_gaits
from mjleg.cli.output_flags import claimed_outputs, inputs_of
from mjleg.cli.run_flags import add_store_args, check_store_flags, cpus, stale_checkpoint
from mjleg.cli.unit_flags import ACTUATORS, accept_old_config_flag
from mjleg.errors import MjlegError


def add_parser(sub: Any) -> None:
    """Register ``mjleg pareto`` on the subparsers ``sub``."""
    p = sub.add_parser("pareto", help="NSGA-II front of one joint's design: electrical energy per stride vs "
                                      "filtered peak electrical power, under the optimiser's constraints")
    p.add_argument("--joint", default=None, choices=["knee", "ankle"],
                   help="joint (default: [optimise] joint, ankle)")
    p.add_argument("--actuator", default=None, choices=ACTUATORS,
                   help="actuation configuration: ankle sea, fss, lps; knee sea (SEA+FSS stop), lps "
                        "(default: [optimise] actuator; --config sea|fss|lps is the older name)")
    p.add_argument("--motor", default=None,
                   help="motor key (EC30_4p, EC22_4p, FH3274_BP4, or a --motors key) or the paper's name "
                        "(EC30-4p, EC22-4p, BP3274-4p); default: [optimise] motor, EC30_4p")
    add_config_args(p)
    p.add_argument("--bound", dest="bounds", action="append", default=[], metavar="[JOINT.]NAME=LOW:HIGH",
                   help="override a parameter's bounds (SI units, rad), e.g. knee.reduction=150:600 "
                        "(on top of the --config file's [optimise] bounds)")
    add_limits_args(p, relax=True)
    p.add_argument("--population", type=int, default=40, help="designs per generation (default 40)")
    p.add_argument("--generations", type=int, default=50, help="generations (default 50)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0): same seed, same front")
    p.add_argument("--optimum", type=Path, default=None, metavar="RESULT.json",
                   help="a `mjleg optimize` result of the same problem: mark its weighted-sum optimum and "
                        "report its distance to the front")
    p.add_argument("--workers", type=int, default=cpus(),
                   help=f"worker processes (default: the CPUs available, here {cpus()}; result independent)")
    p.add_argument("--out", default=None, help="output stem: STEM.csv, STEM.png, STEM.json "
                                               "(default pareto-JOINT-CONFIG-MOTOR)")
    p.add_argument("--checkpoint", default=None, help="checkpoint file (default STEM.ckpt.npz)")
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint of an interrupted run")
    add_store_args(p, "generations (an unfinished checkpoint)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_gait_args(p, several=True)
    p.set_defaults(func=run)


def read_optimum(path: Path, problem: Any = None) -> dict[str, float]:  # noqa: ANN401 - a Problem
    """Energy, peak power and weights of a ``mjleg optimize`` result file; with ``problem`` (the front's),
    an optimum of another joint, configuration, motor, limit set or relaxation is refused (exit 2): it
    cannot be set on this front."""
    from mjleg.params import read_text_file
    from mjleg.reading import parse_json

    text = read_text_file(path, what="optimize result", error=MjlegError)
    data = parse_json(text, source=f"--optimum {path}", error=MjlegError)
    try:
        o = data["objective"]
        if problem is not None:
            _check_same_problem(path, data, problem)
        return {"electrical_energy": float(o["electrical_energy_J"]),
                "peak_electrical_power": float(o["peak_electrical_power_W"]),
                "energy_weight": float(o["energy_weight_per_J"]),
                "power_weight": float(o["power_weight_per_W"]),
                "feasible": bool(data.get("feasible", False))}
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise MjlegError(f"--optimum {path}: not a readable `mjleg optimize` result ({exc})") from None


def _check_same_problem(path: Path, data: dict[str, Any], problem: Any) -> None:  # noqa: ANN401 - a Problem
    """Refuse an ``--optimum`` computed for another problem than the front's, naming what differs."""
    ours = {"joint": getattr(problem.joint, "value", problem.joint),
            "config": getattr(problem.space.config, "value", problem.space.config),
            "motor": problem.motor.key, "limits": problem.limits,
            "relax": {k: v for k, v in dict(problem.relax).items() if v != 1.0}}
    theirs = {"joint": data.get("joint"), "config": data.get("config"), "motor": data.get("motor"),
              "limits": data.get("limits"),
              "relax": {k: v for k, v in dict(data.get("relax") or {}).items() if v != 1.0}}
    differ = [f"{k} {theirs[k]!r} (the optimum) vs {ours[k]!r} (this front)" for k in ours
              if ours[k] != theirs[k]]  # the relaxations compared as mappings, in any order
    if differ:
        raise MjlegError(f"--optimum {path}: computed for another problem: {'; '.join(differ)}; give an "
                         "optimum of the same joint, configuration, motor, limit set and relaxation")


def format_front(result: Any, optimum: dict[str, float] | None) -> str:
    """Plain-text summary of a :class:`~mjleg.optimise.pareto.ParetoResult`."""
    from mjleg.optimise.pareto import optimum_distance

    p = result.problem
    lines = [f"{p.joint} {p.space.config.value} with {p.space.motor}: {len(result.x)} designs on the front "
             f"({int(result.archive_feasible.sum())} feasible of {len(result.archive_x)} evaluated)"]
    if len(result.x):
        names = p.space.names
        lines.append("  " + "  ".join(f"{n:>18s}" for n in (*names, "E_elec J", "peak P_e W")))
        for x, f in zip(result.x, result.objectives, strict=True):
            lines.append("  " + "  ".join(f"{v:18.5g}" for v in (*x, *f)))
    if optimum is not None and len(result.x):
        point = (optimum["electrical_energy"], optimum["peak_electrical_power"])
        d = optimum_distance(result, point)
        lines.append(f"  weighted-sum optimum: E {optimum['electrical_energy']:.3f} J, peak "
                     f"{optimum['peak_electrical_power']:.1f} W; distance to the front {d:.3f} (fractions "
                     "of the feasible designs' extent)")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    check_store_flags(args)
    accept_old_config_flag(args)
    cfg = apply_limit_flags(resolve_config(args, "optimize"), args)
    given = {k: v for k, v in {"joint": args.joint, "actuator": args.actuator, "motor": args.motor}.items()
             if v is not None}
    if given.get("joint") == "knee" and "actuator" not in given and cfg.optimise.actuator == "fss":
        given["actuator"] = "sea"  # the knee's SEA has the FSS stop: no separate "fss"
    o = cfg.with_values("optimise", **given).optimise
    args.joint, args.actuator, args.motor = o.joint, o.actuator, o.motor
    default_stem = f"pareto-{args.joint}-{args.actuator}-{args.motor}"
    stem = Path(args.out) if args.out is not None else Path(default_stem)
    ckpt = Path(args.checkpoint) if args.checkpoint is not None else stem.with_name(stem.name + ".ckpt.npz")
    outputs = {f"--out ({ext})": stem.with_suffix(f".{ext}") for ext in ("csv", "png", "json")}
    # checked and locked before any rollout
    with claimed_outputs({**outputs, "--checkpoint": ckpt}, inputs=inputs_of(args)):
        return _run(args, cfg, stem, ckpt)


def _run(args: argparse.Namespace, cfg: Any, stem: Path, ckpt: Path) -> int:
    from mjleg.optimise.gaits import make_evaluator
    from mjleg.optimise.objective import make_problem
    from mjleg.optimise.pareto import ParetoSettings, run_pareto, write_outputs
    from mjleg.optimise.space import parse_bound

    gaits = load_gaits(cfg, args)
    bounds = {k: (lo, hi) for k, lo, hi in cfg.optimise.bounds}
    bounds.update(dict(parse_bound(b) for b in args.bounds))
    problem = make_problem(args.joint, args.actuator, args.motor, bounds=bounds, **problem_settings(cfg))
    settings = ParetoSettings(population=args.population, generations=args.generations, seed=args.seed)
    optimum = read_optimum(args.optimum, problem) if args.optimum is not None else None
    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(total=settings.generations, desc=f"pareto {args.joint} {args.actuator}", unit="gen",
                   dynamic_ncols=True)

    def progress(gen: int, total: int) -> None:
        if bar is not None:
            bar.n = gen
            bar.refresh()

    reused = stale_checkpoint(args, ckpt)
    try:
        with make_evaluator(problem, gaits, swarm_size=settings.population, workers=args.workers) as ev:
            result = run_pareto(problem, settings=settings, checkpoint=ckpt, resume=args.resume,
                                on_generation=progress, evaluator=ev, fresh=args.fresh,
                                reuse_stale=args.reuse_stale)
    except KeyboardInterrupt:
        print(f"mjleg: interrupted; checkpoint {ckpt} kept, rerun the same command with --resume",
              file=sys.stderr)
        return 130
    finally:
        if bar is not None:
            bar.close()
    from mjleg.config import provenance

    extra = {**provenance(cfg), "gait": gait_provenance(gaits.gaits[0])}
    if len(gaits) > 1:
        extra["gait_set"] = gait_set_provenance(gaits)
    if reused:
        extra["reused_stale_checkpoints"] = reused
    written = write_outputs(result, stem, optimum=optimum, extra=extra)
    print(format_front(result, optimum))
    print(f"front written to {written['csv']}, {written['png']} and {written['json']} (checkpoint {ckpt})")
    if not len(result.x):
        print("NO FEASIBLE DESIGN: the front is empty; relax a limit (--relax) or widen the bounds")
        return 1
    return 0
