"""Output files, recordings and their screenshots: the flags and helpers of what a command writes."""

from __future__ import annotations

import argparse
import contextlib
import functools
import os
import sys
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

from mjleg.errors import MjlegError


def output_file(text: str) -> Path:
    """argparse type of an output file: a name ending in a separator names a folder, refused (exit 2)."""
    if text.endswith(("/", os.sep)):
        raise argparse.ArgumentTypeError(f"{text!r} names a folder; give a file name")
    return Path(text)


@contextlib.contextmanager
def claimed_outputs(
    files: Mapping[str, Path | None], *, folders: Mapping[str, Path | None] | None = None,
    inputs: Mapping[str, Path | None] | None = None,
) -> Iterator[None]:
    """Check every output before any work (exit 2 naming the path and the reason; an output that is one of
    the ``inputs``, :func:`inputs_of`, is refused) and hold an advisory lock on each until the command ends;
    a stale lock of a run that is gone is taken over with a note."""
    from mjleg.files import locked_outputs

    notes: list[str] = []
    with locked_outputs(files, folders=folders, notes=notes, inputs=inputs):
        for note in notes:
            print(f"mjleg: note: {note}", file=sys.stderr)
        yield


def inputs_of(args: argparse.Namespace) -> dict[str, Path | None]:
    """The files a command reads, by flag: the positional design (without its ``#`` selector), ``--config``,
    ``--motors``, every ``--gait`` file and ``gait check``/``scale``'s file."""
    out: dict[str, Path | None] = {}
    for flag, attr in (("the design", "design"), ("--config", "config_file"), ("--motors", "motors"),
                       ("the gait file", "file")):
        value = getattr(args, attr, None)
        if isinstance(value, str | Path) and str(value) not in ("sea", "fss", "lps"):
            text = str(value)
            out[flag] = Path(text if Path(text).exists() else text.partition("#")[0])
    gaits = getattr(args, "gait", None)
    from mjleg.datasets import source_file

    for i, g in enumerate([gaits] if isinstance(gaits, str | Path) else gaits or []):
        out[f"--gait {i + 1}" if i else "--gait"] = source_file(g)
    return out


def bounded_int(low: int, high: int) -> Callable[[str], int]:
    """An argparse type: a whole number in ``[low, high]`` (exit 2 with the range otherwise)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number in [{low}, {high}], got {text!r}"
                                             ) from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"expected a whole number in [{low}, {high}], got {value}")
        return value

    return parse


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {value}")
    return value


def add_strides_arg(p: argparse.ArgumentParser) -> None:
    """``--strides N``, ``--tab NAME`` and ``--screenshot PNG`` (all with ``--rrd``)."""
    p.add_argument("--strides", type=positive_int, default=1, metavar="N",
                   help="with --rrd: strides laid end to end in the recording (default 1)")
    p.add_argument("--screenshot", type=output_file, default=None, metavar="PNG",
                   help="with --rrd: open the recording in a headless Rerun viewer once written, wait until "
                        "it has loaded and save a PNG of the viewer here (needs a Vulkan driver; "
                        "docs/viz.md)")
    p.add_argument("--tab", choices=("Mechanics", "Motor", "Energy", "Supply"), default="Mechanics",
                   help="with --rrd: the time-series tab the recording opens on (default Mechanics); with "
                        "--screenshot, the tab the PNG shows")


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
