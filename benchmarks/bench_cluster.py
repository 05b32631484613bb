"""Scaling of the executor seam: tasks per minute on the local pool and on a Dask LocalCluster, the Dask
overhead on the same work, and the per-task costs that the cluster estimate in docs/cluster.md rests on.

Run:  python benchmarks/bench_cluster.py [--tasks 4] [--iterations 5] [--swarm 40] [--json out.json]

Figures (printed, and written as JSON with --json):

* one task = one optimisation of the ankle LPS with EC30-4p (``--swarm`` particles × ``--iterations``, 1 ms,
  one relaxation step: no reruns), one seed per task (``optimize --seeds`` tasks); ``--tasks`` of them run on
  the local pool with 1 and 2 workers and on a Dask ``LocalCluster`` of 1 and 2 workers;
* tasks/min of each, the Dask run timed without the cluster start (reported apart), and the Dask overhead
  ``dask wall / pool wall − 1`` at the same worker count;
* the per-iteration cost of an optimisation task (core-seconds per PSO iteration of ``--swarm`` particles,
  from the 1-worker pool run: (task time − fixed part) / iterations, the fixed part from one extra task of
  one iteration) and the core-seconds per design of a sweep chunk of 128 designs at 1 ms;
* the Dask path's own cost per task: 200 trivial tasks through ``run_tasks`` on the 2-worker cluster;
* every result is checked equal across the four runs (the seam's contract).

The machine the figures come from is reported (CPU count, load average at start and end): on a shared,
loaded machine the absolute figures are pessimistic and the ratios are the meaningful part.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from mjleg.optimise.objective import make_problem
from mjleg.optimise.seeds import seed_tasks
from mjleg.optimise.swarm import PSOSettings
from mjleg.optimise.sweep import SweepSpec, sweep_designs, sweep_problem, sweep_tasks
from mjleg.runs.executors import ExecutorSpec, Task, dask_client, run_tasks
from mjleg.sim.gait import default_gait


def _timed(tasks, spec, client=None) -> tuple[float, dict]:
    t0 = time.perf_counter()
    run = run_tasks(tasks, executor=spec, client=client)
    return time.perf_counter() - t0, run.results


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", type=int, default=4)
    ap.add_argument("--iterations", type=int, default=5)
    ap.add_argument("--swarm", type=int, default=40)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()

    gait = default_gait()
    problem = make_problem("ankle", "lps", "EC30-4p")
    settings = PSOSettings(swarm_size=args.swarm, iterations=args.iterations)
    tasks = seed_tasks([problem], gait, settings=settings, seeds=list(range(args.tasks)))
    out: dict = {"cpus": os.cpu_count(), "load_start": os.getloadavg(), "tasks": args.tasks,
                 "task": f"ankle lps EC30-4p optimisation, {args.swarm} x {args.iterations}, 1 ms"}
    walls, results = {}, {}
    for n in (1, 2):
        walls[f"pool{n}"], results[f"pool{n}"] = _timed(tasks, ExecutorSpec(workers=n))
        t0 = time.perf_counter()
        with dask_client(ExecutorSpec(cluster_workers=n)) as client:
            out[f"dask{n}_start_s"] = time.perf_counter() - t0
            walls[f"dask{n}"], results[f"dask{n}"] = _timed(tasks, ExecutorSpec(cluster_workers=n), client)
            if n == 2:  # the seam's own cost per task: trivial tasks through the same path
                trivial = [Task(key=f"t{i}", fn=divmod, args=(i, 7)) for i in range(200)]
                wall, _ = _timed(trivial, ExecutorSpec(cluster_workers=2), client)
                out["dask2_trivial_task_ms"] = 1e3 * wall / len(trivial)
    ref = results["pool1"]
    out["identical_results"] = all(
        r[k].result.cost == ref[k].result.cost and r[k].result.parameters == ref[k].result.parameters
        for r in results.values() for k in ref
    )
    for name, wall in walls.items():
        out[f"{name}_wall_s"] = wall
        out[f"{name}_tasks_per_min"] = 60.0 * args.tasks / wall
    for n in (1, 2):
        out[f"dask{n}_overhead"] = walls[f"dask{n}"] / walls[f"pool{n}"] - 1.0
    out["pool_speedup_2_vs_1"] = walls["pool1"] / walls["pool2"]
    # Per-iteration cost: one more task of one iteration gives the fixed part (bank, final evaluation).
    one = seed_tasks([problem], gait, settings=PSOSettings(swarm_size=args.swarm, iterations=1), seeds=[99])
    t_one, _ = _timed(one, ExecutorSpec(workers=1))
    t_task = walls["pool1"] / args.tasks
    per_it = (t_task - t_one) / max(args.iterations - 1, 1)
    out["task_s"] = t_task
    out["task_fixed_s"] = t_one - per_it
    out["iteration_core_s"] = per_it
    out["full_task_core_s_40x100"] = out["task_fixed_s"] + 100 * per_it * 40 / args.swarm
    # Sweep chunk: 128 designs of the ankle SEA at 1 ms, one task in this process.
    sp = sweep_problem("ankle", "sea", "EC30-4p", bounds={"series_stiffness": (200.0, 2000.0),
                                                           "reduction": (200.0, 1200.0)})
    spec = SweepSpec(problem=sp, method="lhs", points=128, chunk=128)
    chunk = sweep_tasks(spec, gait, sweep_designs(spec))
    t_chunk, res = _timed(chunk, ExecutorSpec(workers=1))
    out["sweep_chunk_designs"] = 128
    out["sweep_core_s_per_design"] = t_chunk / 128
    out["sweep_finite_rows"] = int(np.isfinite(next(iter(res.values()))["electrical_energy"]).sum())
    out["load_end"] = os.getloadavg()
    for k, v in out.items():
        print(f"{k:28s} {v}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
