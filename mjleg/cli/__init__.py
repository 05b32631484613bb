"""Command line: ``mjleg replay`` and the other subcommands.

Each subcommand is a module of this package with ``add_parser(sub)`` and ``run(args) -> int``, listed in
:data:`COMMANDS`. Exit codes:
0 success, 1 a check failed (e.g. ``check-lock`` criteria), 2 bad input (a
:class:`~mjleg.errors.MjlegError`).
Only this module configures logging; the library logs through per-module loggers.
"""

from __future__ import annotations

import argparse
import logging
import sys
import warnings
from collections.abc import Sequence

from mjleg.cli import (
    check_lock,
    compare,
    config,
    gait,
    optimize,
    pareto,
    plot,
    replay,
    study,
    sweep,
    validate_dynamics,
)
from mjleg.errors import MjlegError

__all__ = ["main", "build_parser"]

log = logging.getLogger("mjleg")

#: The subcommands, in ``--help`` order.
COMMANDS = (
    replay,
    check_lock,
    optimize,
    pareto,
    study,
    sweep,
    validate_dynamics,
    compare,
    plot,
    config,
    gait,
)


def version_text() -> str:
    """``mjleg X (python Y, mujoco Z, numpy W)``: what ``--version`` prints."""
    import platform
    from importlib import metadata

    from mjleg import __version__

    libs = []
    for dist in ("mujoco", "numpy", "scipy", "rerun-sdk"):
        try:
            libs.append(f"{dist} {metadata.version(dist)}")
        except metadata.PackageNotFoundError:
            libs.append(f"{dist} not installed")
    return f"mjleg {__version__} (python {platform.python_version()}, {', '.join(libs)})"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mjleg", description=__doc__.splitlines()[0])
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    parser.add_argument("--version", action="version", version=version_text(),
                        help="print mjleg's version and those of the libraries it runs on, and exit")
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING - 10 * min(args.verbose, 2),
                        format="%(levelname)s: %(message)s")
    logging.captureWarnings(True)  # physics warnings (overheating, driver saturation) as one-line log records
    warnings.formatwarning = lambda message, category, *_: f"{category.__name__}: {message}"
    try:
        return int(args.func(args))
    except MjlegError as exc:
        print(f"mjleg: error: {exc}", file=sys.stderr)
        return 2
