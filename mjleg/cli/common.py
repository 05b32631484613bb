"""Arguments and loaders shared by the subcommands (gait, design, workers, relaxations, Rerun recorder)."""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mjleg.errors import MjlegError


def add_gait_args(p: argparse.ArgumentParser, *, kinematics: str = "tabulated") -> None:
    """The gait options; ``kinematics`` is the command's default kinematic mode."""
    p.add_argument("--gait", type=Path, nargs="+", default=None, metavar="CSV_OR_FOLDER",
                   help="stride CSV (default: embedded Winter 2009 stride); optimize, pareto and study take "
                        "several files or a folder of them (one design on the weighted set)")
    p.add_argument("--gait-weight", type=float, action="append", default=[], metavar="W",
                   help="weight of each gait, in order (repeatable; default equal weights)")
    p.add_argument("--gait-variant", action="append", default=[], metavar="mass=KG|period=S",
                   help="add a variant of the (first) stride rescaled to another subject mass or stride "
                        "period, e.g. --gait-variant mass=90 --gait-variant period=0.95 (repeatable)")
    p.add_argument("--mass", type=float, default=75.0, help="subject mass [kg] (default 75)")
    p.add_argument("--period", type=float, default=1.06, help="stride period [s] (default 1.06)")
    p.add_argument("--data-mass", type=float, default=None, help="mass of the gait file's subject [kg]")
    p.add_argument("--cutoff", type=float, default=None,
                   help="low-pass cut-off [Hz] (default 8; 0 disables the filter)")
    p.add_argument("--timestep", type=float, default=1e-3, help="MuJoCo timestep [s] (default 0.001)")
    p.add_argument("--kinematics", choices=("tabulated", "segments"), default=kinematics,
                   help="pose the leg from the tabulated joint angles (paper parity) or from the segment "
                        f"angles with the foot grounded (default: {kinematics}; docs/model.md)")
    p.add_argument("--torques", choices=("gait", "dynamics"), default="gait",
                   help="joint torques from the gait data's moments or from MuJoCo inverse dynamics of the "
                        "prosthesis with the measured ground reaction (default: gait; docs/model.md)")


def add_problem_args(p: argparse.ArgumentParser) -> None:
    """What one joint's search optimises (``optimize``, ``pareto``): joint, configuration, motor."""
    p.add_argument("--joint", required=True, choices=["knee", "ankle"])
    p.add_argument("--config", required=True, help="ankle: sea, fss, lps; knee: sea (SEA+FSS stop), lps")
    p.add_argument("--motor", default="EC30-4p", help="motor key or paper name (EC30-4p, EC22-4p, BP3274-4p)")


def add_design_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("design", nargs="?", type=Path, default=None,
                   help="design file (TOML or JSON with [knee] and [ankle] tables; "
                        "default: built-in LPS design)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="JOINT.FIELD=VALUE",
                   help="override one design parameter, e.g. --set ankle.series_stiffness=800 (repeatable)")


def _gait_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    from mjleg.sim.gait import DEFAULT_CUTOFF_HZ

    cutoff = DEFAULT_CUTOFF_HZ if args.cutoff is None else (None if args.cutoff == 0 else args.cutoff)
    return {"kinematics": args.kinematics, "torques": args.torques, "data_mass_kg": args.data_mass,
            "cutoff_hz": cutoff}


def load_gait_from_args(args: argparse.Namespace):  # noqa: ANN202 - returns mjleg.sim.gait.Gait
    """The one gait of a command that simulates a single stride (refuses several ``--gait`` files)."""
    from mjleg.sim.kinematics import load_stride

    paths = list(args.gait or [])
    if len(paths) > 1 or getattr(args, "gait_variant", None) or getattr(args, "gait_weight", None):
        raise MjlegError(f"mjleg {args.command} simulates one gait; several gaits, --gait-weight and "
                         "--gait-variant are for optimize, pareto and study")
    return load_stride(paths[0] if paths else None, subject_mass_kg=args.mass, period_s=args.period,
                       **_gait_kwargs(args))


