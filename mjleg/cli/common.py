"""Arguments and loaders shared by the subcommands (gait, design, workers, relaxations, Rerun recorder)."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import functools
import json
import os
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from mjleg.errors import MjlegError
from mjleg.sim.gait_format import format_help

#: The gait CSV columns and header keys (epilog of the commands that read a gait).
GAIT_FORMAT_HELP = format_help()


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


def motor_catalogue(args: argparse.Namespace) -> dict[str, Any]:
    """The built-in catalogue extended by ``--motors`` (a command without a run configuration)."""
    from mjleg.motors import user_catalogue

    return user_catalogue(args.motors, override=bool(args.override_motors))


def output_file(text: str) -> Path:
    """argparse type of an output file: a name ending in a separator names a folder, refused (exit 2)."""
    if text.endswith(("/", os.sep)):
        raise argparse.ArgumentTypeError(f"{text!r} names a folder; give a file name")
    return Path(text)


def add_gait_args(
    p: argparse.ArgumentParser, *, kinematics: str = "tabulated", several: bool = False
) -> None:
    """The gait, scaling and rollout flags; ``kinematics`` is the command's default kinematic mode;
    ``several``: ``--gait`` takes several files or folders, with ``--gait-weight`` and ``--gait-variant``
    (optimize, pareto, study: one design on the weighted set)."""
    if several:
        p.add_argument("--gait", type=Path, nargs="+", default=None, metavar="CSV_OR_FOLDER",
                       help="stride CSV(s) from heel contact to the next one, or folders of them (default: "
                            "the --config file's [gait], else the embedded Winter 2009 stride); several: "
                            "one design on the weighted set (objective = weighted mean, constraints on the "
                            "worst gait); columns as in mjleg replay --help and docs/configuration.md")
        p.add_argument("--gait-weight", type=float, action="append", default=[], metavar="W",
                       help="weight of each gait, in order (repeatable; default equal weights)")
        p.add_argument("--gait-variant", action="append", default=[], metavar="mass=KG|period=S",
                       help="add a variant of the first stride rescaled to another subject mass or stride "
                            "period, e.g. --gait-variant mass=90 --gait-variant period=0.95 (repeatable)")
    else:
        p.add_argument("--gait", type=Path, nargs="+", default=None, metavar="CSV",
                       help="stride CSV from heel contact to the next one (default: embedded Winter 2009 "
                            "stride); its columns are named with their unit and sign, e.g. time_s or "
                            "percent_stride, knee_flexion_deg, ankle_dorsiflexion_deg, moments in N·m or "
                            "N·m/kg, thigh_angle_deg, hip_x_m, hip_y_m; the full list of columns and '# key "
                            "= value' header lines is at the end of mjleg replay --help and in "
                            "docs/configuration.md")
    p.add_argument("--mass", type=float, default=None, help="subject mass [kg] (default 75)")
    p.add_argument("--period", type=float, default=None,
                   help="stride period [s], stretching the file's time to it (default: the file's "
                        "'# period_s' "
                        "line, else its time_s span; the embedded stride: 1.06 s, the paper's)")
    p.add_argument("--data-mass", type=float, default=None, help="mass of the gait file's subject [kg]")
    p.add_argument("--cutoff", type=float, default=None,
                   help="low-pass cut-off [Hz] (default: no filter, the paper mentions none; e.g. 8; "
                        "0: none)")
    p.add_argument("--derivative", choices=("central", "spline"), default=None,
                   help="gait derivatives: centred differences (default, the paper's) or spline derivatives")
    p.add_argument("--timestep", type=float, default=None, help="MuJoCo timestep [s] (default 0.001)")
    p.add_argument("--kinematics", choices=("tabulated", "segments"), default=None,
                   help="pose the leg from the tabulated joint angles (paper parity) or from the segment "
                        f"angles with the foot grounded (default: {kinematics}; docs/model.md)")
    p.add_argument("--torques", choices=("gait", "dynamics"), default=None,
                   help="joint torques from the gait data's moments or from MuJoCo inverse dynamics of the "
                        "prosthesis with the measured ground reaction (default: gait; docs/model.md)")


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


def add_strides_arg(p: argparse.ArgumentParser) -> None:
    """``--strides N`` and ``--screenshot PNG`` (both with ``--rrd``)."""
    p.add_argument("--strides", type=_positive_int, default=1, metavar="N",
                   help="with --rrd: strides laid end to end in the recording (default 1)")
    p.add_argument("--screenshot", type=output_file, default=None, metavar="PNG",
                   help="with --rrd: open the recording in a headless Rerun viewer once written, wait until "
                        "it has loaded and save a PNG of the viewer here (needs a Vulkan driver; "
                        "docs/viz.md)")


def screenshot_recording(args: argparse.Namespace) -> None:
    """``--screenshot``: a PNG of ``args.rrd`` in a headless viewer (:mod:`mjleg.viz.screenshot`)."""
    if args.screenshot is None:
        return
    from mjleg.viz.screenshot import screenshot

    print(f"screenshot written to {screenshot(args.rrd, args.screenshot)}")


def check_screenshot_flag(args: argparse.Namespace) -> None:
    """``--screenshot`` needs ``--rrd`` (exit 2 before any work)."""
    if getattr(args, "screenshot", None) is not None and args.rrd is None:
        raise MjlegError("--screenshot needs --rrd (the recording to screenshot)")


#: Actuation configurations; also the values of ``optimize``/``pareto``'s old ``--config`` flag.
ACTUATORS = ("sea", "fss", "lps")


def accept_old_config_flag(args: argparse.Namespace) -> None:
    """``--config sea|fss|lps`` (the old name of ``--actuator``, before ``--config`` named the run
    configuration file): move it to ``args.actuator``."""
    if args.config_file is not None and str(args.config_file) in ACTUATORS:
        if args.actuator is not None:
            raise MjlegError(f"--config {args.config_file} and --actuator {args.actuator}: give the "
                             "actuation configuration once (--actuator)")
        args.actuator, args.config_file = str(args.config_file), None


def _gait_paths(args: argparse.Namespace) -> list[Path]:
    """The ``--gait`` files (folders expanded), ``[]`` without ``--gait``; a command without
    ``--gait-variant`` (replay, check-lock, ...) takes one file and refuses several with a clear error."""
    if args.gait is None:
        return []
    paths = [args.gait] if isinstance(args.gait, (str, Path)) else list(args.gait)
    if not hasattr(args, "gait_variant"):
        if len(paths) > 1 or Path(paths[0]).is_dir():
            raise MjlegError(f"mjleg {getattr(args, 'command', '')}: simulates one gait, got --gait "
                             f"{' '.join(map(str, paths))}; several gaits (files or a folder), --gait-weight "
                             "and --gait-variant are for optimize, pareto and study")
        return [Path(paths[0])]
    from mjleg.search.gaits import gait_files

    return [Path(f) for f in gait_files(paths)]


def load_gaits(cfg: Any, args: argparse.Namespace):  # noqa: ANN201, ANN401 - mjleg.search.gaits.GaitSet
    """The weighted gait set: the configuration's gait first (``cfg.load_gait()``: the first ``--gait`` file
    or the ``[gait]`` file, with its scaling and processing), then the other ``--gait`` files processed the
    same way, then each ``--gait-variant`` (the first gait at another subject mass or stride period)."""
    from mjleg.search.gaits import GaitSet

    files = _gait_paths(args)
    first_name = Path(cfg.gait.file).stem if cfg.gait.file is not None else "winter2009"
    gaits, names = [cfg.load_gait()], [first_name]
    for f in files[1:]:
        gaits.append(cfg.with_values("gait", file=str(f.resolve())).load_gait())
        names.append(f.stem)
    for item in getattr(args, "gait_variant", []):
        key, sep, value = item.partition("=")
        try:
            number = float(value)
        except ValueError:
            number = None
        if not sep or key not in ("mass", "period") or number is None:
            raise MjlegError(f"--gait-variant {item!r}: expected mass=KG or period=S, e.g. mass=90")
        field = "subject_mass_kg" if key == "mass" else "period_s"
        gaits.append(cfg.with_values("gait", **{field: number}).load_gait())
        tag, unit = ("m", "kg") if key == "mass" else ("T", "s")
        names.append(f"{first_name}-{tag}{number:g}{unit}")
    weights = list(getattr(args, "gait_weight", [])) or [1.0] * len(gaits)
    if len(weights) != len(gaits):
        raise MjlegError(f"--gait-weight: {len(weights)} weight(s) for {len(gaits)} gait(s) ({names})")
    return GaitSet(gaits=tuple(gaits), names=tuple(names), weights=tuple(weights))


def gait_set_provenance(gaits: Any) -> list[dict[str, Any]]:  # noqa: ANN401 - mjleg.search.gaits.GaitSet
    """Each gait of a set with its name and weight, for the outputs."""
    return [{"name": n, "weight": w, **gait_provenance(g)}
            for n, w, g in zip(gaits.names, gaits.weights, gaits.gaits, strict=True)]


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {value}")
    return value


def apply_limit_flags(cfg: Any, args: argparse.Namespace) -> Any:  # noqa: ANN401 - mjleg.config.RunConfig
    """``cfg`` with ``--relax`` factors and ``--supply-voltage`` (where the command has them) applied."""
    cfg = cfg.with_values("limits", **parse_relax_factors(getattr(args, "relax", [])))
    if getattr(args, "supply_voltage", None) is not None:
        cfg = cfg.with_values("supply", battery_voltage_V=args.supply_voltage)
    return cfg


def gait_provenance(gait: Any) -> dict[str, Any]:  # noqa: ANN401 - mjleg.sim.gait.Gait
    """What a gait was built from, for the outputs: source, scaling, filter, kinematic mode, torque source."""
    correction = gait.hip_correction
    return {"source": gait.source, "period_s": gait.period, "period_source": gait.period_source,
            "file_time_span_s": gait.file_span_s, "joints": list(gait.joints),
            "force_plate": gait.force_plate, "subject_mass_kg": gait.subject_mass_kg,
            "cutoff_hz": gait.cutoff_hz, "kinematics": gait.kinematics, "torques": gait.torques,
            "hip_correction_max_mm": None if correction is None else 1e3 * float(max(abs(correction)))}


def resolve_config(args: argparse.Namespace, command: str) -> Any:  # noqa: ANN401 - mjleg.config.RunConfig
    """The run configuration of ``args``: ``--config`` (or the defaults), the gait, motor and design flags
    applied on top, resolved for ``command`` (see :meth:`mjleg.config.RunConfig.resolved`)."""
    from mjleg.config import RunConfig, load_config

    cfg = load_config(args.config_file) if getattr(args, "config_file", None) is not None else RunConfig()
    # the file is validated; whatever is refused from here on came from a flag
    cfg = dataclasses.replace(cfg, source="command-line flags")
    paths = _gait_paths(args)
    gait = {"file": str(paths[0].resolve()) if paths else None,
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
              "override": getattr(args, "override_motors", None)}
    cfg = cfg.with_values("motors", **{k: v for k, v in motors.items() if v is not None})
    if hasattr(args, "overrides"):  # a command that runs one design
        if args.design is None and cfg.design_refusal is not None:
            raise MjlegError(f"--config {cfg.design_refusal}")
        design, from_builtin = _held_design(args, base=cfg.design, base_from_builtin=cfg.design_from_builtin)
        cfg = dataclasses.replace(cfg, design_from_builtin=from_builtin, design_refusal=None)
        cfg = cfg.with_design(design)
        _note_builtin(from_builtin, args.design or args.config_file)
    else:  # optimize, pareto, study, sweep: the design is only the base of the search
        cfg = dataclasses.replace(cfg, design_from_builtin=(), design_refusal=None)
    return cfg.resolved(command)


def _note_builtin(names: Sequence[str], source: Any) -> None:  # noqa: ANN401 - a path
    """Say (stderr) which joints or fields of the design came from the built-in design."""
    if names:
        print(f"mjleg: note: {source} does not give {', '.join(names)}: taken from the built-in design "
              "(recorded as design_from_builtin in the JSON)", file=sys.stderr)


def add_design_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("design", nargs="?", default=None,
                   help="design file (TOML or JSON with [knee] and [ankle] tables) or any mjleg result "
                        "holding one: replay, check-lock or optimize JSON, a study case "
                        "(study.json#case=ankle/sea/EC30_4p), a sweep row (sweep.csv#row=12) or a Pareto "
                        "design (pareto.json#row=0); default: the --config file's design, else the built-in "
                        "LPS design")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="JOINT.FIELD=VALUE",
                   help="override one design parameter in SI units (stiffness N·m/rad, angles rad, not "
                        "degrees), e.g. --set ankle.series_stiffness=800 or "
                        "--set ankle.engagement_angle=-0.17 (-0.17 rad = -9.7 deg); repeatable; "
                        "examples/design.toml lists every field")


def parse_value(text: str) -> Any:
    try:
        return json.loads(text)
    except ValueError:
        return text


def positional_design(args: argparse.Namespace) -> Any:  # noqa: ANN401 - mjleg.config.held_design.HeldDesign
    """The design the positional file (any mjleg file holding one, with its ``#`` selector) holds."""
    from mjleg.config.held_design import read_design

    return read_design(args.design)


def load_design_from_args(args: argparse.Namespace, *, base: Any = None):  # noqa: ANN202, ANN401 - LegDesign
    """The positional design file (default ``base``, else the built-in design) with the --set overrides."""
    from mjleg.params import default_design

    design, from_builtin = _held_design(args, base=default_design() if base is None else base)
    _note_builtin(from_builtin, args.design)
    return design


def _held_design(args: argparse.Namespace, *, base: Any, base_from_builtin: Sequence[str] = ()  # noqa: ANN401
                 ) -> tuple[Any, tuple[str, ...]]:
    """``(design, the joints or fields it took from the built-in design)``: the positional design file, else
    ``base``, with the --set overrides applied."""
    if args.design is not None:
        held = positional_design(args)
        design, from_builtin = held.design, tuple(held.from_builtin)
    else:
        design, from_builtin = base, tuple(base_from_builtin)
    return apply_set_overrides(design, args.overrides), from_builtin


def apply_set_overrides(design: Any, overrides: Sequence[str]):  # noqa: ANN201, ANN401 - LegDesign
    """``design`` with the ``--set JOINT.FIELD=VALUE`` overrides applied (validated again)."""
    from mjleg.params import LegDesign

    if not overrides:
        return design
    data = design.to_dict()
    for item in overrides:
        key, sep, value = item.partition("=")
        joint, dot, field = key.partition(".")
        if not sep or not dot or joint not in data:
            raise MjlegError(f"--set {item!r}: expected JOINT.FIELD=VALUE with JOINT knee or ankle")
        if field not in data[joint] or field == "joint":
            raise MjlegError(f"--set {item!r}: unknown field {field!r}; allowed: "
                             f"{sorted(k for k in data[joint] if k != 'joint')}")
        data[joint][field] = parse_value(value)
    return LegDesign.from_dict(data, source="--set")


def recorder(gait: Any = None, catalogue: Mapping[str, Any] | None = None) -> Any:  # noqa: ANN401
    """:func:`mjleg.viz.recorder.record_stride` with the run's motor ``catalogue`` (user motors) bound, or a
    clear error when the viz package or rerun-sdk is missing (or the gait has one joint only: the recorder
    draws both units)."""
    if gait is not None and tuple(gait.joints) != ("knee", "ankle"):
        raise MjlegError(f"--rrd: the Rerun recorder needs a gait with both joints; {gait.source} has "
                         f"{list(gait.joints)} only")
    try:
        from mjleg.viz.recorder import record_stride
    except ImportError as exc:
        raise MjlegError(f"--rrd needs the viz package and rerun-sdk ({exc})") from None
    return functools.partial(record_stride, catalogue=catalogue)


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


def cpus() -> int:
    """CPUs this process may run on (the default worker count)."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # not Linux
        return max(os.cpu_count() or 1, 1)


def add_executor_args(p: argparse.ArgumentParser) -> None:
    """``--cluster local:N`` / ``--scheduler ADDRESS``: run the tasks on Dask instead of the local pool."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--cluster", default=None, metavar="local:N",
                   help="run the tasks on a Dask LocalCluster of N worker processes (needs mjleg[cluster])")
    g.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the tasks on an existing Dask cluster, e.g. tcp://head:8786 (docs/cluster.md)")


