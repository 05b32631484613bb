"""Particle Swarm Optimisation of one joint's actuation unit on the MuJoCo rollout (paper sections IV.C, V.A).

Every particle's cost is a physics rollout: the whole swarm is written into one batched MuJoCo model (one leg
per particle, :func:`mjleg.sim.model.apply_design`, no recompilation) and simulated together by
:func:`mjleg.sim.rollout.simulate`; the swarm is split into contiguous chunks evaluated in worker processes
(one bank per worker, built once). The electrical figures of each particle come from the electrical plugins'
functions (drivetrain, motor, thermal; the supply ODE is not run inside the objective).

Objective (minimised, dimensionless)::

    J = energy_weight · E_elec + power_weight · P_peak

with E_elec the electrical energy per stride of the optimised joint [J] (> 0 consumed; < 0 harvested, so
minimising it minimises the ankle's consumption and maximises the knee's harvest) and P_peak the peak
absolute electrical power [W]; the weights are in 1/J and 1/W.

Constraints: those of the problem's limit set (:mod:`mjleg.electrical.feasibility`, which also gives replay's
and check-lock's verdicts): ``paper`` (default) bounds the peak motor voltage by the bus, the RMS lossy motor
torque by the nominal torque, the peak motor speed by the motor's maximum and the periodic peak winding
temperature by its maximum; ``strict`` adds the reference gearhead's input-speed and output-torque limits
(designs with a gearhead only). They enter the cost as a feasibility-first penalty: a particle violating any
constraint costs ``PENALTY_OFFSET + penalty · Σ r_c`` with ``r_c`` the relative excess, so every feasible
particle beats every infeasible one and infeasible particles are ranked by their total relative violation.

The PSO loop is driven step by step with ``pyswarms.backend`` (star topology, i.e. global best), in
coordinates normalised to the bounds. pyswarms draws from NumPy's *global* random state; this module swaps a
private state in around every pyswarms call (and restores the caller's), stores it in the checkpoint, and so
gives bit-identical results for the same seed, for any worker count, and after a resume.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mjleg.electrical.feasibility import LIMIT_SETS, Verdict, relax_text
from mjleg.errors import MjlegError, OptimiseError
from mjleg.files import atomic_write_text
from mjleg.optimise.evaluator import RolloutEvaluator
from mjleg.optimise.objective import (
    CONSTRAINTS,
    DEFAULT_TIMESTEP,
    PENALTY_OFFSET,
    ConstraintReport,
    Problem,
    constraint_reports,
    evaluate_cost,
    joint_metrics,
    make_problem,
    verdict,
)
from mjleg.optimise.space import DesignSpace, Parameter, default_space, parse_bound
from mjleg.optimise.swarm import (
    CONVERGENCE_FRACTION,
    IterationRecord,
    PSORun,
    PSOSettings,
    checkpoint_history,
    convergence,
    run_pso,
)
from mjleg.params import LegDesign
from mjleg.sim.gait import Gait
from mjleg.sim.trace import StrideTrace

#: The optimiser's public API (this module is its front door; the pieces live in the modules named above).
__all__ = [
    "CONSTRAINTS",
    "DEFAULT_TIMESTEP",
    "LIMIT_SETS",
    "PENALTY_OFFSET",
    "ConstraintReport",
    "DesignSpace",
    "IterationRecord",
    "OptimisationResult",
    "PSORun",
    "PSOSettings",
    "Parameter",
    "Problem",
    "RolloutEvaluator",
    "checkpoint_history",
    "constraint_reports",
    "default_space",
    "evaluate_cost",
    "joint_metrics",
    "make_problem",
    "optimise",
    "optimise_relaxed",
    "parse_bound",
    "run_pso",
    "verdict",
]

# ------------------------------------------------------------------------------------------------ optimise
@dataclasses.dataclass(frozen=True, kw_only=True)
class OptimisationResult:
    """Best design of one optimisation and everything needed to report it.

    Attributes:
        problem: what was optimised.
        settings: swarm settings.
        design: best leg design (the other joint is the default design's).
        parameters: best parameter values by name (SI units).
        cost, objective: best cost and its objective value [-] (equal when feasible).
        feasible: every constraint of the limit set satisfied at the best design.
        metrics: the best design's figures (:data:`METRICS`).
        constraints: per-constraint report (the verdict's checks).
        verdict: the best design's feasibility verdict under the problem's limit set.
        electrical: summary of the electrical pipeline (drivetrain, motor, energy) at the best design.
        history: per-iteration records.
        resumed_from: iteration a resumed run started at (0 = fresh).
        wall_time_s: wall time of this call [s]; evaluations: objective evaluations in this call.
        workers: worker processes used (does not change the result).
    """

    problem: Problem
    settings: PSOSettings
    design: LegDesign
    parameters: dict[str, float]
    cost: float
    objective: float
    feasible: bool
    metrics: dict[str, float]
    constraints: tuple[ConstraintReport, ...]
    verdict: Verdict
    electrical: dict[str, Any]
    history: tuple[IterationRecord, ...]
    resumed_from: int
    wall_time_s: float
    workers: int
    trace: StrideTrace | None = None

    @property
    def convergence(self) -> float:
        """Relative improvement of the best cost over the last 20 % of the iterations [-]
        (:func:`mjleg.optimise.swarm.convergence`; 0: no improvement there)."""
        return convergence([h.best_cost for h in self.history])[0]

    @property
    def message(self) -> str:
        limits = self.problem.limits
        if self.feasible:
            return f"feasible design found (limit set {limits!r})"
        relax = relax_text(self.problem.relax, times="×") or "none"
        return (
            f"NO FEASIBLE DESIGN under limit set {limits!r} (relaxation: {relax}): the best design is "
            f"{self.verdict.line}; relax a limit (e.g. --relax rms_torque=1.2), widen the bounds or choose a "
            "larger motor"
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-able result (design, objective, energies, constraints, seed, versions, wall time)."""
        from importlib.metadata import version

        import mujoco

        from mjleg import __version__

        return {
            "joint": self.problem.joint,
            "config": self.problem.space.config.value,
            "motor": self.problem.space.motor,
            "feasible": self.feasible,
            "message": self.message,
            "design": self.design.to_dict(),
            "parameters": self.parameters,
            "bounds": {p.name: [p.low, p.high, p.unit] for p in self.problem.space.parameters},
            "objective": {
                "cost": _json_float(self.cost),
                "value": _json_float(self.objective),
                "energy_weight_per_J": self.problem.energy_weight,
                "power_weight_per_W": self.problem.power_weight,
                "electrical_energy_J": _json_float(self.metrics["electrical_energy"]),
                "peak_electrical_power_W": _json_float(self.metrics["peak_electrical_power"]),
                "penalty": self.problem.penalty,
                "penalty_offset": PENALTY_OFFSET,
            },
            "metrics": {k: _json_float(v) for k, v in self.metrics.items()},
            "constraints": [c.to_dict() for c in self.constraints],
            "limits": self.problem.limits,
            "feasibility": {self.problem.joint: self.verdict.to_dict()},
            "relax": dict(self.problem.relax),
            "supply_voltage_V": self.problem.supply_voltage,
            "electrical": self.electrical,
            "pso": {
                **dataclasses.asdict(self.settings),
                "workers": self.workers,
                "resumed_from": self.resumed_from,
                "timestep_s": self.problem.timestep,
                "max_strides": self.problem.max_strides,
                "fingerprint": self.problem.fingerprint(),
            },
            "seed": self.settings.seed,
            "convergence": {
                "relative_improvement": _json_float(self.convergence),
                "window_fraction": CONVERGENCE_FRACTION,
                "window_start_iteration": convergence([h.best_cost for h in self.history])[1],
                "definition": "(best cost before the window - final best cost) / max(|both|)",
            },
            "history": [h.to_dict(self.problem.space.names) for h in self.history],
            "versions": {
                "mjleg": __version__,
                "mujoco": mujoco.__version__,
                "pyswarms": version("pyswarms"),
                "numpy": np.__version__,
            },
            "wall_time_s": self.wall_time_s,
        }

    def write_json(self, path: str | Path, *, extra: Mapping[str, Any] | None = None) -> Path:
        """Write :meth:`to_dict` atomically, with ``extra`` keys (e.g. the run configuration) added."""
        payload = {**self.to_dict(), **_sanitize(dict(extra or {}))}
        return atomic_write_text(path, json.dumps(payload, indent=2, allow_nan=False))


def _json_float(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return v


def _electrical_summary(trace: StrideTrace, design: LegDesign, problem: Problem) -> dict[str, Any]:
    import warnings

    from mjleg.electrical.energy import run_electrical, summary_dict

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            # thermal is in the metrics already (and is the slow stage); supply is the study's business
            result = run_electrical(trace, design, stages=("drivetrain", "motor", "energy"),
                                    options=problem.electrical, motors=problem.space.catalogue)
        except MjlegError as exc:  # keep the optimisation result even if a stage refuses
            return {"error": str(exc)}
    return _sanitize(summary_dict(result))


def _sanitize(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _sanitize(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_sanitize(v) for v in obj]
    if isinstance(obj, float):
        return _json_float(obj)
    return obj


def _append_log(path: Path, record: IterationRecord, names: Sequence[str]) -> None:
    with path.open("a", encoding="utf-8") as fh:
        fh.write(json.dumps(record.to_dict(names)) + "\n")
        fh.flush()
        os.fsync(fh.fileno())


def optimise(
    problem: Problem,
    gait: Gait,
    *,
    settings: PSOSettings = PSOSettings(),
    workers: int = 1,
    checkpoint: str | Path | None = None,
    resume: bool = False,
    log_path: str | Path | None = None,
    on_iteration: Callable[[IterationRecord], None] | None = None,
    keep_trace: bool = False,
    evaluator: RolloutEvaluator | None = None,
    fresh: bool = False,
    reuse_stale: bool = False,
) -> OptimisationResult:
    """Optimise one joint's design on the MuJoCo rollout and report the best design.

    Args:
        problem: from :func:`make_problem`.
        gait: the reference stride.
        settings: swarm settings.
        workers: processes evaluating the swarm (the result does not depend on it).
        checkpoint: checkpoint file (see :func:`run_pso`); resume: continue from it.
        log_path: JSON-lines file with each iteration's best cost and design (rewritten from the checkpoint's
            history on resume, so it always matches the run).
        on_iteration: progress callback.
        keep_trace: keep the best design's stride trace in the result (for plots).
        evaluator: an open :class:`RolloutEvaluator` for the same design space to reuse (banks, workers;
            it is not closed here); by default one is made and closed.
        fresh, reuse_stale: what may happen to an existing checkpoint (:func:`run_pso`).
    """
    t0 = time.perf_counter()
    names = problem.space.names
    logp = Path(log_path) if log_path is not None else None

    def record(rec: IterationRecord) -> None:
        if logp is not None:
            _append_log(logp, rec, names)
        if on_iteration is not None:
            on_iteration(rec)

    own = evaluator is None
    ev = (
        RolloutEvaluator(problem, gait, swarm_size=settings.swarm_size, workers=workers)
        if own
        else evaluator.with_problem(problem)
    )
    try:
        if logp is not None:
            previous = checkpoint_history(checkpoint) if resume and checkpoint is not None else []
            atomic_write_text(logp, "".join(json.dumps(h.to_dict(names)) + "\n" for h in previous))
        run = run_pso(
            ev,
            problem.space.lower,
            problem.space.upper,
            settings=settings,
            checkpoint=checkpoint,
            resume=resume,
            fingerprint=problem.fingerprint(),
            on_iteration=record if logp is not None or on_iteration is not None else None,
            fresh=fresh,
            reuse_stale=reuse_stale,
        )
        best = run.best_position
        metrics, trace = ev.evaluate_one(best)
    finally:
        if own:
            ev.close()
    arrays = {k: np.array([v]) for k, v in metrics.items()}
    cost, objective, _ = evaluate_cost(problem, arrays)
    best_verdict = verdict(problem, metrics)
    design = problem.space.to_leg(best)
    return OptimisationResult(
        problem=problem,
        settings=settings,
        design=design,
        parameters=problem.space.named(best),
        cost=float(cost[0]),
        objective=float(objective[0]),
        feasible=best_verdict.feasible,
        metrics=metrics,
        constraints=best_verdict.checks,
        verdict=best_verdict,
        electrical=_electrical_summary(trace, design, problem),
        history=run.history,
        resumed_from=run.resumed_from,
        wall_time_s=time.perf_counter() - t0,
        workers=ev.workers,
        trace=trace if keep_trace else None,
    )


def optimise_relaxed(
    problems: Sequence[Problem], gait: Gait, *, settings: PSOSettings, keep_trace: bool = False
) -> tuple[OptimisationResult, tuple[tuple[dict[str, float], bool], ...]]:
    """Optimise ``problems`` (the same design space, e.g. ever more relaxed limits) in turn until one has a
    feasible design; one evaluator in this process (``workers = 1``: the unit of work of the study, of
    ``optimize --seeds`` and of a cluster task).

    Returns:
        ``(result, attempts)``: the first feasible result (else the last problem's) and ``(relax, feasible)``
        of each problem run.
    """
    if not problems:
        raise OptimiseError("optimise_relaxed needs at least one problem")
    attempts: list[tuple[dict[str, float], bool]] = []
    with RolloutEvaluator(problems[0], gait, swarm_size=settings.swarm_size, workers=1) as evaluator:
        for problem in problems:
            result = optimise(problem, gait, settings=settings, keep_trace=keep_trace, evaluator=evaluator)
            attempts.append((dict(problem.relax), result.feasible))
            if result.feasible:
                break
    return result, tuple(attempts)
