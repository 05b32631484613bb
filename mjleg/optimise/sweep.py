"""Design sweeps: each design of a grid or a seeded Latin hypercube over named parameters, on the rollout.

A sweep covers one joint, configuration and motor. The swept parameters and their bounds use the names and
the syntax of ``optimize --bound`` (:func:`~mjleg.optimise.space.parse_bound`); the other parameters of the
design space stay at fixed values (default: the middle of their default bounds). The designs are cut into
chunks of ``chunk`` rows; each chunk is one task (:mod:`mjleg.runs.executors`) evaluated as one batched
MuJoCo bank by a :class:`~mjleg.optimise.evaluator.RolloutEvaluator`, so a design's row depends neither on the
chunking nor on the executor. Each row holds the parameters, the metrics
(:data:`~mjleg.optimise.objective.METRICS`), the objective and cost of
:func:`~mjleg.optimise.objective.evaluate_cost`, every constraint's value, limit and margin
(:func:`~mjleg.optimise.objective.constraint_reports`, the optimiser's own verdict) and the feasibility.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from mjleg.errors import DesignError, OptimiseError
from mjleg.optimise.evaluator import RolloutEvaluator
from mjleg.optimise.objective import (
    METRICS,
    Problem,
    constraint_reports,
    evaluate_cost,
    make_problem,
)
from mjleg.params import MAX_PARTICLES, MAX_SEED, check_count
from mjleg.runs.executors import ExecutorSpec, Task, run_tasks
from mjleg.runs.task_store import EntryError, ResultCodec, TaskStore, digest
from mjleg.sim.gait import Gait

__all__ = ["METHODS", "SweepSpec", "SweepResult", "sweep_problem", "sweep_designs", "run_sweep"]

#: Sampling methods: ``grid`` (``points`` per swept parameter) and ``lhs`` (``points`` designs in all).
METHODS = ("grid", "lhs")
#: Largest number of designs one sweep may hold (a 10⁶-design sweep is fine; this catches typos).
MAX_DESIGNS = 10_000_000


def sweep_problem(
    joint: str,
    config: str,
    motor: str,
    *,
    bounds: Mapping[str, tuple[float, float]],
    fixed: Mapping[str, float] | None = None,
    **problem_kw: Any,
) -> Problem:
    """The :class:`Problem` of a sweep: its design space holds the swept parameters only (in ``bounds``'
    order), the others are fixed in the space's base unit (``fixed`` values, else the middle of the default
    bounds).

    Args:
        joint, config, motor: as for :func:`~mjleg.optimise.objective.make_problem`.
        bounds: ``{[joint.]name: (low, high)}`` of the swept parameters (SI units), at least one.
        fixed: ``{[joint.]name: value}`` of parameters held fixed (SI units).
        problem_kw: weights, relaxations, supply voltage, timestep of :func:`make_problem`.

    Raises:
        OptimiseError: unknown or repeated names, a name both swept and fixed, bad bounds or values.
    """
    if not bounds:
        raise OptimiseError("a sweep needs at least one swept parameter (--bound NAME=LOW:HIGH)")
    problem = make_problem(joint, config, motor, bounds=bounds, **problem_kw)
    space = problem.space
    names = [k.rpartition(".")[2] for k in bounds]
    fixed_values = {k.rpartition(".")[2]: v for k, v in (fixed or {}).items()}
    for key in fixed or {}:
        owner, dot, name = key.rpartition(".")
        if (dot and owner != space.joint.value) or name not in space.names:
            raise OptimiseError(f"fixed {key!r}: not a parameter of the {space.joint.value} "
                                f"{space.config.value}; parameters: {list(space.names)}")
        if name in names:
            raise OptimiseError(f"{name!r} is both swept (--bound) and fixed (--fix)")
    if len(set(names)) != len(names):
        raise OptimiseError(f"a swept parameter is named twice: {names}")
    try:
        base = space.base.replace(**{n: float(v) for n, v in fixed_values.items()})
    except DesignError as exc:
        raise OptimiseError(f"fixed parameters: {exc}") from None
    by_name = {p.name: p for p in space.parameters}
    swept = dataclasses.replace(space, parameters=tuple(by_name[n] for n in names), base=base)
    swept.check()
    return dataclasses.replace(problem, space=swept)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SweepSpec:
    """What to sweep.

    Attributes:
        problem: from :func:`sweep_problem` (its space's parameters are the swept ones).
        method: ``grid`` or ``lhs`` (:data:`METHODS`).
        points: grid: values per swept parameter (≥ 2); lhs: designs (≥ 1).
        seed: seed of the Latin hypercube (ignored by the grid).
        chunk: designs per task and MuJoCo bank (≥ 1).
    """

    problem: Problem
    method: str = "grid"
    points: int = 10
    seed: int = 0
    chunk: int = 128

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise OptimiseError(f"sweep method must be one of {list(METHODS)}, got {self.method!r}")
        low = 2 if self.method == "grid" else 1
        for name, v, lo, hi in (("points", self.points, low, MAX_DESIGNS), ("seed", self.seed, 0, MAX_SEED),
                                ("chunk", self.chunk, 1, MAX_PARTICLES)):
            check_count(f"sweep {name}", v, low=lo, high=hi, error=OptimiseError)
        if self.size > MAX_DESIGNS:
            raise OptimiseError(f"sweep of {self.size} designs is above the {MAX_DESIGNS} limit")

    @property
    def size(self) -> int:
        """Number of designs."""
        d = self.problem.space.dimensions
        return self.points**d if self.method == "grid" else self.points


def sweep_designs(spec: SweepSpec) -> np.ndarray:
    """The designs, shape ``(spec.size, d)`` (SI units; grid rows with the last parameter varying fastest)."""
    space = spec.problem.space
    lo, hi = space.lower, space.upper
    if spec.method == "grid":
        axes = [np.linspace(a, b, spec.points) for a, b in zip(lo, hi, strict=True)]
        mesh = np.meshgrid(*axes, indexing="ij")
        return np.stack([m.ravel() for m in mesh], axis=1)
    from scipy.stats import qmc

    unit = qmc.LatinHypercube(d=space.dimensions, rng=np.random.default_rng(spec.seed)).random(spec.points)
    return lo + unit * (hi - lo)


# ------------------------------------------------------------------------------------------------- chunks
#: The last chunk evaluator of this process (banks are reused by the chunks of one sweep).
_EVALUATOR: dict[tuple[str, str, int], RolloutEvaluator] = {}


def _evaluator(problem: Problem, gait: Gait, size: int) -> RolloutEvaluator:
    key = (problem.fingerprint(), digest(gait), size)
    if key not in _EVALUATOR:
        _EVALUATOR.clear()
        _EVALUATOR[key] = RolloutEvaluator(problem, gait, swarm_size=size, workers=1)
    return _EVALUATOR[key]


def _sweep_chunk(problem: Problem, gait: Gait, x: np.ndarray, size: int) -> dict[str, np.ndarray]:
    """Columns of one chunk of designs (one task: a bank of ``size`` legs in this process)."""
    metrics = _evaluator(problem, gait, size).metrics(x)
    cost, objective, _ = evaluate_cost(problem, metrics)
    cols: dict[str, np.ndarray] = {k: metrics[k] for k in METRICS}
    cols["objective"], cols["cost"] = objective, cost
    reports = [constraint_reports(problem, {k: float(v[i]) for k, v in metrics.items()})
               for i in range(len(x))]
    for j, c in enumerate(r.name for r in reports[0]):  # the problem's constraints, in report order
        cols[f"{c}_value"] = np.array([r[j].value for r in reports])
        cols[f"{c}_limit"] = np.array([r[j].limit for r in reports])
        cols[f"{c}_margin"] = np.array([r[j].margin for r in reports])
        cols[f"{c}_satisfied"] = np.array([r[j].satisfied for r in reports], dtype=bool)
    cols["feasible"] = np.array([all(c.satisfied for c in r) for r in reports], dtype=bool)
    return cols


def chunk_columns(problem: Problem) -> dict[str, str]:
    """The columns of a chunk's result and their dtype kind (``f`` float64, ``b`` bool), in order."""
    cols = {k: "f" for k in (*METRICS, "objective", "cost")}
    for c in problem.limit_set.constraints:
        cols.update({f"{c}_value": "f", f"{c}_limit": "f", f"{c}_margin": "f", f"{c}_satisfied": "b"})
    cols["feasible"] = "b"
    return cols


def _decode_chunk(value: Any, args: tuple[Any, ...]) -> dict[str, np.ndarray]:  # noqa: ANN401 - stored data
    """A stored chunk's columns, each checked against the chunk it answers (``args``: the task's): every
    column, none more, each a float64 (or bool) array of one value per design."""
    problem, _, x, _ = args
    if type(value) is not dict:
        raise EntryError(f"result: expected the chunk's columns, got {type(value).__name__}")
    want = chunk_columns(problem)
    missing, extra = sorted(set(want) - set(value)), sorted(set(value) - set(want))
    if missing or extra:
        raise EntryError(f"result: columns missing {missing}, unknown {extra}")
    for name, kind in want.items():
        col = value[name]
        dtype = np.dtype(np.float64 if kind == "f" else np.bool_)
        if not isinstance(col, np.ndarray) or col.dtype != dtype or col.shape != (len(x),):
            got = (f"{col.dtype} {col.shape}" if isinstance(col, np.ndarray) else type(col).__name__)
            raise EntryError(f"result.{name}: expected {dtype} of shape ({len(x)},), got {got}")
    return value


def _encode_chunk(columns: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return columns


#: How a chunk's result is kept in the task store (columns checked against the chunk on load).
CHUNK = ResultCodec(kind="sweep-chunk", encode=_encode_chunk, decode=_decode_chunk)


def sweep_tasks(spec: SweepSpec, gait: Gait, designs: np.ndarray) -> list[Task]:
    """One task per chunk of ``designs``; keys name the chunk and digest its inputs."""
    p = spec.problem
    size = min(spec.chunk, len(designs))
    tasks = []
    for i, start in enumerate(range(0, len(designs), spec.chunk)):
        x = designs[start : start + spec.chunk]
        tasks.append(Task(key=f"chunk-{i:07d}-{digest(p.fingerprint(), gait, x, size)}", fn=_sweep_chunk,
                          args=(p, gait, x, size), codec=CHUNK))
    return tasks


@dataclasses.dataclass(frozen=True, kw_only=True)
class SweepResult:
    """Every design's row.

    Attributes:
        spec: what was swept.
        columns: ``{column: array (n,)}``: ``index``, the swept parameters, then the chunk columns
            (metrics, ``objective``, ``cost``, ``<constraint>_{value,limit,margin,satisfied}``, ``feasible``).
        wall_time_s: wall time [s]; executor: where it ran; resumed_chunks: chunks loaded from the store.
    """

    spec: SweepSpec
    columns: dict[str, np.ndarray]
    wall_time_s: float
    executor: str
    resumed_chunks: int

    @property
    def size(self) -> int:
        return int(self.columns["index"].size)

    def best_feasible(self) -> int | None:
        """Row of the feasible design with the lowest objective (``None``: no feasible design)."""
        feasible = np.flatnonzero(self.columns["feasible"])
        if feasible.size == 0:
            return None
        return int(feasible[np.argmin(self.columns["objective"][feasible])])


def run_sweep(
    spec: SweepSpec,
    gait: Gait,
    *,
    executor: ExecutorSpec = ExecutorSpec(),
    store: TaskStore | None = None,
    resume: bool = False,
    on_chunk: Callable[[int, int, int], None] | None = None,
) -> SweepResult:
    """Evaluate every design of ``spec``.

    Args:
        spec: the sweep.
        gait: the reference stride.
        executor: where the chunks run.
        store: where each finished chunk is kept (checked first, :meth:`TaskStore.begin`); resume: reuse its
            chunks for these inputs.
        on_chunk: called as ``on_chunk(designs_in_chunk, chunks_done, chunks_total)`` (progress).
    """
    t0 = time.perf_counter()
    designs = sweep_designs(spec)
    tasks = sweep_tasks(spec, gait, designs)
    lengths = {t.key: len(t.args[2]) for t in tasks}

    def done(key: str, _: Any, n_done: int, total: int) -> None:
        if on_chunk is not None:
            on_chunk(lengths[key], n_done, total)

    if store is not None:
        store.begin(resume=resume)
    run = run_tasks(tasks, executor=executor, store=store, resume=resume, on_done=done)
    _EVALUATOR.clear()  # the bank of chunks run in this process
    parts = [run.results[t.key] for t in tasks]
    columns: dict[str, np.ndarray] = {"index": np.arange(len(designs))}
    for j, name in enumerate(spec.problem.space.names):
        columns[name] = designs[:, j]
    for name in parts[0]:
        columns[name] = np.concatenate([p[name] for p in parts])
    return SweepResult(spec=spec, columns=columns, wall_time_s=time.perf_counter() - t0,
                       executor=executor.describe(), resumed_chunks=len(run.loaded))


def column_units(spec: SweepSpec) -> dict[str, str]:
    """Unit of every column of a :class:`SweepResult`."""
    from mjleg.electrical.feasibility import CONSTRAINT_DEFS

    units = {"index": "-", **{p.name: p.unit for p in spec.problem.space.parameters}}
    metric_units = {
        "electrical_energy": "J", "regenerated_energy": "J", "mechanical_energy": "J", "joint_work": "J",
        "peak_electrical_power": "W", "peak_electrical_power_raw": "W", "peak_voltage": "V",
        "rms_lossy_motor_torque": "N·m", "peak_lossy_motor_torque": "N·m", "peak_motor_speed": "rad/s",
        "peak_winding_temperature": "°C", "rms_gearhead_torque": "N·m", "peak_gearhead_torque": "N·m",
        "reduction": "-",
    }
    units |= {k: metric_units.get(k, "-") for k in METRICS}
    units |= {"objective": "-", "cost": "-", "feasible": "bool"}
    for c in spec.problem.limit_set.constraints:
        u = CONSTRAINT_DEFS[c].unit
        units |= {f"{c}_value": u, f"{c}_limit": u, f"{c}_margin": u, f"{c}_satisfied": "bool"}
    return units

