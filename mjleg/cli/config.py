"""``mjleg config``: write the commented default configuration (``init``), print a resolved one (``show``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from mjleg.cli.output_flags import claimed_outputs, inputs_of, output_file


def add_parser(sub: Any) -> None:
    """Register ``mjleg config init`` and ``mjleg config show`` on the subparsers ``sub``."""
    p = sub.add_parser("config", help="run configuration: write the commented template, show a resolved one")
    actions = p.add_subparsers(dest="action", required=True)
    init = actions.add_parser(
        "init",
        help="write the complete default configuration, with every key's unit and allowed range as a comment",
    )
    init.add_argument("--out", type=output_file, default=None,
                      help="file to write (default: standard output)")
    init.add_argument("--force", action="store_true", help="overwrite an existing --out file")
    init.set_defaults(func=run_init)
    show = actions.add_parser(
        "show", help="print the resolved configuration (TOML) of --config FILE, or the defaults"
    )
    show.add_argument(
        "--config",
        dest="config_file",
        type=Path,
        default=None,
        metavar="FILE",
        help="configuration (TOML) or any result JSON",
    )
    show.add_argument(
        "--for",
        dest="command",
        default=None,
        choices=["replay", "check-lock", "optimize", "study", "study-quick"],
        help="fill in that command's defaults (timestep, swarm, iterations, relaxation steps)",
    )
    show.set_defaults(func=run_show)


def run_init(args: argparse.Namespace) -> int:
    from mjleg.config import template
    from mjleg.errors import ConfigError
    from mjleg.files import atomic_write_text

    text = template()
    if args.out is None:
        sys.stdout.write(text)
        return 0
    # a folder, an unwritable place or a locked file: exit 2
    with claimed_outputs({"--out": args.out}, inputs=inputs_of(args)):
        if args.out.exists() and not args.force:
            raise ConfigError(f"{args.out} exists; pass --force to overwrite it")
        atomic_write_text(args.out, text)
    print(f"configuration template written to {args.out}")
    return 0


def run_show(args: argparse.Namespace) -> int:
    from mjleg.config import RunConfig, load_config, render_toml

    cfg = RunConfig() if args.config_file is None else load_config(args.config_file)
    if args.command is not None:
        cfg = cfg.resolved(args.command)
    sys.stdout.write(f"# resolved from {cfg.source}\n" + render_toml(cfg, comments=False))
    return 0
