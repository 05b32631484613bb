"""The run configuration (``--config``), motors (``--motors``) and limits (``--limits``, ``--relax``) flags,
and the configuration they resolve to."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mjleg.cli.design_flags import held_design, note_builtin, positional_design
from mjleg.cli.gait_flags import gait_paths
from mjleg.errors import MjlegError
from mjleg.motors import MOTOR_DATA


def add_config_args(p: argparse.ArgumentParser, *, config_flag: str = "--config") -> None:
    """``--config FILE`` (TOML configuration or any result JSON), ``--motors FILE``, ``--override-motors``."""
    p.add_argument(config_flag, dest="config_file", type=Path, default=None, metavar="FILE",
                   help="run configuration (TOML, see mjleg config init) or any mjleg result to repeat "
                        "(replay, check-lock, optimize JSON; a study case FILE#case=JOINT/CONFIG/MOTOR, a "
                        "sweep or Pareto row FILE#row=N), bringing the design it holds; the flags below "
                        "override it")
    add_motor_args(p)


def add_motor_args(p: argparse.ArgumentParser) -> None:
    """``--motors FILE`` and ``--override-motors`` (user motors extending the built-in catalogue)."""
    p.add_argument("--motors", type=Path, default=None, metavar="FILE",
                   help="user motor file ([motors.<key>] tables) extending the built-in catalogue")
    p.add_argument("--override-motors", action="store_true", default=None,
                   help="let --motors replace built-in motors of the same key (otherwise a clash is refused)")
    p.add_argument("--motor-data", choices=MOTOR_DATA, default=None,
                   help="figures of the paper's three motors: table1 (default, the paper's Table I, as the "
                        "study uses them) or datasheet (the manufacturers' datasheets); [motors] data")


def motor_catalogue(args: argparse.Namespace) -> dict[str, Any]:
    """The built-in catalogue extended by ``--motors`` (a command without a run configuration)."""
    from mjleg.motors import DEFAULT_MOTOR_DATA, run_catalogue

    data = args.motor_data or DEFAULT_MOTOR_DATA
    return run_catalogue(data, args.motors, override=bool(args.override_motors))


def add_limits_args(p: argparse.ArgumentParser, *, relax: bool = False) -> None:
    """``--limits NAME`` (and, with ``relax``, ``--relax CONSTRAINT=FACTOR`` and ``--supply-voltage``)."""
    from mjleg.electrical.feasibility import LIMIT_SETS

    p.add_argument("--limits", default=None, choices=sorted(LIMIT_SETS),
                   help="limit set the design is judged by: paper (default: bus voltage, RMS torque <= "
                        "nominal, peak speed, winding temperature) or strict (paper + the gearhead's "
                        "input-speed and output-torque limits); see docs/optimise.md")
    if relax:
        p.add_argument("--relax", action="append", default=[], metavar="CONSTRAINT=FACTOR",
                       help="multiply a limit of the set by FACTOR >= 1, e.g. rms_torque=1.2 (repeatable)")
        p.add_argument("--supply-voltage", type=float, default=None,
                       help="bus voltage limit [V] (default: [supply] battery_voltage_V, 24)")


def apply_limit_flags(cfg: Any, args: argparse.Namespace) -> Any:  # noqa: ANN401 - mjleg.config.RunConfig
    """``cfg`` with ``--relax`` factors and ``--supply-voltage`` (where the command has them) applied."""
    out = cfg.with_values("limits", **parse_relax_factors(getattr(args, "relax", [])))
    if getattr(args, "supply_voltage", None) is not None:
        out = out.with_values("supply", battery_voltage_V=args.supply_voltage)
    say_overrides(cfg, out)
    return out


def say_overrides(before: Any, after: Any) -> None:  # noqa: ANN401 - mjleg.config.RunConfig
    """Say (stderr) each setting of a configuration restored from a result that flags changed from
    ``before`` to ``after``."""
    from mjleg.config.restore import override_notes

    known = set(override_notes(before.restored, before.to_dict()))
    for note in override_notes(after.restored, after.to_dict()):
        if note not in known:
            print(f"mjleg: note: a flag overrides the result's setting: {note}", file=sys.stderr)


def _restored_config(args: argparse.Namespace) -> tuple[Any, argparse.Namespace, Any]:  # noqa: ANN401
    """``(configuration, args, positional)``: ``--config`` (or the defaults); a positional result without
    ``--config`` is read as ``--config`` is, so that it restores all that made the result, not only its
    design; ``positional`` is a positional design file as read (``None``: none, or read as the result)."""
    from mjleg.config import RunConfig, load_config
    from mjleg.config.restore import restore_warnings
    from mjleg.config.run_config import config_from_held
    from mjleg.electrical.feasibility import relax_text

    design = getattr(args, "design", None)
    positional_only = getattr(args, "config_file", None) is None and design is not None
    held = positional_design(args) if positional_only else None
    if held is not None and held.kind not in ("design", "configuration"):  # read once, as --config
        args = argparse.Namespace(**{**vars(args), "config_file": design, "design": None})
        cfg, held = config_from_held(held, design), None
    elif getattr(args, "config_file", None) is None:
        return RunConfig(), args, held
    else:
        cfg = load_config(args.config_file)
    if cfg.restored is not None:
        r = cfg.restored
        limits = r.configuration["limits"]
        relax = relax_text(dict(sorted(cfg.limits.relax().items()))) or "no relaxation"
        print(f"mjleg: note: repeating {r.source} ({r.kind}): its configuration, motor data "
              f"{cfg.motors.data}, limits {limits['set']} ({relax})", file=sys.stderr)
        files = {"gait": cfg.gait.file if not gait_paths(args) else None,
                 "motors": cfg.motors.file if getattr(args, "motors", None) is None else None}
        for warning in restore_warnings(r, files):
            print(f"mjleg: warning: {warning}", file=sys.stderr)
    return cfg, args, held


def parse_relax(items: Sequence[str], flag: str) -> dict[str, list[float]]:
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


def parse_relax_factors(items: Sequence[str]) -> dict[str, float]:
    """``--relax CONSTRAINT=FACTOR`` items as ``[limits]`` factors (the last of each), names checked."""
    from mjleg.config.sections import CONSTRAINT_NAMES
    from mjleg.errors import OptimiseError

    relax = {k: v[-1] for k, v in parse_relax(items, "--relax").items()}
    for name in relax:
        if name not in CONSTRAINT_NAMES:
            raise OptimiseError(f"relax: unknown constraint {name!r}; constraints: {list(CONSTRAINT_NAMES)}")
    return relax


def resolve_config(args: argparse.Namespace, command: str) -> Any:  # noqa: ANN401 - mjleg.config.RunConfig
    """The run configuration of ``args``: ``--config`` (or the defaults), the gait, motor and design flags
    applied on top, resolved for ``command`` (see :meth:`mjleg.config.RunConfig.resolved`)."""
    from mjleg.datasets import resolve_source

    restored, args, positional = _restored_config(args)
    # the file is validated; whatever is refused from here on came from a flag
    cfg = dataclasses.replace(restored, source="command-line flags")
    paths = gait_paths(args)
    gait = {"file": resolve_source(paths[0]) if paths else None,
            "subject_mass_kg": args.mass, "period_s": args.period, "data_mass_kg": args.data_mass,
            "cutoff_hz": args.cutoff, "derivative": getattr(args, "derivative", None),
            "kinematics": getattr(args, "kinematics", None),
            "torques": getattr(args, "torques", None)}
    cfg = cfg.with_values("gait", **{k: v for k, v in gait.items() if v is not None})
    if args.timestep is not None:
        cfg = cfg.with_values("rollout", timestep=args.timestep)
    if getattr(args, "limits", None) is not None:
        cfg = cfg.with_values("limits", set=args.limits)
    motors = {"file": None if getattr(args, "motors", None) is None else str(Path(args.motors).resolve()),
              "override": getattr(args, "override_motors", None), "data": getattr(args, "motor_data", None)}
    cfg = cfg.with_values("motors", **{k: v for k, v in motors.items() if v is not None})
    if hasattr(args, "overrides"):  # a command that runs one design
        if args.design is None and cfg.design_refusal is not None:
            raise MjlegError(f"--config {cfg.design_refusal}")
        design, from_builtin = held_design(args, base=cfg.design, base_from_builtin=cfg.design_from_builtin,
                                           held=positional)
        cfg = dataclasses.replace(cfg, design_from_builtin=from_builtin, design_refusal=None)
        cfg = cfg.with_design(design)
        note_builtin(from_builtin, args.design or args.config_file)
    else:  # optimize, pareto, study, sweep: the design is only the base of the search
        cfg = dataclasses.replace(cfg, design_from_builtin=(), design_refusal=None)
    say_overrides(restored, cfg)
    return cfg.resolved(command)


def problem_settings(cfg: Any) -> dict[str, Any]:  # noqa: ANN401 - mjleg.config.RunConfig
    """The keyword arguments of :func:`mjleg.optimise.objective.make_problem` that the run configuration
    sets (supply voltage, timestep, motors, electrical options, limit set and relaxation): every search
    scores its designs as a replay of the same configuration does."""
    return {"supply_voltage": cfg.supply.battery_voltage_V, "timestep": cfg.rollout.timestep,
            "motors": cfg.catalogue(), "electrical": cfg.electrical_options(), "limits": cfg.limits.set,
            "relax": cfg.limits.relax()}