def executor_from_args(args: argparse.Namespace):  # noqa: ANN201 - returns mjleg.search.executors.ExecutorSpec
    from mjleg.search.executors import ExecutorSpec, import_distributed, parse_cluster

    n = parse_cluster(args.cluster) if args.cluster is not None else None
    spec = ExecutorSpec(workers=args.workers, scheduler=args.scheduler, cluster_workers=n)
    if spec.kind == "dask":
        import_distributed()  # a clear error before any work when the extra is missing
        import logging

        # distributed logs every connection at INFO (and shutdown races with tracebacks); show them with -vv
        level = logging.DEBUG if getattr(args, "verbose", 0) >= 2 else logging.WARNING
        logging.getLogger("distributed").setLevel(level)
    return spec


@contextlib.contextmanager
def progress_bar(*, total: int, desc: str, unit: str, enabled: bool) -> Iterator[Callable[..., None]]:
    """A tqdm bar (with ETA) as ``step(n=1, postfix=None, total=None)`` (``total``: the bar grows to it when
    more work turns up); closed on exit. ``enabled=False``: no bar."""
    bar = None
    if enabled:
        from tqdm import tqdm

        bar = tqdm(total=total, desc=desc, unit=unit, dynamic_ncols=True)

    def step(n: int = 1, postfix: str | None = None, total: int | None = None) -> None:
        if bar is not None:
            if total is not None and total > bar.total:
                bar.total = total
            if postfix is not None:
                bar.set_postfix_str(postfix)
            bar.update(n)

    try:
        yield step
    finally:
        if bar is not None:
            bar.close()


