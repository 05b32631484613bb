"""The batched MuJoCo objective: a swarm written into one bank of legs per worker process, rolled out
together."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Mapping
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from mjleg.errors import DivergenceError, OptimiseError
from mjleg.optimise.objective import (
    Problem,
    evaluate_cost,
)
from mjleg.optimise.particle_metrics import JointMetrics
from mjleg.optimise.space import DesignSpace
from mjleg.params import (
    MAX_WORKERS,
    LegDesign,
    check_count,
    default_design,
)
from mjleg.runs.processes import mp_context, prepare_worker_process
from mjleg.sim.gait import Gait
from mjleg.sim.trace import StrideTrace

log = logging.getLogger(__name__)

# ----------------------------------------------------------------------------------------------- evaluator
MetricFn = Callable[[StrideTrace, LegDesign, str], Mapping[str, float]]


class _Bank:
    """A compiled bank of ``size`` legs for one design space, reused for every batch (runs in a worker).

    By default the bank holds the optimised joint's actuation units alone (``build_model(joints=...,
    units_only=True)``): the joints are prescribed, so neither the leg's segments nor the other joint's unit
    act on it, and they would cost more than half of the engine time. ``whole_leg`` builds the whole leg with
    both units (for the report of the best design, whose electrical summary covers both joints).
    """

    def __init__(
        self,
        space: DesignSpace,
        gait: Gait,
        timestep: float,
        max_strides: int,
        size: int,
        metric: MetricFn,
        *,
        whole_leg: bool = False,
    ) -> None:
        from mjleg.sim.model import build_model
        from mjleg.sim.rollout import RolloutSettings, contact_schedule

        self.space, self.gait, self.metric = space, gait, metric
        self.base_leg = default_design()
        mid = 0.5 * (space.lower + space.upper)
        if space.joint.value not in gait.joints:
            raise OptimiseError(f"{gait.source}: the gait has no {space.joint.value} columns (joints: "
                                f"{list(gait.joints)}); optimise a joint the gait has")
        joints = gait.joints if whole_leg else (space.joint.value,)
        from mjleg.sim.kinematics import leg_geometry

        self.model = build_model([space.to_leg(mid, self.base_leg)] * size, timestep=timestep,
                                 dynamics_only=True, units_only=not whole_leg, joints=joints,
                                 catalogue=space.catalogue,
                                 geometry=leg_geometry(gait))
        self.contacts = contact_schedule(gait, timestep=timestep)  # design independent, cached per gait
        self.settings = RolloutSettings(max_strides=max_strides)

    def _simulate(self, x: np.ndarray) -> tuple[list[dict[str, float]], list[StrideTrace]]:
        from mjleg.sim.model import apply_design
        from mjleg.sim.rollout import simulate

        size = self.model.n_legs
        designs = [self.space.to_leg(row, self.base_leg) for row in x]
        padded = designs + [designs[-1]] * (size - len(designs))
        for i, d in enumerate(padded):
            # also resets the lock anchors the previous rollout left
            apply_design(self.model, i, d, catalogue=self.space.catalogue)
        traces = simulate(self.model, self.gait, settings=self.settings, contacts=self.contacts)
        traces = traces[: len(designs)]
        joint = self.space.joint.value
        if isinstance(self.metric, JointMetrics):  # the problem's metrics: the whole bank at once
            return self.metric.bank(traces, designs, joint), traces
        return [dict(self.metric(t, d, joint)) for t, d in zip(traces, designs, strict=True)], traces

    def run(self, x: np.ndarray) -> tuple[list[dict[str, float]], list[StrideTrace]]:
        """Metrics and traces of the designs ``x`` (rows).

        A diverging design (:class:`DivergenceError`) gets NaN metrics, i.e. the optimiser's maximal penalty.
        A MuJoCo reset spoils every leg of the bank, so the bank is simulated again with the diverging legs
        replaced by a design that did not diverge, until none diverges; a one-leg bank raises the error.
        """
        x = np.asarray(x, dtype=float)
        try:
            return self._simulate(x)
        except DivergenceError as exc:
            if self.model.n_legs == 1:
                raise
            first = exc
        diverged = {i for i in getattr(first, "legs", range(len(x))) if i < len(x)} or set(range(len(x)))
        while True:
            good = [i for i in range(len(x)) if i not in diverged]
            if not good:
                log.warning("%s; every design of the batch diverged and counts as infeasible", first)
                return [{} for _ in x], []
            patched = x.copy()
            patched[sorted(diverged)] = x[good[0]]
            try:
                rows, traces = self._simulate(patched)
            except DivergenceError as exc:
                new = {i for i in getattr(exc, "legs", ()) if i < len(x)} - diverged
                diverged |= new or {good[0]}  # no new leg named: the stand-in itself diverged
                continue
            log.warning("%s; %d design(s) of the batch count as infeasible", first, len(diverged))
            nan = dict.fromkeys(rows[0], math.nan)
            return [nan if i in diverged else r for i, r in enumerate(rows)], traces


_WORKER_BANK: _Bank | None = None


def _worker_init(
    space: DesignSpace, gait: Gait, timestep: float, max_strides: int, size: int, metric: MetricFn
) -> None:
    global _WORKER_BANK
    import warnings

    prepare_worker_process()
    warnings.simplefilter("ignore", RuntimeWarning)
    _WORKER_BANK = _Bank(space, gait, timestep, max_strides, size, metric)


def _worker_run(x: np.ndarray) -> list[dict[str, float]]:
    assert _WORKER_BANK is not None
    return _WORKER_BANK.run(x)[0]


def _worker_ready(_: int) -> bool:
    time.sleep(0.05)  # keep this worker busy so the next warm-up task starts another one
    return _WORKER_BANK is not None


class RolloutEvaluator:
    """Vectorised physics objective: metrics of a whole swarm from batched MuJoCo rollouts.

    The swarm (``n`` rows) is split into ``workers`` contiguous chunks of at most ``ceil(n / workers)`` rows;
    each chunk runs as one bank in its own process (``workers = 1``: in this process). Legs of a bank do not
    interact (each is its own constraint island), so a particle's result does not depend on the split.

    Use as a context manager (or call :meth:`close`) to stop the workers.
    """

    def __init__(
        self,
        problem: Problem,
        gait: Gait,
        *,
        swarm_size: int,
        workers: int = 1,
        metric: MetricFn | None = None,
    ) -> None:
        check_count("workers", workers, low=1, high=MAX_WORKERS, error=OptimiseError)
        if metric is None:  # the problem's electrical options and user motors
            metric = problem.metric()
        self.problem, self.gait, self.metric = problem, gait, metric
        self.workers = min(workers, swarm_size)
        self.chunk = -(-swarm_size // self.workers)
        args = (problem.space, gait, problem.timestep, problem.max_strides, self.chunk, metric)
        self._local: _Bank | None = None
        self._single: _Bank | None = None
        self._pool: ProcessPoolExecutor | None = None
        if self.workers == 1:
            self._local = _Bank(*args)
        else:
            # Each worker limits itself to one BLAS thread (prepare_worker_process), forked or spawned.
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=mp_context(),
                initializer=_worker_init,
                initargs=args,
            )
            list(self._pool.map(_worker_ready, range(self.workers)))  # start every worker (its bank) now

    def metrics(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Metrics of every row of ``x`` (physical units, shape ``(n, d)``) as arrays ``(n,)``."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        chunks = [x[i : i + self.chunk] for i in range(0, len(x), self.chunk)]
        rows: list[dict[str, float]] = []
        if self._pool is None:
            assert self._local is not None
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                for c in chunks:
                    rows += self._local.run(c)[0]
        else:
            for part in self._pool.map(_worker_run, chunks):
                rows += part
        keys = next((r.keys() for r in rows if r), None)
        if keys is None:
            raise OptimiseError("every design of the swarm diverged in the rollout; narrow the bounds or "
                                "use a smaller timestep")
        return {k: np.array([r.get(k, math.nan) for r in rows], dtype=float) for k in keys}

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return evaluate_cost(self.problem, self.metrics(x))[0]

    def evaluate_one(self, x: np.ndarray) -> tuple[dict[str, float], StrideTrace]:
        """Metrics and stride trace (both joints) of one design vector (a one-leg bank in this process, built
        once)."""
        import warnings

        if self._single is None:
            p = self.problem
            self._single = _Bank(
                p.space, self.gait, p.timestep, p.max_strides, 1, self.metric, whole_leg=True
            )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            rows, traces = self._single.run(np.asarray(x, dtype=float)[None, :])
        return rows[0], traces[0]

    def with_problem(self, problem: Problem) -> RolloutEvaluator:
        """Reuse this evaluator (banks, workers) for a problem with the same design space and rollout settings
        (e.g. other weights or relaxations)."""
        p = self.problem
        if (problem.space, problem.timestep, problem.max_strides, problem.electrical) != (
            p.space, p.timestep, p.max_strides, p.electrical
        ):
            raise OptimiseError(
                "with_problem: the design space, timestep, max_strides and electrical options must not change"
            )
        self.problem = problem
        return self

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self) -> RolloutEvaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
