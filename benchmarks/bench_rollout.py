"""Benchmark: rollout wall time per simulated stride vs a bare ``mj_step`` loop on the same model.

Run: ``python benchmarks/bench_rollout.py [--legs 1 40] [--random] [--repeats 3]``. Both figures are measured
in the same run on the same compiled model and number of steps, contacts disabled in both (the rollout's
dynamic steps run without them); their ratio is the cost of the rollout's per-step Python (kinematic
prescription, force cancellation, lock machine, recording) and of its constraint work over the engine's own
loop. Default: banks of the default design with both units. ``--random``: random ankle-LPS designs on a
whole-leg bank with the ankle unit only and no geoms (the optimiser's problem on the whole leg); it uses only
``build_model`` and ``simulate``, so it also times older checkouts (``PYTHONPATH=<checkout>``).
"""

from __future__ import annotations

import argparse
import time

import mujoco

from mjleg.params import default_design
from mjleg.sim.gait import default_gait
from mjleg.sim.model import build_model
from mjleg.sim.rollout import RolloutSettings, contact_schedule, simulate, stride_grid


def _bank(legs: int, random: bool):
    if not random:
        return build_model([default_design()] * legs) if legs > 1 else build_model(default_design())
    from bench_optimise import _random_designs  # this folder's script: the same designs as its banks

    from mjleg.optimise.objective import make_problem

    problem = make_problem("ankle", "lps")
    rows = _random_designs(problem, legs)
    return build_model([problem.space.to_leg(r) for r in rows], dynamics_only=True, joints=("ankle",))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--legs", type=int, nargs="+", default=[1, 40])
    ap.add_argument("--random", action="store_true", help="random ankle-LPS designs, ankle unit only")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    gait = default_gait()
    contacts = contact_schedule(gait)
    for legs in args.legs:
        lm = _bank(legs, args.random)
        settings = RolloutSettings(max_strides=1 if args.random else 2)
        best = bare = float("inf")
        for _ in range(args.repeats):  # interleaved, best of each
            t0 = time.perf_counter()
            traces = simulate(lm, gait, contacts=contacts, settings=settings)
            best = min(best, time.perf_counter() - t0)
            steps = traces[0].steps_simulated  # warm-up included
            d = mujoco.MjData(lm.model)
            lm.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
            t0 = time.perf_counter()
            for _ in range(steps):
                mujoco.mj_step(lm.model, d)
            bare = min(bare, time.perf_counter() - t0)
        _, dt = stride_grid(gait, lm.model.opt.timestep)
        strides = steps * dt / gait.period
        per_stride = best / (strides * legs)
        bare_per_stride = bare / (strides * legs)
        print(f"legs={legs:3d}  rollout {1e3 * best:8.1f} ms, {1e3 * per_stride:6.2f} ms per particle-stride "
              f"({1 / per_stride:7.1f}/s)  bare mj_step {1e3 * bare:8.1f} ms ({1 / bare_per_stride:7.1f}/s)  "
              f"ratio {per_stride / bare_per_stride:5.2f}  [{steps} steps, dt={dt * 1e3:.3f} ms]")


if __name__ == "__main__":
    main()
