"""Benchmark: rollout wall time per simulated stride vs a bare ``mj_step`` loop on the same model.

Run: ``python benchmarks/bench_rollout.py``. Both figures are measured in the same run on the same compiled
model and number of steps, contacts disabled in both (the rollout's dynamic steps run without them); their
ratio is the cost of the rollout's per-step Python (kinematic prescription, force cancellation, lock machine,
recording) and of its constraint work over the engine's own loop.
"""

from __future__ import annotations

import time

import mujoco

from mjleg.params import default_design
from mjleg.sim.gait import default_gait
from mjleg.sim.model import build_model
from mjleg.sim.rollout import RolloutSettings, contact_schedule, simulate, stride_grid


def main(repeats: int = 3) -> None:
    gait = default_gait()
    contacts = contact_schedule(gait)
    for legs in (1, 40):
        lm = build_model([default_design()] * legs) if legs > 1 else build_model(default_design())
        settings = RolloutSettings(max_strides=2)
        best = float("inf")
        for _ in range(repeats):
            t0 = time.perf_counter()
            traces = simulate(lm, gait, contacts=contacts, settings=settings)
            best = min(best, time.perf_counter() - t0)
        steps = traces[0].steps_simulated  # warm-up included
        _, dt = stride_grid(gait, lm.model.opt.timestep)
        strides = steps * dt / gait.period
        d = mujoco.MjData(lm.model)
        lm.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        bare = float("inf")
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(steps):
                mujoco.mj_step(lm.model, d)
            bare = min(bare, time.perf_counter() - t0)
        per_stride = best / (strides * legs)
        bare_per_stride = bare / (strides * legs)
        print(f"legs={legs:3d}  rollout {1e3 * per_stride:7.2f} ms per particle-stride "
              f"({1 / per_stride:7.1f} particle-strides/s)  bare mj_step {1e3 * bare_per_stride:7.2f} ms "
              f"({1 / bare_per_stride:7.1f}/s)  ratio {per_stride / bare_per_stride:5.2f}  "
              f"[{steps} steps, dt={dt * 1e3:.3f} ms]")


if __name__ == "__main__":
    main()
