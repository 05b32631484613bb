"""The gait flags (``--gait``, scaling, filtering, kinematics, torques) and the gait set they load."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from mjleg.errors import MjlegError
from mjleg.sim.gait_format import format_help

#: The gait CSV columns and header keys (epilog of the commands that read a gait).
GAIT_FORMAT_HELP = format_help()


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


def add_activities_arg(p: argparse.ArgumentParser) -> None:
    """``--activities MIX``: a day's activities and their share of its strides (:mod:`mjleg.datasets.mix`)."""
    p.add_argument("--activities", type=Path, default=None, metavar="MIX",
                   help="activity mix (TOML: [[activity]] name, gait (any --gait source, e.g. "
                        "FILE.parquet#task=stair_ascent), share of the day's strides; docs/howto/"
                        "activities.md): each activity's energy, peaks and verdict and the day's battery "
                        "energy and autonomy (replay), one design on the weighted mix with constraints on "
                        "the worst activity (optimize, study)")


def activity_set(cfg: Any, mix: Any) -> Any:  # noqa: ANN401 - RunConfig, ActivityMix -> GaitSet
    """The gait set of an activity mix: each activity's gait processed as the configuration's ``[gait]``
    (mass, period, filter, kinematics), named after the activity, weighted by its share."""
    from mjleg.optimise.gaits import GaitSet

    gaits = tuple(cfg.with_values("gait", file=a.gait).load_gait() for a in mix.activities)
    return GaitSet(gaits=gaits, names=tuple(a.name for a in mix.activities),
                   weights=tuple(a.share for a in mix.activities))


def gait_paths(args: argparse.Namespace) -> list[Path]:
    """The ``--gait`` files (folders expanded), ``[]`` without ``--gait``; a command without
    ``--gait-variant`` (replay, check-lock, ...) takes one file and refuses several with a clear error."""
    if args.gait is None:
        return []
    from mjleg.datasets import dataset_source

    paths = [args.gait] if isinstance(args.gait, (str, Path)) else list(args.gait)
    if not hasattr(args, "gait_variant"):
        if len(paths) > 1 or (Path(paths[0]).is_dir() and dataset_source(paths[0]) is None):
            raise MjlegError(f"mjleg {getattr(args, 'command', '')}: simulates one gait, got --gait "
                             f"{' '.join(map(str, paths))}; several gaits (files or a folder), --gait-weight "
                             "and --gait-variant are for optimize, pareto and study")
        return [Path(paths[0])]
    from mjleg.optimise.gaits import gait_files

    return [Path(f) for f in gait_files(paths)]


def load_gaits(cfg: Any, args: argparse.Namespace):  # noqa: ANN201, ANN401 - mjleg.optimise.gaits.GaitSet
    """The weighted gait set: the configuration's gait first (``cfg.load_gait()``: the first ``--gait`` file
    or the ``[gait]`` file, with its scaling and processing), then the other ``--gait`` files processed the
    same way, then each ``--gait-variant`` (the first gait at another subject mass or stride period)."""
    from mjleg.datasets import resolve_source, source_label
    from mjleg.optimise.gaits import GaitSet

    if getattr(args, "activities", None) is not None:
        from mjleg.datasets.mix import load_mix

        if args.gait is not None or getattr(args, "gait_variant", []) or getattr(args, "gait_weight", []):
            raise MjlegError("--activities names the gaits and their weights; leave out --gait, "
                             "--gait-weight and --gait-variant")
        return activity_set(cfg, load_mix(args.activities))
    files = gait_paths(args)
    first_name = source_label(cfg.gait.file) if cfg.gait.file is not None else "winter2009"
    gaits, names = [cfg.load_gait()], [first_name]
    for f in files[1:]:
        gaits.append(cfg.with_values("gait", file=resolve_source(f)).load_gait())
        names.append(source_label(f))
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


def gait_set_provenance(gaits: Any) -> list[dict[str, Any]]:  # noqa: ANN401 - mjleg.optimise.gaits.GaitSet
    """Each gait of a set with its name and weight, for the outputs."""
    return [{"name": n, "weight": w, **gait_provenance(g)}
            for n, w, g in zip(gaits.names, gaits.weights, gaits.gaits, strict=True)]


def gait_provenance(gait: Any) -> dict[str, Any]:  # noqa: ANN401 - mjleg.sim.gait.Gait
    """What a gait was built from, for the outputs: source, scaling, filter, kinematic mode, torque source."""
    correction = gait.hip_correction
    dataset = {} if gait.origin is None else {"dataset": gait.origin.to_dict()}
    return {**dataset, "source": gait.source, "period_s": gait.period, "period_source": gait.period_source,
            "file_time_span_s": gait.file_span_s, "joints": list(gait.joints),
            "force_plate": gait.force_plate, "subject_mass_kg": gait.subject_mass_kg,
            "cutoff_hz": gait.cutoff_hz, "kinematics": gait.kinematics, "torques": gait.torques,
            "hip_correction_max_mm": None if correction is None else 1e3 * float(max(abs(correction)))}