def load_gaits_from_args(args: argparse.Namespace):  # noqa: ANN202 - returns mjleg.search.gaits.GaitSet
    """The weighted gait set of ``--gait`` (files or folders), ``--gait-variant`` and ``--gait-weight``."""
    from mjleg.search.gaits import GaitSet, gait_files
    from mjleg.sim.kinematics import load_stride

    files = gait_files(args.gait) if args.gait else [None]
    kw = _gait_kwargs(args)
    gaits = [load_stride(f, subject_mass_kg=args.mass, period_s=args.period, **kw) for f in files]
    names = [Path(f).stem if f is not None else "winter2009" for f in files]
    for item in args.gait_variant:
        key, sep, value = item.partition("=")
        try:
            number = float(value)
        except ValueError:
            number = None
        if not sep or key not in ("mass", "period") or number is None:
            raise MjlegError(f"--gait-variant {item!r}: expected mass=KG or period=S, e.g. mass=90")
        mass, period = (number, args.period) if key == "mass" else (args.mass, number)
        gaits.append(load_stride(files[0], subject_mass_kg=mass, period_s=period, **kw))
        names.append(f"{names[0]}-{'m' if key == 'mass' else 'T'}{number:g}{'kg' if key == 'mass' else 's'}")
    weights = list(args.gait_weight) or [1.0] * len(gaits)
    if len(weights) != len(gaits):
        raise MjlegError(f"--gait-weight: {len(weights)} weight(s) for {len(gaits)} gait(s) ({names})")
    return GaitSet(gaits=tuple(gaits), names=tuple(names), weights=tuple(weights))


def gait_provenance(gait: Any) -> dict[str, Any]:
    """What a gait was built from, for the outputs: source, scaling, filter, kinematic mode, torque source."""
    correction = gait.hip_correction
    return {"source": gait.source, "period_s": gait.period, "subject_mass_kg": gait.subject_mass_kg,
            "cutoff_hz": gait.cutoff_hz, "kinematics": gait.kinematics, "torques": gait.torques,
            "hip_correction_max_mm": None if correction is None else 1e3 * float(max(abs(correction)))}


def parse_value(text: str) -> Any:
    try:
        return json.loads(text)
    except ValueError:
        return text


def load_design_from_args(args: argparse.Namespace):  # noqa: ANN202 - returns mjleg.params.LegDesign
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
            data[joint][field] = parse_value(value)
        design = LegDesign.from_dict(data, source="--set")
    return design


def recorder() -> Any:
    """:func:`mjleg.viz.recorder.record_stride`, or a clear error when the viz package or rerun-sdk is
    missing."""
    try:
        from mjleg.viz.recorder import record_stride
    except ImportError as exc:
        raise MjlegError(f"--rrd needs the viz package and rerun-sdk ({exc})") from None
    return record_stride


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


def add_limits_args(p: argparse.ArgumentParser, *, relax: bool = False) -> None:
    """``--limits NAME`` (and, with ``relax``, ``--relax CONSTRAINT=FACTOR`` and ``--supply-voltage``)."""
    from mjleg.electrical.feasibility import DEFAULT_LIMITS, LIMIT_SETS

    p.add_argument("--limits", default=DEFAULT_LIMITS, choices=sorted(LIMIT_SETS),
                   help="limit set the design is judged by: paper (default: bus voltage, RMS torque <= "
                        "nominal, peak speed, winding temperature) or strict (paper + the gearhead's "
                        "input-speed and output-torque limits); see docs/optimise.md")
    if relax:
        p.add_argument("--relax", action="append", default=[], metavar="CONSTRAINT=FACTOR",
                       help="multiply a limit of the set by FACTOR >= 1, e.g. rms_torque=1.2 (repeatable)")
        p.add_argument("--supply-voltage", type=float, default=24.0,
                       help="bus voltage limit [V] (default 24)")


def limits_from_args(args: argparse.Namespace) -> Any:
    """The :class:`~mjleg.electrical.feasibility.LimitSet` of ``--limits``, ``--relax`` and
    ``--supply-voltage``."""
    from mjleg.electrical.feasibility import limit_set

    relax = {k: v[-1] for k, v in parse_relax(getattr(args, "relax", []), "--relax").items()}
    return limit_set(args.limits, relax=relax, supply_voltage=getattr(args, "supply_voltage", 24.0))


def cpus() -> int:
    """CPUs this process may run on (the default worker count)."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # not Linux
        return max(os.cpu_count() or 1, 1)
