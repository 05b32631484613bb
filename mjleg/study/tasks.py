"""The study's optimisations as tasks: one per case, motor, seed and limit set (:class:`StudyTask`), run in
any process by :func:`run_task`, scheduled by :func:`run_optimisations` on an executor of
:mod:`mjleg.runs.executors`.

A case whose best design under the main limit set does not settle a compared set (:func:`compared_case`) is
re-optimised under it by follow-up tasks, started as soon as the case's last seed finishes.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from mjleg.electrical.feasibility import DEFAULT_LIMITS, LIMIT_SETS, Verdict, limit_set
from mjleg.errors import OptimiseError
from mjleg.optimise.gaits import GaitSet, MultiGaitEvaluator, RobustnessRow, make_evaluator, robustness_table
from mjleg.optimise.objective import Problem, make_problem
from mjleg.optimise.optimiser import OptimisationResult, optimise
from mjleg.optimise.stored_results import outcome_data, outcome_from
from mjleg.optimise.swarm import PSOSettings
from mjleg.runs.executors import ExecutorSpec, Task
from mjleg.runs.executors import run_tasks as run_executor_tasks
from mjleg.runs.task_store import EntryError, Fields, ResultCodec, TaskStore, digest, record_data
from mjleg.sim.gait import Gait
from mjleg.study.settings import CASES, StudySettings

__all__ = [
    "StudyTask", "StudyCase", "CaseSummary", "StudyRuns", "study_tasks", "run_task", "task_key",
    "task_problems", "STUDY_CASE",
    "study_inputs", "compared_case", "run_optimisations",
]


@dataclasses.dataclass(frozen=True, kw_only=True)
class StudyCase:
    """One optimisation of the study and its outcome.

    Attributes:
        joint, config, label, motor: what was optimised (label: the paper's name).
        result: the accepted optimisation (first feasible relaxation step, else the last step).
        attempts: ``(relaxation, feasible)`` of each step run.
        seed: the PSO seed; limits: the limit set it was optimised under.
        attempt_verdicts: the verdict line of each step's best design (e.g. the nominal step's
            ``INFEASIBLE: rms_torque +27 %``, which says which limit binds before any relaxation).
        gait_rows: with several gaits, the chosen design on each gait (:func:`mjleg.optimise.gaits.
            robustness_table`); empty for one gait.
    """

    joint: str
    config: str
    label: str
    motor: str
    result: OptimisationResult
    attempts: tuple[tuple[dict[str, float], bool], ...]
    seed: int = 0
    limits: str = DEFAULT_LIMITS
    attempt_verdicts: tuple[str, ...] = ()
    gait_rows: tuple[RobustnessRow, ...] = ()

    @property
    def key(self) -> str:
        return f"{self.joint}/{self.config}/{self.motor}"


@dataclasses.dataclass(frozen=True, kw_only=True)
class StudyTask:
    """One optimisation to run: a case of Tables II–III, a motor, a seed and a limit set (the study's unit of
    work; :func:`study_tasks` lists them, :func:`run_task` runs one, in any process).

    ``first_step`` is the index of the first relaxation step of :attr:`StudySettings.relax_steps` to run
    (a stricter set's re-optimisation starts where the main set first found a feasible design: its earlier
    steps cannot be met when the looser set's could not)."""

    joint: str
    config: str
    label: str
    motor: str
    seed: int
    limits: str
    first_step: int = 0


@dataclasses.dataclass(frozen=True, kw_only=True)
class CaseSummary:
    """Every seed of one case under one limit set, and the verdict of its best design.

    Attributes:
        joint, config, label, motor, limits: the case and the limit set it is judged under.
        runs: one optimisation per seed (under ``limits``, or under the study's main set when ``reused``).
        reused: the runs are the main limit set's: its best design already satisfies ``limits``, so it is
            also the best design under them (a stricter set only removes designs) and was not re-optimised.
        relax: relaxation of ``limits`` the verdict uses (``None``: the best run's own).
    """

    joint: str
    config: str
    label: str
    motor: str
    limits: str
    runs: tuple[StudyCase, ...]
    reused: bool = False
    relax: Mapping[str, float] | None = None

    @property
    def best(self) -> StudyCase:
        """The run with the lowest cost (ties: the lowest seed)."""
        return min(self.runs, key=lambda r: (r.result.cost, r.seed))

    @property
    def verdict(self) -> Verdict:
        """The best design's verdict under ``limits`` (with the relaxation it was accepted at)."""
        r = self.best.result
        if r.problem.limits == self.limits and self.relax is None:
            return r.verdict
        relax = r.problem.relax if self.relax is None else self.relax
        ls = limit_set(self.limits, relax=relax, supply_voltage=r.problem.supply_voltage)
        return ls.check(r.problem.motor, r.metrics, joint=self.joint)

    def spread(self, metric: str) -> tuple[float, float, float]:
        """(min, median, max) over the seeds of ``objective`` or ``electrical_energy``."""
        values = [
            r.result.objective if metric == "objective" else r.result.metrics[metric] for r in self.runs
        ]
        return float(np.min(values)), float(np.median(values)), float(np.max(values))


def study_tasks(
    settings: StudySettings, *, limits: str | None = None, cases: Sequence[tuple[str, str, str]] | None = None
) -> tuple[StudyTask, ...]:
    """The optimisations of the study under one limit set: every case × motor × seed, in that order."""
    name = settings.limits if limits is None else limits
    chosen = CASES if cases is None else cases
    return tuple(
        StudyTask(joint=j, config=c, label=label, motor=m, seed=seed, limits=name)
        for j, c, label in chosen
        for m in settings.motors
        for seed in settings.seed_values
    )


def task_problems(task: StudyTask, settings: StudySettings) -> list[Problem]:
    """The relaxation steps ``task`` optimises in turn (from its ``first_step``)."""
    return [
        make_problem(
            task.joint,
            task.config,
            task.motor,
            relax=settings.relax_for(step, task.limits),
            energy_weight=settings.energy_weight,
            power_weight=settings.power_weight,
            timestep=settings.timestep,
            limits=task.limits,
            motors=settings.catalogue,
            electrical=settings.electrical,
        )
        for step in settings.relax_steps[task.first_step:]
    ]


def _swarm(task: StudyTask, settings: StudySettings) -> PSOSettings:
    return PSOSettings(swarm_size=settings.swarm_size, iterations=settings.iterations, seed=task.seed)


def run_task(task: StudyTask, gait: Gait | GaitSet, settings: StudySettings) -> StudyCase:
    """One optimisation with the relaxation steps (in whichever process runs it)."""
    warnings.simplefilter("ignore", RuntimeWarning)
    attempts = []
    lines = []
    result = None
    pso = _swarm(task, settings)
    problems = task_problems(task, settings)
    reference = gait.gaits[0] if isinstance(gait, GaitSet) else gait
    rows: tuple[RobustnessRow, ...] = ()
    with make_evaluator(problems[0], gait, swarm_size=pso.swarm_size, workers=1) as evaluator:
        for step, problem in zip(settings.relax_steps[task.first_step:], problems, strict=True):
            result = optimise(problem, reference, settings=pso, keep_trace=True, evaluator=evaluator)
            attempts.append((dict(step), result.feasible))
            lines.append(result.verdict.line)
            if result.feasible:
                break
        if result is None:  # relax_steps is never empty (StudySettings refuses it)
            raise OptimiseError("no relaxation step was run")
        if isinstance(evaluator, MultiGaitEvaluator):
            best = result.problem.space.vector(result.design.joint(task.joint))
            rows = tuple(robustness_table(result.problem, {"weighted set": best}, evaluator.gaits,
                                          evaluator=evaluator))
    return StudyCase(
        joint=task.joint, config=task.config, label=task.label, motor=task.motor, result=result,
        attempts=tuple(attempts), seed=task.seed, limits=task.limits, attempt_verdicts=tuple(lines),
        gait_rows=rows,
    )


def _case_data(case: StudyCase) -> dict[str, Any]:
    return {**outcome_data(case.result, case.attempts), "attempt_verdicts": case.attempt_verdicts,
            "gait_rows": tuple(record_data(r) for r in case.gait_rows)}


def _case_from(value: Any, args: tuple[Any, ...]) -> StudyCase:
    """The stored :class:`StudyCase` of the task ``run_task(*args)``."""
    task, _, settings = args
    f = Fields(value, "result")
    result, attempts = outcome_from(f, task_problems(task, settings), _swarm(task, settings))
    lines = f.get("attempt_verdicts", "tuple")
    if len(lines) != len(attempts) or not all(type(line) is str for line in lines):
        raise EntryError(f"result.attempt_verdicts: expected {len(attempts)} verdict lines")
    rows = f.records("gait_rows", RobustnessRow)
    f.close()
    return StudyCase(joint=task.joint, config=task.config, label=task.label, motor=task.motor, result=result,
                     attempts=attempts, seed=task.seed, limits=task.limits, attempt_verdicts=lines,
                     gait_rows=rows)


#: How the task store keeps a study optimisation.
STUDY_CASE = ResultCodec(kind="study-case", encode=_case_data, decode=_case_from)


def task_key(task: StudyTask, inputs: str) -> str:
    """Task-store key of ``task``: the case, seed and limit set, and ``inputs`` (:func:`study_inputs`)."""
    start = f"-from{task.first_step}" if task.first_step else ""
    return f"{task.joint}-{task.config}-{task.motor}-seed{task.seed}-{task.limits}{start}-{inputs}"


def study_inputs(gait: Gait | GaitSet, settings: StudySettings) -> str:
    """Digest of everything a study task's answer depends on: the settings except the worker count, and the
    gait's data (a stored optimisation is only reused for the same inputs)."""
    return digest(dataclasses.replace(settings, workers=1), gait)


def _job(
    task: StudyTask, gait: Gait | GaitSet, settings: StudySettings, inputs: str, priority: int = 0
) -> Task:
    return Task(key=task_key(task, inputs), fn=run_task, args=(task, gait, settings), priority=priority,
                codec=STUDY_CASE)


def compared_case(cs: CaseSummary, name: str, settings: StudySettings) -> CaseSummary | tuple[StudyTask, ...]:
    """A case under the compared limit set ``name``: the main set's answer when it stands, else the tasks that
    re-optimise the case under ``name`` (one per seed).

    Only a stricter set (a superset of the main set's constraints) can reuse the main set's answer: when its
    best design satisfies the stricter set too (a stricter set only removes designs), or even the main set
    could not be met. A stricter set's re-optimisation starts at the relaxation step the main set was first
    met at: it cannot be met at an earlier one.
    """
    accepted_step = cs.best.attempts[-1][0]
    relax = settings.relax_for(accepted_step, name)
    as_other = dataclasses.replace(cs, limits=name, reused=True, relax=relax)
    stricter = set(LIMIT_SETS[name]) >= set(LIMIT_SETS[settings.limits])
    if stricter and (as_other.verdict.feasible or not cs.verdict.feasible):
        return as_other
    first = min(len(r.attempts) for r in cs.runs) - 1 if stricter else 0
    return tuple(
        StudyTask(joint=cs.joint, config=cs.config, label=cs.label, motor=cs.motor, seed=seed, limits=name,
                  first_step=first)
        for seed in settings.seed_values
    )


@dataclasses.dataclass(frozen=True, kw_only=True)
class StudyRuns:
    """Every optimisation of a study: ``summaries`` as :attr:`StudyResult.summaries`, ``tasks_run`` (seeds ×
    cases, plus the re-optimisations under compared sets) and ``resumed`` (loaded from the task store)."""

    summaries: dict[str, tuple[CaseSummary, ...]]
    tasks_run: int
    resumed: int


def run_optimisations(
    cases: Sequence[tuple[str, str, str]],
    gait: Gait | GaitSet,
    settings: StudySettings,
    *,
    on_case: Callable[[StudyCase, int, int], None] | None = None,
    executor: ExecutorSpec,
    store: TaskStore | None = None,
    resume: bool = False,
) -> StudyRuns:
    """Every case × motor × seed under the main limit set, and each compared set's re-optimisations.

    A case's re-optimisations under a compared set are follow-up tasks of its last seed
    (:func:`compared_case`), started as soon as that seed finishes and ahead of the main set's waiting tasks,
    so no worker idles while the others finish the main set.
    """
    (runs,) = run_optimisation_batches([(cases, gait, settings)], on_case=on_case, executor=executor,
                                       store=store, resume=resume)
    return runs


class _Batch:
    """One study's part of a batch of tasks: its tasks, and the follow-ups its finished seeds call for."""

    def __init__(self, cases: Sequence[tuple[str, str, str]], gait: Gait | GaitSet,
                 settings: StudySettings) -> None:
        self.gait, self.settings = gait, settings
        self.inputs = study_inputs(gait, settings)
        self.main = study_tasks(settings, cases=cases)
        self.compared = tuple(name for name in settings.compare_limits if name != settings.limits)
        self.seeds: dict[tuple[str, str, str], list[StudyCase]] = {}
        self.reused: dict[str, list[CaseSummary]] = {name: [] for name in self.compared}

    def jobs(self) -> list[Task]:
        return [_job(t, self.gait, self.settings, self.inputs) for t in self.main]

    def follow(self, run: StudyCase) -> list[Task]:
        """The compared sets' re-optimisations of ``run``'s case once its last seed is in."""
        settings = self.settings
        if run.limits != settings.limits:
            return []
        done = self.seeds.setdefault((run.joint, run.config, run.motor), [])
        done.append(run)
        if len(done) < settings.seeds:
            return []
        (cs,) = _summaries(done, settings.limits)
        jobs = []
        for name in self.compared:
            answer = compared_case(cs, name, settings)
            if isinstance(answer, CaseSummary):
                self.reused[name].append(answer)
            else:
                jobs += [_job(t, self.gait, settings, self.inputs, priority=1) for t in answer]
        return jobs

    def runs(self, runs: list[StudyCase], resumed: int) -> StudyRuns:
        order = {(t.joint, t.config, t.motor): i for i, t in enumerate(self.main)}

        def under(name: str) -> tuple[CaseSummary, ...]:
            """Every case under limit set ``name``, in the study's case order."""
            found = self.reused.get(name, []) + _summaries([r for r in runs if r.limits == name], name)
            return tuple(sorted(found, key=lambda cs: order[(cs.joint, cs.config, cs.motor)]))

        summaries = {name: under(name) for name in (self.settings.limits, *self.compared)}
        return StudyRuns(summaries=summaries, tasks_run=len(runs), resumed=resumed)


def run_optimisation_batches(
    plans: Sequence[tuple[Sequence[tuple[str, str, str]], Gait | GaitSet, StudySettings]],
    *,
    on_case: Callable[[StudyCase, int, int], None] | None = None,
    on_plan_case: Callable[[int, StudyCase, int, int], None] | None = None,
    executor: ExecutorSpec,
    store: TaskStore | None = None,
    resume: bool = False,
    client: Any | None = None,  # noqa: ANN401 - a distributed.Client
) -> list[StudyRuns]:
    """:func:`run_optimisations` of several studies ``(cases, gait, settings)`` as one batch of tasks, so no
    worker waits for one study's last task while another's are waiting (a task's result does not depend on
    the batch it runs in). ``on_case(case, done, total)`` or ``on_plan_case(plan, case, done, total)`` is
    called as each task finishes (``plan``: its index in ``plans``). ``client``: an open Dask client to use
    (Dask executors only; default: connect for this batch).

    Raises:
        OptimiseError: two plans with the same inputs (their tasks would share keys).
    """
    batches = [_Batch(cases, gait, settings) for cases, gait, settings in plans]
    owner: dict[str, int] = {}  # task key -> its plan
    jobs: list[Task] = []
    for i, batch in enumerate(batches):
        for job in batch.jobs():
            if job.key in owner:
                raise OptimiseError(f"plans {owner[job.key]} and {i} of the batch have the same inputs")
            owner[job.key] = i
            jobs.append(job)

    def follow(key: str, run: StudyCase) -> list[Task]:
        more = batches[owner[key]].follow(run)
        owner.update(dict.fromkeys((job.key for job in more), owner[key]))
        return more

    def done(key: str, run: StudyCase, n: int, total: int) -> None:
        if on_case is not None:
            on_case(run, n, total)
        if on_plan_case is not None:
            on_plan_case(owner[key], run, n, total)

    out = run_executor_tasks(jobs, executor=executor, store=store, resume=resume, on_done=done, follow=follow,
                             client=client)
    return [batch.runs([r for k, r in out.results.items() if owner[k] == i],
                       resumed=sum(owner[k] == i for k in out.loaded))
            for i, batch in enumerate(batches)]


def _summaries(runs: Sequence[StudyCase], limits: str) -> list[CaseSummary]:
    """One summary per case of ``runs`` (all under ``limits``), its seeds in seed order."""
    groups: dict[tuple[str, str, str], list[StudyCase]] = {}
    for r in runs:
        groups.setdefault((r.joint, r.config, r.motor), []).append(r)
    return [
        CaseSummary(joint=j, config=c, label=g[0].label, motor=m, limits=limits,
                    runs=tuple(sorted(g, key=lambda r: r.seed)))
        for (j, c, m), g in groups.items()
    ]
