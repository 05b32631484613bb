"""Command line: ``mjleg replay`` and the other subcommands.

Each subcommand is a module of this package with ``add_parser(sub)`` and ``run(args) -> int``, listed in
:data:`COMMANDS`. Exit codes (:data:`EXIT_CODES`, also in ``--help`` and ``docs/reliability.md``):
0 success; 1 the answer is no (a ``check-lock`` criterion failed, ``optimize`` found no feasible design);
2 bad input or an unusable output path (a :class:`~mjleg.errors.MjlegError` or an operating-system error on
a file, printed as one line); 3 internal error (a bug: one line, and ``--debug`` prints the traceback);
130 interrupted. Only this module configures logging; the library logs through per-module loggers.
"""

from __future__ import annotations

import argparse
import logging
import sys
import traceback
import warnings
from collections.abc import Sequence
from typing import Any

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

__all__ = ["main", "build_parser", "EXIT_CODES"]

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
    """``mjleg X (code D; python Y, mujoco Z, numpy W)``: what ``--version`` prints; ``D`` is the code digest
    every stored task result records (:func:`mjleg.identity.code_identity`)."""
    import platform
    from importlib import metadata

    from mjleg.identity import code_identity

    libs = []
    for dist in ("mujoco", "numpy", "scipy", "rerun-sdk"):
        try:
            libs.append(f"{dist} {metadata.version(dist)}")
        except metadata.PackageNotFoundError:
            libs.append(f"{dist} not installed")
    me = code_identity()
    return f"mjleg {me.version} (code {me.short}; python {platform.python_version()}, {', '.join(libs)})"

#: Exit status -> meaning (a contract for scripts).
EXIT_CODES = {
    0: "success",
    1: "the answer is no: a check-lock criterion failed, optimize found no feasible design, or pareto's "
       "front is empty",
    2: "bad input (gait, design, motor, option), an unusable output path, or stored work a run may not use "
       "or overwrite as asked (see --resume, --fresh, --reuse-stale); nothing was written",
    3: "internal error (a bug); rerun with --debug for the traceback",
    130: "interrupted (Ctrl-C); optimize keeps its checkpoint, study, sweep and optimize --seeds their "
         "finished tasks, for --resume",
}


def exit_codes_epilog() -> str:
    return "exit codes:\n" + "\n".join(f"  {code:<4d}{text}" for code, text in EXIT_CODES.items())


class Parser(argparse.ArgumentParser):
    """An argument parser that takes no abbreviation of a long option (``--motor`` is never ``--motors``);
    its subcommand parsers are of this class too."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:  # noqa: ANN401 - argparse's own arguments
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)


#: The first line of ``mjleg --help``.
DESCRIPTION = ("mjleg: MuJoCo simulation and design optimisation of energy-efficient powered knee-ankle "
               "prostheses (replay a stride, check the lock, optimise, run the paper's study).")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="mjleg", description=DESCRIPTION,
                                     epilog=exit_codes_epilog(),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    parser.add_argument("--version", action="version", version=version_text(),
                        help="print mjleg's version, the digest of its code and the versions of the "
                             "libraries it runs on, and exit")
    parser.add_argument("--debug", action="store_true",
                        help="print the full traceback of an internal error (exit 3)")
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    for p in sub.choices.values():
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                       help="print the full traceback of an internal error (exit 3)")
        p.epilog = (f"{p.epilog}\n\n" if p.epilog else "") + exit_codes_epilog()
        p.formatter_class = argparse.RawDescriptionHelpFormatter
    return parser


#: The flag that sets each configuration key (an error about a value a flag gave names the flag).
FLAG_OF_KEY = {
    "[gait] subject_mass_kg": "--mass", "[gait] period_s": "--period", "[gait] data_mass_kg": "--data-mass",
    "[gait] cutoff_hz": "--cutoff", "[rollout] timestep": "--timestep", "[optimise] swarm_size": "--swarm",
    "[optimise] iterations": "--iterations", "[optimise] seed": "--seed",
    "[supply] battery_voltage_V": "--supply-voltage",
}


def flag_words(message: str) -> str:
    """``message`` with a value refused from the command line named by its flag
    (``command-line flags: [gait] data_mass_kg = 5 ...`` → ``--data-mass 5 ...``)."""
    prefix = "command-line flags: "
    if not message.startswith(prefix):
        return message
    rest = message[len(prefix):]
    for key, flag in FLAG_OF_KEY.items():
        if rest.startswith(key):
            return flag + rest[len(key):].replace(" = ", " ", 1).replace(" must be", ": must be", 1)
    return rest


def main(argv: Sequence[str] | None = None) -> int:
    from mjleg.cli.encoding import install

    install(sys.stdout, sys.stderr)  # a terminal without N·m, °, ×: ASCII spellings, never an encoding error
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING - 10 * min(args.verbose, 2),
                        format="%(levelname)s: %(message)s")
    logging.captureWarnings(True)  # physics warnings (overheating, driver saturation) as one-line log records
    warnings.formatwarning = lambda message, category, *_: f"{category.__name__}: {message}"
    try:
        return int(args.func(args))
    except MjlegError as exc:
        print(f"mjleg: error: {flag_words(str(exc))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mjleg: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:  # the environment (a file, the disk), not a bug
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"mjleg: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - the top-level handler: no traceback reaches a user
        if args.debug:
            traceback.print_exc()
        where = "" if args.debug else "; rerun with --debug for the traceback"
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        print(f"mjleg: internal error: {type(exc).__name__}: {first}{where} (please report it)",
              file=sys.stderr)
        return 3
