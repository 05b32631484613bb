"""The design a command runs: the positional design file (any mjleg file holding one) and ``--set``."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any

from mjleg.errors import MjlegError


def add_design_args(p: argparse.ArgumentParser, *, config: bool = True) -> None:
    """The positional design and ``--set``; ``config``: the command also has ``--config`` (its help says
    where the default design comes from)."""
    default = ("the --config file's design, else the built-in LPS design" if config
               else "the built-in LPS design")
    p.add_argument("design", nargs="?", default=None,
                   help="design file (TOML or JSON with [knee] and [ankle] tables) or any mjleg result "
                        "holding one: replay, check-lock or optimize JSON, a study case "
                        "(study.json#case=ankle/sea/EC30_4p), a sweep row (sweep.csv#row=12) or a Pareto "
                        f"design (pareto.json#row=0); default: {default}")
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

    design, from_builtin = held_design(args, base=default_design() if base is None else base)
    note_builtin(from_builtin, args.design)
    return design


def held_design(args: argparse.Namespace, *, base: Any, base_from_builtin: Sequence[str] = (),  # noqa: ANN401
                held: Any = None) -> tuple[Any, tuple[str, ...]]:  # noqa: ANN401
    """``(design, the joints or fields it took from the built-in design)``: the positional design file
    (``held``: as already read by :func:`positional_design`), else ``base``, with the --set overrides
    applied."""
    if args.design is not None:
        held = positional_design(args) if held is None else held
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


def note_builtin(names: Sequence[str], source: Any) -> None:  # noqa: ANN401 - a path
    """Say (stderr) which joints or fields of the design came from the built-in design."""
    if names:
        print(f"mjleg: note: {source} does not give {', '.join(names)}: taken from the built-in design "
              "(recorded as design_from_builtin in the JSON)", file=sys.stderr)
