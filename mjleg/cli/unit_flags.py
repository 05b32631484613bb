"""The actuation unit a search designs (``--joint``, ``--actuator``, ``--motor``) and its objective
weights."""

from __future__ import annotations

import argparse

from mjleg.cli.config_flags import add_config_args
from mjleg.errors import MjlegError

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