def add_store_args(p: argparse.ArgumentParser, what: str) -> None:
    """``--fresh`` and ``--reuse-stale``: what a run may do with the finished ``what`` an earlier run left."""
    p.add_argument("--fresh", action="store_true",
                   help=f"discard the finished {what} an earlier run left in --out and start again (only "
                        "mjleg's own result files are removed; without --fresh or --resume such a folder is "
                        "refused)")
    p.add_argument("--reuse-stale", action="store_true",
                   help=f"with --resume: reuse finished {what} written by other mjleg code (another version "
                        "or code digest, see mjleg --version) instead of refusing them; recorded in the "
                        "result files")


def task_store(args: argparse.Namespace, folder: Path) -> Any:  # noqa: ANN401 - mjleg.search.task_store.TaskStore
    """The task store in ``folder`` with ``--fresh`` / ``--reuse-stale`` (checked against ``--resume``)."""
    from mjleg.search.task_store import TaskStore

    check_store_flags(args)
    return TaskStore(folder, fresh=args.fresh, reuse_stale=args.reuse_stale)


def check_store_flags(args: argparse.Namespace) -> None:
    """Refuse ``--fresh`` with ``--resume`` and ``--reuse-stale`` without it."""
    if args.fresh and args.resume:
        raise MjlegError("--fresh discards what --resume would reuse: give one of them")
    if args.reuse_stale and not args.resume:
        raise MjlegError("--reuse-stale only applies with --resume")


