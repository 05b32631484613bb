"""Benchmark: write a 10-stride Rerun recording of the default design and report seconds per stride recorded.

Run::

    python benchmarks/bench_viz.py [--strides 10] [--repeat 3] [--no-electrical] [--out DIR]

The rollout and the electrical pipeline run once, outside the timing; the timed part is ``record_stride``
(model build, MuJoCo kinematics, column building, writing the ``.rrd``). Prints the best of ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

from mjleg.viz import RERUN_VERSION, record_stride

from mjleg.params import default_design
from mjleg.sim.gait import default_gait
from mjleg.sim.rollout import simulate_design


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--strides", type=int, default=10)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--no-electrical", action="store_true", help="record without the plugin-pipeline series")
    p.add_argument(
        "--out", type=Path, default=None, help="folder for the recording (default: a temporary one)"
    )
    args = p.parse_args()

    design, gait = default_design(), default_gait()
    trace = simulate_design(design, gait)
    electrical = None
    if not args.no_electrical:
        from mjleg.electrical.energy import run_electrical

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            electrical = run_electrical(trace, design)

    with tempfile.TemporaryDirectory() as tmp:
        folder = args.out or Path(tmp)
        path = folder / f"bench-{args.strides}strides.rrd"
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            record_stride(path, trace, design=design, gait=gait, electrical=electrical, strides=args.strides)
            times.append(time.perf_counter() - t0)
        best = min(times)
        size = path.stat().st_size
    frames = trace.time.size * args.strides
    print(
        f"rerun-sdk {RERUN_VERSION}; {args.strides} strides x {trace.time.size} samples = {frames} frames, "
        f"electrical series: {'no' if electrical is None else 'yes'}"
    )
    print(
        f"best of {args.repeat}: {best:.3f} s total, {best / args.strides:.4f} s per stride recorded, "
        f"file {size / 1e6:.1f} MB ({size / 1e6 / args.strides:.2f} MB per stride)"
    )


if __name__ == "__main__":
    main()
