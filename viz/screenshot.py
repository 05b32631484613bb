"""Screenshot a recording in a headless Rerun viewer (used to render ``docs/images``).

Needs the ``rerun`` executable of rerun-sdk and a Vulkan driver; on a server without a GPU, Mesa's software
rasteriser works (Debian: ``apt-get install mesa-vulkan-drivers``). Not used by the recorder itself.

Usage::

    python -m viz.screenshot recording.rrd shot.png --time 0.45 --size 1600x1000
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

__all__ = ["screenshot", "main"]


def _rerun_executable() -> str:
    """The viewer binary itself (not the ``rerun`` Python wrapper, whose child would outlive a terminate)."""
    try:
        import rerun_cli

        binary = Path(rerun_cli.__file__).parent / "rerun"
        if binary.is_file():
            return str(binary)
    except ImportError:
        pass
    found = shutil.which("rerun")
    if not found:
        raise FileNotFoundError("the rerun executable (installed with rerun-sdk) is not on PATH")
    return found


def screenshot(
    recording: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    sim_time: float | None = None,
    size: tuple[int, int] = (1600, 1000),
    port: int = 9877,
    settle_s: float = 6.0,
) -> Path:
    """Open ``recording`` in a headless viewer, move the time cursor and save a PNG of the whole viewer.

    Args:
        recording: ``.rrd`` file.
        out: PNG to write.
        sim_time: time cursor on the ``sim_time`` timeline [s]; ``None`` leaves the viewer's default.
        size: window size in logical points (the PNG is at the renderer's pixel density).
        port: gRPC port of the headless viewer (a free one).
        settle_s: seconds to let the viewer load and lay out before the screenshot.

    Returns:
        The PNG path.
    """
    from rerun.experimental import ViewerClient

    out = Path(out).resolve()
    cmd = [
        _rerun_executable(),
        "--headless",
        "--renderer",
        "vulkan",
        "--window-size",
        f"{size[0]}x{size[1]}",
        "--port",
        str(port),
        "--hide-welcome-screen",
    ]
    env = dict(os.environ, RERUN_ANALYTICS="0")
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)  # noqa: S603
    try:
        client = None
        deadline = time.monotonic() + 30.0
        while client is None:
            try:
                client = ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
                client.get_state()
            except Exception:  # noqa: BLE001 - viewer still starting
                client = None
                if time.monotonic() > deadline or proc.poll() is not None:
                    raise RuntimeError(f"headless rerun viewer did not start ({' '.join(cmd)})") from None
                time.sleep(0.5)
        client.open(str(Path(recording).resolve()))
        time.sleep(settle_s)
        if sim_time is not None:
            client.set_time("sim_time", duration=sim_time, play_state="paused")
            time.sleep(2.0)
        client.save_screenshot(str(out))
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
    return out


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m viz.screenshot", description=__doc__.splitlines()[0])
    p.add_argument("recording", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("--time", type=float, default=None, help="time cursor on sim_time [s]")
    p.add_argument("--size", default="1600x1000", help="window size WxH in points (default 1600x1000)")
    p.add_argument("--port", type=int, default=9877)
    args = p.parse_args(argv)
    w, h = (int(v) for v in args.size.lower().split("x"))
    screenshot(args.recording, args.out, sim_time=args.time, size=(w, h), port=args.port)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