def stale_checkpoint(args: argparse.Namespace, ckpt: Path) -> list[dict[str, str]]:
    """``[{"file", "mjleg", "code"}]`` when ``--resume --reuse-stale`` continues a checkpoint written by other
    code (for the result's provenance; read before the run rewrites it), else ``[]``."""
    if not (args.resume and args.reuse_stale):
        return []
    from mjleg.search.swarm import checkpoint_producer

    who = checkpoint_producer(ckpt)
    return [] if who is None else [{"file": str(ckpt), "mjleg": who.version, "code": who.digest}]


def interrupted(store: Any, what: str) -> int:
    """Say what an interrupted task run kept (``store``: a TaskStore) and how to resume; exit code 130."""
    print(f"mjleg: interrupted; {len(store.keys())} finished {what} kept in {store.folder}, rerun the same "
          "command with --resume", file=sys.stderr)
    return 130


def add_unit_args(p: argparse.ArgumentParser) -> None:
    """``--joint``, ``--actuator``, ``--motor`` and the run configuration (``--config FILE``; ``--config
    sea|fss|lps`` is still read as ``--actuator``, see :func:`accept_old_config_flag`): the actuation unit a
    command designs (sweep); :func:`actuator_from_args` gives the actuator."""
    p.add_argument("--joint", required=True, choices=["knee", "ankle"])
    p.add_argument("--actuator", default=None, choices=ACTUATORS,
                   help="actuation configuration (required): ankle sea, fss, lps; knee sea (SEA+FSS stop), "
                        "lps (--config sea|fss|lps is the older spelling)")
    p.add_argument("--motor", default="EC30_4p",
                   help="motor key (EC30_4p, EC22_4p, FH3274_BP4, or a --motors key) or the paper's name "
                        "(EC30-4p, EC22-4p, BP3274-4p); default EC30_4p")
    add_config_args(p)


