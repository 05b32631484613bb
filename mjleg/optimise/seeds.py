"""One optimisation from several seeds (``optimize --seeds K``): one task per seed, the winner and the spread.

Each seed is a whole optimisation with its relaxation steps
(:func:`~mjleg.optimise.optimiser.optimise_relaxed`, one process) and one task of
:func:`~mjleg.runs.executors.run_tasks`, so the seeds run side by side on the local pool or a Dask cluster,
and a finished seed is kept in the task store for ``--resume``. The winner is
the feasible run with the lowest cost (else the lowest cost), ties to the lower seed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from mjleg.errors import OptimiseError
from mjleg.optimise.objective import Problem
from mjleg.optimise.optimiser import OptimisationResult, optimise_relaxed
from mjleg.optimise.stored_results import outcome_data, outcome_from
from mjleg.optimise.swarm import PSOSettings
from mjleg.runs.executors import ExecutorSpec, Task, run_tasks
from mjleg.runs.task_store import EntryError, Fields, ResultCodec, TaskStore, digest
from mjleg.sim.gait import Gait

__all__ = ["SeedRun", "MultiSeedResult", "seed_tasks", "optimise_seeds"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class SeedRun:
    """One seed's optimisation: its accepted result and ``(relax, feasible)`` of each relaxation step run."""

    seed: int
    result: OptimisationResult
    attempts: tuple[tuple[dict[str, float], bool], ...]


@dataclasses.dataclass(frozen=True, kw_only=True)
class MultiSeedResult:
    """Every seed's run, in seed order.

    Attributes:
        runs: one per seed.
        resumed: seeds loaded from the task store.
        executor: where the seeds ran.
    """

    runs: tuple[SeedRun, ...]
    resumed: int = 0
    executor: str = "local"

    @property
    def best(self) -> SeedRun:
        """The winning run: feasible first, then the lowest cost, then the lowest seed."""
        return min(self.runs, key=lambda r: (not r.result.feasible, r.result.cost, r.seed))

    def spread(self) -> dict[str, Any]:
        """Min / median / max over the seeds of the objective [-] and the electrical energy [J]."""
        out: dict[str, Any] = {}
        for name, values in (
            ("objective", [r.result.objective for r in self.runs]),
            ("electrical_energy_J", [r.result.metrics["electrical_energy"] for r in self.runs]),
        ):
            v = np.asarray(values, dtype=float)
            out[name] = {"min": float(np.min(v)), "median": float(np.median(v)), "max": float(np.max(v))}
        out["feasible_seeds"] = sum(r.result.feasible for r in self.runs)
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-able summary (the ``seeds`` block of ``optimize --seeds``' result file)."""
        return _json_safe({
            "seeds": [
                {
                    "seed": r.seed,
                    "feasible": r.result.feasible,
                    "cost": r.result.cost,
                    "objective": r.result.objective,
                    "electrical_energy_J": r.result.metrics["electrical_energy"],
                    "peak_electrical_power_W": r.result.metrics["peak_electrical_power"],
                    "parameters": r.result.parameters,
                    "attempts": [{"relax": a, "feasible": f} for a, f in r.attempts],
                }
                for r in self.runs
            ],
            "winning_seed": self.best.seed,
            "spread": self.spread(),
            "executor": self.executor,
            "resumed_seeds": self.resumed,
        })


def _json_safe(obj: Any) -> Any:
    """Non-finite floats as in :meth:`OptimisationResult.to_dict` (``None`` for NaN, ``"inf"``/``"-inf"``)."""
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, float) and not np.isfinite(obj):
        return None if np.isnan(obj) else ("inf" if obj > 0 else "-inf")
    return obj


def _seed_task(problems: tuple[Problem, ...], gait: Gait, settings: PSOSettings) -> SeedRun:
    result, attempts = optimise_relaxed(problems, gait, settings=settings)
    return SeedRun(seed=settings.seed, result=result, attempts=attempts)


def _run_data(run: SeedRun) -> dict[str, Any]:
    return {**outcome_data(run.result, run.attempts), "seed": run.seed}


def _run_from(value: Any, args: tuple[Any, ...]) -> SeedRun:
    """The stored :class:`SeedRun` of the task ``_seed_task(*args)``."""
    problems, _, settings = args
    f = Fields(value, "result")
    if f.get("seed", "int") != settings.seed:
        raise EntryError(f"result.seed: {f.get('seed', 'int')}, the task's seed is {settings.seed}")
    result, attempts = outcome_from(f, problems, settings)
    f.close()
    return SeedRun(seed=settings.seed, result=result, attempts=attempts)


#: How the task store keeps one seed's optimisation.
SEED_RUN = ResultCodec(kind="seed-run", encode=_run_data, decode=_run_from)


def seed_tasks(
    problems: Sequence[Problem], gait: Gait, *, settings: PSOSettings, seeds: Sequence[int]
) -> list[Task]:
    """One task per seed (``settings`` with that seed); keys digest every input."""
    if not seeds or len(set(seeds)) != len(seeds):
        raise OptimiseError(f"seeds must be distinct and at least one, got {list(seeds)}")
    inputs = digest([p.fingerprint() for p in problems], settings.fingerprint_dict(), settings.iterations,
                    gait)
    tasks = []
    for s in seeds:
        pso = dataclasses.replace(settings, seed=s)
        tasks.append(Task(key=f"seed{s}-{inputs}", fn=_seed_task, args=(tuple(problems), gait, pso),
                          codec=SEED_RUN))
    return tasks


def optimise_seeds(
    problems: Sequence[Problem],
    gait: Gait,
    *,
    settings: PSOSettings,
    seeds: Sequence[int],
    executor: ExecutorSpec | None = None,
    store: TaskStore | None = None,
    resume: bool = False,
    on_seed: Callable[[SeedRun, int, int], None] | None = None,
) -> MultiSeedResult:
    """Optimise ``problems`` (relaxation steps, see :func:`optimise_relaxed`) from every seed of ``seeds``.

    Args:
        problems: the relaxation steps of the optimisation, tried in turn.
        gait: the reference stride.
        settings: swarm settings (their seed is replaced by each of ``seeds``).
        seeds: the seeds, distinct.
        executor: where the seeds run (default: a local pool of two processes).
        store: where each finished seed is kept (checked first, :meth:`TaskStore.begin`); resume: reuse its
            seeds for these inputs.
        on_seed: called as ``on_seed(run, done, total)`` (progress).
    """
    spec = executor if executor is not None else ExecutorSpec(workers=2)
    tasks = seed_tasks(problems, gait, settings=settings, seeds=seeds)

    def done(key: str, run: SeedRun, n: int, total: int) -> None:
        if on_seed is not None:
            on_seed(run, n, total)

    if store is not None:
        store.begin(resume=resume)
    run = run_tasks(tasks, executor=spec, store=store, resume=resume, on_done=done)
    return MultiSeedResult(runs=tuple(run.results[t.key] for t in tasks), resumed=len(run.loaded),
                           executor=spec.describe())
