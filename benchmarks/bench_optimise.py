"""Benchmark of the optimiser's batched rollout against the bare MuJoCo engine loop, and of a whole PSO run.

Run:  python benchmarks/bench_optimise.py [--legs 40 160] [--iterations 100] [--full] [--json out.json]

Figures (printed, and written as JSON with --json), every ratio from one run:

* two banks of the same N random ankle-LPS designs (one leg per particle), measured interleaved, best of
  ``--repeats``: the whole-leg bank (``build_model(dynamics_only=True)``, the model replay uses, without
  geoms) and the optimiser's bank of the actuation units alone (``units_only=True``); per bank the
  particle-strides/s of :func:`mjleg.sim.rollout.simulate` counting every simulated stride (warm-up + 1
  measuring + ``max_strides``: 2.1 strides for these ankle banks with the optimiser's ``max_strides = 1``),
  of the objective (rollout + the bank's electrical metrics, computed as the optimiser does: all particles
  at once) and of a bare ``mj_step`` loop on the same
  compiled bank for the same number of steps from ``mj_resetData`` (contacts disabled as in the rollout),
  and of one ``mujoco.rollout`` call of as many steps (the C floor of the rollout's stretches);
* the targets: the optimiser's rollout over the whole-leg bank's bare ``mj_step``, the units bank's engine
  step over the whole-leg bank's, and each bank's rollout over its own bare loop;
* the engine's share of each rollout's own time (cProfile of the C rollout inside one rollout:
  the state-matched measure, since the bare loop from rest has fewer active constraints);
* the wall time of one PSO run of 40 particles × ``--iterations`` with 2 workers: measured when ``--full``
  is given, otherwise extrapolated from 10 measured iterations (start-up cost + per-iteration cost × n);
* the 1 ms vs 2 ms timestep check: relative change of the objective's metrics on random designs.

Timings on a shared machine wander by tens of per cent between runs; the ratios of one run, interleaved, do
much less. ``load_average_at_start``/``_at_end`` are in the JSON.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import time
import warnings

import mujoco
import numpy as np

from mjleg.optimise.optimiser import PSOSettings, RolloutEvaluator, joint_metrics, make_problem, optimise
from mjleg.sim.gait import default_gait
from mjleg.sim.model import apply_design, build_model
from mjleg.sim.rollout import RolloutSettings, contact_schedule, simulate, stride_grid


def _random_designs(problem, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    s = problem.space
    return s.lower + rng.uniform(size=(n, s.dimensions)) * (s.upper - s.lower)


def _bare_seconds(lm, steps: int) -> float:
    """A bare ``mj_step`` loop of ``steps`` steps on ``lm``'s compiled model from ``mj_resetData``, contacts
    disabled as in the rollout [s]."""
    m = lm.model
    d = mujoco.MjData(m)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    mujoco.mj_resetData(m, d)
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    return time.perf_counter() - t0


def _c_rollout_seconds(lm, steps: int) -> float:
    """One ``mujoco.rollout`` call of ``steps`` steps on ``lm``'s compiled model from ``mj_resetData`` with
    zero controls (motor commands, applied forces) and the model's equality states, contacts disabled [s]:
    MuJoCo stepping in C with no Python per step, the floor of a stretch."""
    import mujoco.rollout

    m = lm.model
    d = mujoco.MjData(m)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    mujoco.mj_resetData(m, d)
    spec = int(mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_QFRC_APPLIED
               | mujoco.mjtState.mjSTATE_EQ_ACTIVE)
    controls = np.zeros((1, steps, mujoco.mj_stateSize(m, spec)))
    controls[:, :, -m.neq:] = m.eq_active0
    start = np.zeros((1, mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS)))
    mujoco.mj_getState(m, d, start[0], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    t0 = time.perf_counter()
    mujoco.rollout.rollout(m, d, start, controls, control_spec=spec)
    return time.perf_counter() - t0


def _engine_share(lm, gait, settings, contacts) -> float:
    """Time inside MuJoCo's C rollout (the stretches, :mod:`mjleg.sim.stretches`) over the time of one
    rollout, from cProfile (the profiler inflates the Python side a little): the state-matched engine share
    (the bare loop from rest has fewer active constraints)."""
    profile = cProfile.Profile()
    profile.enable()
    simulate(lm, gait, settings=settings, contacts=contacts)
    profile.disable()
    stats = pstats.Stats(profile).stats
    engine = sum(v[2] for k, v in stats.items() if "mujoco._rollout.rollout" in k[2])  # the C builtin
    profiled = sum(v[3] for k, v in stats.items() if k[2] == "simulate")
    return engine / profiled if profiled else float("nan")


def bench_banks(legs: int, repeats: int = 5, timestep: float = 1e-3) -> dict[str, object]:
    """The whole-leg bank and the optimiser's units bank (``build_model(units_only=True)``) of the same
    ``legs`` random ankle-LPS designs, measured interleaved in one run (best of ``repeats``): rollout,
    objective (rollout + electrical metrics) and bare ``mj_step`` per bank, and the ratios of the targets."""
    gait = default_gait()
    problem = make_problem("ankle", "lps", timestep=timestep)
    x = _random_designs(problem, legs)
    designs = [problem.space.to_leg(row) for row in x]
    banks = {kind: build_model(designs, timestep=timestep, dynamics_only=True, joints=("ankle",),
                               units_only=kind == "units") for kind in ("whole leg", "units")}
    contacts = contact_schedule(gait, timestep=timestep)
    settings = RolloutSettings(max_strides=problem.max_strides)
    times: dict[str, dict[str, list[float]]] = {
        kind: {"rollout": [], "objective": [], "bare": [], "c_rollout": []} for kind in banks}
    steps = 0
    for _ in range(repeats):
        for kind, lm in banks.items():
            for i, d in enumerate(designs):
                apply_design(lm, i, d)
            t0 = time.perf_counter()
            traces = simulate(lm, gait, settings=settings, contacts=contacts)
            t1 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                problem.metric().bank(traces, designs, "ankle")  # as the optimiser's banks do
            t2 = time.perf_counter()
            steps = traces[0].steps_simulated
            times[kind]["rollout"].append(t1 - t0)
            times[kind]["objective"].append(t2 - t0)
            times[kind]["bare"].append(_bare_seconds(lm, steps))
            times[kind]["c_rollout"].append(_c_rollout_seconds(lm, steps))
    _, dt = stride_grid(gait, timestep)
    strides_run = steps * dt / gait.period
    ps = legs * strides_run
    best = {kind: {what: min(v) for what, v in t.items()} for kind, t in times.items()}
    per_bank = {
        kind: {
            "rollout_s": b["rollout"], "objective_s": b["objective"], "bare_mj_step_s": b["bare"],
            "rollout_particle_strides_per_s": ps / b["rollout"],
            "objective_particle_strides_per_s": ps / b["objective"],
            "bare_particle_strides_per_s": ps / b["bare"],
            "rollout_over_bare": b["rollout"] / b["bare"],
            "c_rollout_over_bare": b["c_rollout"] / b["bare"],
            "engine_share_of_rollout": _engine_share(banks[kind], gait, settings, contacts),
        }
        for kind, b in best.items()
    }
    whole, units = best["whole leg"], best["units"]
    return {
        "legs": legs, "timestep_s": timestep, "strides_per_rollout": strides_run, "steps": steps,
        "repeats": repeats, "banks": per_bank,
        # The targets: the optimiser's rollout against the whole-leg bank's bare engine, and the
        # optimiser bank's engine step against the whole-leg bank's.
        "optimiser_rollout_over_whole_leg_bare": units["rollout"] / whole["bare"],
        "whole_leg_rollout_over_its_bare": whole["rollout"] / whole["bare"],
        "units_engine_step_over_whole_leg": units["bare"] / whole["bare"],
        "units_rollout_over_whole_leg_rollout": units["rollout"] / whole["rollout"],
    }


def bench_pso(iterations: int, full: bool, workers: int = 2, swarm: int = 40) -> dict[str, float]:
    """Wall time of one 40-particle PSO (ankle LPS, EC30-4p, 1 ms) with ``workers`` processes."""
    gait = default_gait()
    problem = make_problem("ankle", "lps", "EC30-4p")
    times: list[float] = []
    t0 = time.perf_counter()
    run_iters = iterations if full else min(10, iterations)
    optimise(
        problem,
        gait,
        settings=PSOSettings(swarm_size=swarm, iterations=run_iters, seed=0),
        workers=workers,
        on_iteration=lambda rec: times.append(time.perf_counter()),
    )
    total = time.perf_counter() - t0
    per_iter = float(np.median(np.diff(times))) if len(times) > 2 else total / run_iters
    startup = times[0] - t0 - per_iter
    tail = t0 + total - times[-1]  # best-design re-evaluation and report after the last iteration
    wall = total if full else startup + per_iter * iterations + tail
    return {
        "swarm": swarm,
        "workers": workers,
        "iterations_run": run_iters,
        "measured_wall_s": total,
        "startup_s": startup,
        "per_iteration_s": per_iter,
        "final_report_s": tail,
        "wall_s_for_requested": wall,
        "requested_iterations": iterations,
        "extrapolated": not full,
    }


def timestep_check(n: int = 12) -> dict[str, dict[str, float]]:
    """Largest and median relative change of each metric, 2 ms against 1 ms, on ``n`` random designs."""
    gait = default_gait()
    out: dict[str, dict[str, float]] = {}
    keys = (
        "electrical_energy",
        "peak_electrical_power",
        "peak_voltage",
        "rms_lossy_motor_torque",
        "peak_motor_speed",
    )
    for joint, config in (("ankle", "sea"), ("ankle", "lps"), ("knee", "lps")):
        res = {}
        x = None
        for ts in (1e-3, 2e-3):
            p = make_problem(joint, config, timestep=ts)
            x = _random_designs(p, n, seed=1) if x is None else x
            with RolloutEvaluator(p, gait, swarm_size=n) as ev:
                res[ts] = ev.metrics(x)
        for k in keys:
            a, b = res[1e-3][k], res[2e-3][k]
            rel = np.abs(b - a) / np.maximum(np.abs(a), 1e-9)
            out.setdefault(f"{joint} {config}", {})[k] = {
                "max": float(np.max(rel)),
                "median": float(np.median(rel)),
            }
    return out


def thermal_block_check(n: int = 8) -> dict[str, float]:
    """Peak winding temperature of the objective (i² averaged over THERMAL_BLOCK_S blocks) against the thermal
    stage at full resolution, on ``n`` random ankle-LPS designs per motor [K]."""
    from mjleg.electrical.pipeline import PipelineContext, resolve_motors
    from mjleg.electrical.thermal import ThermalOptions, thermal_joint

    gait = default_gait()
    diffs = []
    for motor in ("EC30-4p", "EC22-4p", "BP3274-4p"):
        p = make_problem("ankle", "lps", motor)
        x = _random_designs(p, n, seed=2)
        designs = [p.space.to_leg(row) for row in x]
        lm = build_model(designs)
        traces = simulate(lm, gait, settings=RolloutSettings(max_strides=2), contacts=contact_schedule(gait))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            from mjleg.electrical.drivetrain import DrivetrainOptions, drivetrain_joint
            from mjleg.electrical.motor import MotorModelOptions, motor_electrical

            for tr, d in zip(traces, designs, strict=True):
                fast = joint_metrics(tr, d, "ankle")["peak_winding_temperature"]
                mot = resolve_motors(d)
                ctx = PipelineContext(trace=tr, design=d, motors=mot)
                drv = drivetrain_joint(ctx, "ankle", DrivetrainOptions())
                cur = motor_electrical(
                    mot["ankle"],
                    drv.motor_torque,
                    tr.ankle.motor_speed,
                    tr.period / tr.time.size,
                    MotorModelOptions(),
                ).current
                full = thermal_joint(mot["ankle"], cur, tr.period / tr.time.size, ThermalOptions())
                limit = mot["ankle"].max_winding_temperature_C
                if np.isfinite(full.peak_winding_temperature) and full.peak_winding_temperature < 1.5 * limit:
                    diffs.append(abs(fast - full.peak_winding_temperature))
    return {
        "designs_compared": len(diffs),
        "max_abs_error_K": float(np.max(diffs)) if diffs else float("nan"),
        "median_abs_error_K": float(np.median(diffs)) if diffs else float("nan"),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--legs", type=int, nargs="+", default=[20, 40])
    ap.add_argument("--iterations", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=5, help="rollouts per bank (the best is kept)")
    ap.add_argument(
        "--full", action="store_true", help="run the whole PSO instead of extrapolating from 10 it."
    )
    ap.add_argument("--skip-timestep-check", action="store_true")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    report: dict[str, object] = {"mujoco": mujoco.__version__}
    import os

    report["load_average_at_start"] = os.getloadavg()
    report["banks"] = [bench_banks(n, args.repeats) for n in args.legs]
    for r in report["banks"]:
        for kind, b in r["banks"].items():
            print(f"{kind:>9s} bank of {r['legs']:3d} legs: rollout "
                  f"{b['rollout_particle_strides_per_s']:7.1f} particle-strides/s, objective "
                  f"{b['objective_particle_strides_per_s']:7.1f}, bare mj_step "
                  f"{b['bare_particle_strides_per_s']:7.1f}; rollout/bare {b['rollout_over_bare']:.2f}x "
                  f"(one C rollout call / bare {b['c_rollout_over_bare']:.2f}x); "
                  f"engine share of the rollout {100 * b['engine_share_of_rollout']:.0f} %")
        print(f"  {r['legs']} legs: optimiser rollout / whole-leg bare mj_step "
              f"{r['optimiser_rollout_over_whole_leg_bare']:.2f}x (whole-leg rollout / its bare "
              f"{r['whole_leg_rollout_over_its_bare']:.2f}x); units engine step / whole-leg engine step "
              f"{r['units_engine_step_over_whole_leg']:.2f}x; units rollout / whole-leg rollout "
              f"{r['units_rollout_over_whole_leg_rollout']:.2f}x")
    pso = bench_pso(args.iterations, args.full)
    report["pso"] = pso
    print(
        f"PSO 40 x {args.iterations} (2 workers): {'measured' if args.full else 'extrapolated'} "
        f"{pso['wall_s_for_requested']:.1f} s (start-up {pso['startup_s']:.2f} s, "
        f"{pso['per_iteration_s']:.3f} s per iteration)"
    )
    if not args.skip_timestep_check:
        report["timestep_check"] = timestep_check()
        for case, d in report["timestep_check"].items():
            print(case, {k: f"max {v['max']:.3f} / median {v['median']:.4f}" for k, v in d.items()})
        report["thermal_block_check"] = thermal_block_check()
        print("thermal blocks vs full resolution:", report["thermal_block_check"])
    report["load_average_at_end"] = os.getloadavg()
    print(f"load average start {report['load_average_at_start']}, end {report['load_average_at_end']}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(report, fh, indent=2)


if __name__ == "__main__":
    main()