def actuator_from_args(args: argparse.Namespace) -> str:
    """The ``--actuator`` of a command with :func:`add_unit_args` (``--config sea`` accepted)."""
    accept_old_config_flag(args)
    if args.actuator is None:
        raise MjlegError(f"mjleg {getattr(args, 'command', '')}: --actuator sea|fss|lps is required")
    return str(args.actuator)


def add_weight_args(p: argparse.ArgumentParser) -> None:
    """``--energy-weight`` [1/J] and ``--power-weight`` [1/W] of the objective (optimize, sweep)."""
    p.add_argument("--energy-weight", type=float, default=1.0, help="weight of the energy per stride [1/J]")
    p.add_argument("--power-weight", type=float, default=0.01,
                   help="weight of the peak electrical power [1/W]")
@contextlib.contextmanager
def claimed_outputs(
    files: Mapping[str, Path | None], *, folders: Mapping[str, Path | None] | None = None
) -> Iterator[None]:
    """Check every output before any work (exit 2 naming the path and the reason) and hold an advisory lock
    on each until the command ends; a stale lock of a run that is gone is taken over with a note."""
    from mjleg.files import locked_outputs

    notes: list[str] = []
    with locked_outputs(files, folders=folders, notes=notes):
        for note in notes:
            print(f"mjleg: note: {note}", file=sys.stderr)
        yield
