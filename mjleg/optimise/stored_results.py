"""An optimisation's result as plain data for the task store (:mod:`mjleg.runs.task_store`), and back.

What is stored is what the optimisation found: the best design, its cost, metrics, constraint checks and
verdict, the electrical summary, the iteration history and (when kept) the best design's stride trace. What
it was asked, the problem and the swarm settings, are the task's own inputs (its key digests them), so
:func:`outcome_from` takes them from the task. Every field is type-checked on the way back
(:class:`~mjleg.runs.task_store.Fields`): an entry that is not of this form raises
:class:`~mjleg.runs.task_store.EntryError` naming the field.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from mjleg.electrical.feasibility import ConstraintCheck, Verdict
from mjleg.optimise.objective import Problem
from mjleg.optimise.optimiser import OptimisationResult
from mjleg.optimise.swarm import IterationRecord, PSOSettings
from mjleg.params import JointDesign, LegDesign
from mjleg.runs.task_store import EntryError, Fields, record, record_data
from mjleg.sim.trace import LockEvent, StrideTrace

__all__ = ["Attempts", "outcome_data", "outcome_from", "result_data", "result_from"]

#: ``(relaxation, feasible)`` of each relaxation step an optimisation ran.
Attempts = tuple[tuple[dict[str, float], bool], ...]


def _verdict_data(v: Verdict) -> dict[str, Any]:
    return {"joint": v.joint, "limits": v.limits, "relax": dict(v.relax),
            "checks": tuple(record_data(c) for c in v.checks), "stride_issues": tuple(v.stride_issues)}


def _verdict_from(f: Fields) -> Verdict:
    issues = f.get("stride_issues", "tuple")
    if not all(isinstance(i, str) for i in issues):
        raise EntryError("result.verdict.stride_issues: expected strings only")
    out = Verdict(joint=f.get("joint", "str"), limits=f.get("limits", "str"), relax=f.floats("relax"),
                  checks=f.records("checks", ConstraintCheck), stride_issues=tuple(issues))
    f.close()
    return out


def _design_from(f: Fields) -> LegDesign:
    """The design of :meth:`LegDesign.to_dict` (every field given; the units validate their values)."""
    units = {name: JointDesign(**f.get(name, "dict")) for name in ("knee", "ankle")}
    f.close()
    return LegDesign(**units)


def _trace_data(t: StrideTrace | None) -> dict[str, Any] | None:
    if t is None:
        return None
    arrays, header = t.to_arrays()
    return {"arrays": arrays, "header": header}


def _trace_from(f: Fields) -> StrideTrace:
    arrays, raw = f.get("arrays", "dict"), f.get("header", "dict")
    f.close()
    if not all(isinstance(a, np.ndarray) for a in arrays.values()):
        raise EntryError("result.trace.arrays: expected arrays only")
    header = Fields(raw, "result.trace.header")
    for name in ("period", "timestep", "periodicity_residual"):
        header.get(name, "float")
    for name in ("strides_run", "steps_simulated"):
        header.get(name, "int")
    header.floats("reduction")
    ends = header.get("lock_end_state", "dict")
    if not all(v is None or (isinstance(v, int) and not isinstance(v, bool)) for v in ends.values()):
        raise EntryError("result.trace.header.lock_end_state: expected lock state codes only")
    header.get("meta", "dict")
    for i, e in enumerate(header.get("events", "list")):
        record(LockEvent, e, f"result.trace.header.events[{i}]")
    header.close()
    try:
        return StrideTrace.from_arrays(arrays, raw)
    except KeyError as exc:
        raise EntryError(f"result.trace.arrays: missing {exc}") from None


def result_data(r: OptimisationResult) -> dict[str, Any]:
    """What ``r`` found, as plain data (its problem and settings are left out: the task's inputs)."""
    return {
        "design": r.design.to_dict(), "parameters": dict(r.parameters), "cost": r.cost,
        "objective": r.objective, "feasible": r.feasible, "metrics": dict(r.metrics),
        "constraints": tuple(record_data(c) for c in r.constraints), "verdict": _verdict_data(r.verdict),
        "electrical": r.electrical, "history": tuple(record_data(h) for h in r.history),
        "resumed_from": r.resumed_from, "wall_time_s": r.wall_time_s, "workers": r.workers,
        "trace": _trace_data(r.trace),
    }


def result_from(f: Fields, problem: Problem, settings: PSOSettings) -> OptimisationResult:
    """The :class:`OptimisationResult` of :func:`result_data`'s fields, for ``problem`` and ``settings``.

    Raises:
        EntryError: a field missing or of the wrong type, or a verdict for another joint or limit set.
    """
    verdict = _verdict_from(f.sub("verdict"))
    if (verdict.joint, verdict.limits) != (problem.joint, problem.limits):
        raise EntryError(f"result.verdict: for the {verdict.joint} under {verdict.limits!r}, expected the "
                         f"{problem.joint} under {problem.limits!r}")
    trace = f.get("trace", "dict", optional=True)
    out = OptimisationResult(
        problem=problem, settings=settings, design=_design_from(f.sub("design")),
        parameters=f.floats("parameters"), cost=f.get("cost", "float"), objective=f.get("objective", "float"),
        feasible=f.get("feasible", "bool"), metrics=f.floats("metrics"),
        constraints=f.records("constraints", ConstraintCheck), verdict=verdict,
        electrical=f.get("electrical", "dict"), history=f.records("history", IterationRecord),
        resumed_from=f.get("resumed_from", "int"), wall_time_s=f.get("wall_time_s", "float"),
        workers=f.get("workers", "int"),
        trace=None if trace is None else _trace_from(Fields(trace, "result.trace")),
    )
    f.close()
    return out


def outcome_data(result: OptimisationResult, attempts: Attempts) -> dict[str, Any]:
    """An optimisation with relaxation steps as plain data: ``result`` (:func:`result_data`), ``attempts``."""
    return {"result": result_data(result), "attempts": attempts}


def outcome_from(f: Fields, problems: Sequence[Problem], settings: PSOSettings
                 ) -> tuple[OptimisationResult, Attempts]:
    """``(result, attempts)`` of :func:`outcome_data`'s fields; ``problems``: the relaxation steps the task
    was given (the result is the last attempted step's)."""
    attempts = f.get("attempts", "tuple")
    for i, a in enumerate(attempts):
        if not (type(a) is tuple and len(a) == 2 and type(a[1]) is bool):
            raise EntryError(f"result.attempts[{i}]: expected (relaxation, feasible)")
        Fields({"relax": a[0]}, f"result.attempts[{i}]").floats("relax")
    if not 1 <= len(attempts) <= len(problems):
        raise EntryError(f"result.attempts: {len(attempts)} steps, the task has {len(problems)}")
    result = result_from(f.sub("result"), problems[len(attempts) - 1], settings)
    return result, attempts
