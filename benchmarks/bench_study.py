"""Benchmark of the default study's wall time and of the thermal step maps (once its main in-process cost).

Run:  python benchmarks/bench_study.py [--motor EC30-4p ...] [--compare-limits strict|none] [--json out.json]
      python benchmarks/bench_study.py --thermal-only

Figures (printed, and written as JSON with --json):

* the wall time of ``mjleg study`` at its defaults (40 × 100, three motors, ``paper`` limits with ``strict``
  compared, 2 processes; ``run_study``, no report written), the CPU time of this process and its workers,
  the number of optimisations and the load average before and after (target: ≤ 10 min on 2 idle cores);
* the thermal step maps of one real stride (the ankle's i² profile, 1060 samples at 1 ms):
  :func:`mjleg.electrical.thermal.batched_expm` against :func:`scipy.linalg.expm` on the same stack, the
  ratio measured in one run (with the default BLAS threads and with one, as in the optimiser's workers), and
  their largest relative difference.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import time
import warnings
from pathlib import Path

import numpy as np
from scipy.linalg import expm
from threadpoolctl import threadpool_limits

from mjleg.electrical.energy import run_electrical
from mjleg.electrical.thermal import ThermalNetwork, ThermalOptions, batched_expm
from mjleg.motors import get_motor
from mjleg.params import default_design
from mjleg.sim.gait import default_gait
from mjleg.sim.rollout import simulate_design
from mjleg.study.runner import MOTORS, StudySettings, run_study


def _cpu_s() -> float:
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def bench_thermal(repeats: int = 5) -> dict[str, float]:
    """Step maps of the default design's ankle stride: Taylor (batched) vs scipy's Padé, same stack."""
    design = default_design()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        trace = simulate_design(design, default_gait())
        current = run_electrical(trace, design)["motor"].joint("ankle").current
    net = ThermalNetwork.from_motor(get_motor(design.ankle.motor), ThermalOptions())
    q = np.asarray(current) ** 2
    aug = net.step_generators(q, trace.time[1] - trace.time[0])

    def best_of(f) -> tuple[float, np.ndarray]:
        times, out = [], None
        for _ in range(repeats):
            t0 = time.perf_counter()
            out = f(aug)
            times.append(time.perf_counter() - t0)
        return min(times), out

    t_taylor, taylor = best_of(batched_expm)
    t_scipy, padé = best_of(expm)
    with threadpool_limits(limits=1):  # as in the optimiser's worker processes
        t_taylor_1, _ = best_of(batched_expm)
        t_scipy_1, _ = best_of(expm)
    return {
        "samples": int(q.size),
        "taylor_ms": 1e3 * t_taylor,
        "scipy_ms": 1e3 * t_scipy,
        "speedup": t_scipy / t_taylor,
        "taylor_one_blas_thread_ms": 1e3 * t_taylor_1,
        "scipy_one_blas_thread_ms": 1e3 * t_scipy_1,
        "speedup_one_blas_thread": t_scipy_1 / t_taylor_1,
        "max_rel_difference": float(np.max(np.abs(taylor - padé) / np.maximum(np.abs(padé), 1e-300))),
    }


def bench_study(motors: tuple[str, ...], compare: tuple[str, ...]) -> dict[str, object]:
    """One default study (40 × 100; the optimisations and supply combinations, no report written): wall and
    CPU time."""
    settings = StudySettings(motors=motors, compare_limits=compare)
    load0, cpu0, t0 = os.getloadavg()[0], _cpu_s(), time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = run_study(default_gait(), settings=settings)
    wall, cpu = time.perf_counter() - t0, _cpu_s() - cpu0
    return {
        "motors": list(motors),
        "compare_limits": list(compare),
        "optimisations": result.tasks_run,
        "workers": settings.workers,
        "wall_s": wall,
        "cpu_s": cpu,
        "cpu_per_optimisation_s": cpu / result.tasks_run,
        "load_average_before_after": [load0, os.getloadavg()[0]],
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--motor", action="append", dest="motors", help=f"motor (repeatable; default {MOTORS})")
    p.add_argument("--compare-limits", choices=("strict", "none"), default="strict")
    p.add_argument("--thermal-only", action="store_true", help="only the thermal step-map figure")
    p.add_argument("--json", type=Path)
    args = p.parse_args()
    out: dict[str, object] = {"thermal_step_maps": bench_thermal()}
    th = out["thermal_step_maps"]
    print(f"thermal step maps ({th['samples']} samples): batched Taylor {th['taylor_ms']:.2f} ms, scipy "
          f"expm {th['scipy_ms']:.1f} ms, {th['speedup']:.0f}x (one BLAS thread: "
          f"{th['taylor_one_blas_thread_ms']:.2f} vs {th['scipy_one_blas_thread_ms']:.1f} ms, "
          f"{th['speedup_one_blas_thread']:.0f}x); max relative difference {th['max_rel_difference']:.1e}")
    if not args.thermal_only:
        motors = tuple(args.motors or MOTORS)
        compare = () if args.compare_limits == "none" else (args.compare_limits,)
        st = bench_study(motors, compare)
        out["study"] = st
        print(f"study {', '.join(motors)} (compare {compare or 'none'}): {st['optimisations']} "
              f"optimisations, "
              f"{st['wall_s'] / 60:.1f} min wall, {st['cpu_s'] / 60:.1f} min CPU on {st['workers']} workers "
              f"({st['cpu_per_optimisation_s']:.0f} CPU-s per optimisation); load average "
              f"{st['load_average_before_after'][0]:.1f} -> {st['load_average_before_after'][1]:.1f}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2), encoding="utf-8")


if __name__ == "__main__":
    main()
