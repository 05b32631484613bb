"""The paper's study (section V): every optimisation, the supply with and without transfer, and a report.

:func:`run_study` runs the optimisations of Tables II and III on one gait (ankle: SEA, FSS+SEA, LPS+SEA; knee:
SEA+FSS, i.e. our knee ``sea`` with the K_p2 stop, and LPS+SEA; each with EC30-4p, EC22-4p and BP3274-4p),
independent optimisations as tasks of :func:`mjleg.search.executors.run_tasks` (one optimisation per task, one
core each: a local process pool by default, or a Dask cluster), each finished one kept in a task store so an
interrupted study resumes. An
optimisation with no feasible design is rerun with the RMS-torque limit relaxed step by step (the paper's
+20 %
and +40 %, :attr:`StudySettings.relax_steps`); the report says which relaxation each design needed, and flags
designs that stay infeasible (the least-violating design is then reported).

Then the supply model (:mod:`mjleg.electrical.supply`, through
:func:`mjleg.electrical.energy.run_electrical`) runs on the
combinations of best designs with the EC30-4p at both joints (the paper's Fig. 10–11): SEA (ankle SEA + knee
SEA+FSS), FSS (ankle FSS+SEA + knee SEA+FSS) and LPS (ankle LPS+SEA + knee LPS+SEA), with and without energy
transfer.

A one-joint gait (:attr:`mjleg.sim.gait.Gait.joints` ``("ankle",)`` or ``("knee",)``) runs only that joint's
optimisations (:func:`cases_for`); the supply combinations, the energy-transfer comparison and Fig. 10–11 need
both joints and are not computed (:attr:`StudyResult.supply` is empty, :attr:`StudyResult.supply_note` says
why), and the absent joint appears in no output.

:func:`write_report` writes a directory with ``table2_ankle.{md,csv}``, ``table3_knee.{md,csv}``,
``supply.{md,csv}``, ``comparison.{md,csv}`` (ratios against the paper's headline figures),
``fig8_ankle.png``,
``fig9_knee.png``, ``fig10_battery_current.png``, ``fig11_total_energy.png``, ``report.md`` (all of it, with
the notes on why absolute values differ) and ``study.json`` (every optimisation result).
"""

from __future__ import annotations

import dataclasses
import logging
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from mjleg.electrical.feasibility import DEFAULT_LIMITS, LIMIT_SETS, Verdict, limit_set
from mjleg.electrical.options import ElectricalOptions
from mjleg.electrical.pipeline import resolve_motors
from mjleg.errors import OptimiseError
from mjleg.motors import Motor
from mjleg.params import LegDesign
from mjleg.search.executors import ExecutorSpec, Task
from mjleg.search.executors import run_tasks as run_executor_tasks
from mjleg.search.gaits import GaitSet, MultiGaitEvaluator, RobustnessRow, make_evaluator, robustness_table
from mjleg.search.objective import DEFAULT_TIMESTEP, make_problem
from mjleg.search.optimise import OptimisationResult, optimise
from mjleg.search.swarm import PSOSettings
from mjleg.search.task_store import TaskStore, digest
from mjleg.sim.fallback import FallbackResult, passive_fallback
from mjleg.sim.gait import Gait
from mjleg.sim.trace import StrideTrace

__all__ = [
    "StudySettings",
    "StudyCase",
    "StudyTask",
    "CaseSummary",
    "study_tasks",
    "run_task",
    "compared_case",
    "run_optimisations",
    "StudyRuns",
    "study_inputs",
    "task_key",
    "StudyResult",
    "PAPER",
    "SUPPLY_NEEDS_BOTH_JOINTS",
    "cases_for",
    "CASES",
    "MOTORS",
    "run_study",
    "quick_settings",
]

log = logging.getLogger(__name__)

#: The paper's motors (Table I), by the names the paper uses.
MOTORS: tuple[str, ...] = ("EC30-4p", "EC22-4p", "BP3274-4p")
#: (joint, config, paper's label) of every optimisation.
CASES: tuple[tuple[str, str, str], ...] = (
    ("ankle", "sea", "SEA"),
    ("ankle", "fss", "FSS+SEA"),
    ("ankle", "lps", "LPS+SEA"),
    ("knee", "sea", "SEA+FSS"),
    ("knee", "lps", "LPS+SEA"),
)
#: Why a one-joint study has no supply section (:attr:`StudyResult.supply_note`).
SUPPLY_NEEDS_BOTH_JOINTS = (
    "the supply combinations (SEA, FSS, LPS), the energy transfer between the knee and the ankle and "
    "Fig. 10-11 need both joints and are not computed for a one-joint gait"
)


def cases_for(joints: Sequence[str]) -> tuple[tuple[str, str, str], ...]:
    """The cases of :data:`CASES` on the joints ``joints`` (the gait's), in the paper's order."""
    return tuple(case for case in CASES if case[0] in joints)


#: Supply combinations: name → (ankle config, knee config).
COMBINATIONS: dict[str, tuple[str, str]] = {
    "SEA": ("sea", "sea"),
    "FSS": ("fss", "sea"),
    "LPS": ("lps", "lps"),
}
#: Motor of the supply combinations and the torque/power figures (the paper's Fig. 8–11 use the EC30 4-pole).
FIGURE_MOTOR = "EC30-4p"

#: The paper's headline figures (section V; 75 kg subject, its own gait data).
PAPER: dict[str, float] = {
    "ankle_energy_lps_vs_sea": -0.24,
    "ankle_energy_lps_vs_fss": -0.06,
    "knee_harvest_lps_vs_sea": +0.38,
    "ankle_peak_torque_lps_vs_sea": -0.50,  # 166 -> 83 N·m
    "ankle_peak_power_lps_vs_sea": -0.33,  # 352 -> 235 W
    "knee_peak_torque_lps_vs_sea": -0.57,  # 35 -> 15 N·m
    "battery_rms_current_lps_vs_sea": -0.29,  # 1.71 -> 1.21 A
    "total_energy_transfer_lps_vs_sea": -0.33,  # 22 J vs 33 J
    "total_energy_transfer_fss_vs_sea": -0.21,
}
PAPER_ABSOLUTE: dict[str, tuple[float, float, str]] = {
    "ankle_peak_torque_lps_vs_sea": (166.0, 83.0, "N·m"),
    "ankle_peak_power_lps_vs_sea": (352.0, 235.0, "W"),
    "knee_peak_torque_lps_vs_sea": (35.0, 15.0, "N·m"),
    "battery_rms_current_lps_vs_sea": (1.71, 1.21, "A"),
    "total_energy_transfer_lps_vs_sea": (33.0, 22.0, "J"),
}
#: Net joint work per stride [J]: the paper's gait (its Fig. 1, 75 kg) and ours (embedded Winter 2009 stride).
PAPER_NET_WORK = {"ankle": 16.0, "knee": -12.0}


@dataclasses.dataclass(frozen=True, kw_only=True)
class StudySettings:
    """Settings of the whole study.

    Attributes:
        swarm_size, iterations: PSO settings of every optimisation (default 40 × 100, the paper's budget).
        seed: first seed; seeds: optimisations per case, from seeds ``seed, seed + 1, …`` (the tables report
            the best, the spread and the winning seed).
        limits: limit set of the optimisations (``paper``, default, or ``strict``).
        compare_limits: further limit sets reported side by side (default ``("strict",)``); a case whose best
            design already satisfies such a set is not re-optimised under it (see :func:`run_study`).
        timestep: MuJoCo timestep of the optimisation rollouts [s].
        workers: optimisations run at once (one process each).
        relax_steps: relaxations tried in turn while an optimisation has no feasible design.
        energy_weight [1/J], power_weight [1/W]: objective weights.
        motors: motors to run (default all three of the paper).
        user_motors: motors added to (or overriding) the built-in catalogue (e.g. from
            :func:`mjleg.motors.user_catalogue`); ``motors`` may name them.
        electrical: drivetrain, motor, thermal and supply options of the optimisations and the supply runs.
    """

    swarm_size: int = 40
    iterations: int = 100
    seed: int = 0
    seeds: int = 1
    limits: str = DEFAULT_LIMITS
    compare_limits: tuple[str, ...] = ("strict",)
    timestep: float = DEFAULT_TIMESTEP
    workers: int = 2
    relax_steps: tuple[Mapping[str, float], ...] = ({}, {"rms_torque": 1.2}, {"rms_torque": 1.4})
    energy_weight: float = 1.0
    power_weight: float = 0.01
    motors: tuple[str, ...] = MOTORS
    user_motors: tuple[Motor, ...] = ()
    electrical: ElectricalOptions = dataclasses.field(default_factory=ElectricalOptions)

    @property
    def catalogue(self) -> dict[str, Motor] | None:
        """The user motors by key, or ``None``."""
        return {m.key: m for m in self.user_motors} or None

    def __post_init__(self) -> None:
        PSOSettings(swarm_size=self.swarm_size, iterations=self.iterations, seed=self.seed)  # validates
        if not isinstance(self.seeds, int) or isinstance(self.seeds, bool) or self.seeds < 1:
            raise OptimiseError(f"seeds must be an int ≥ 1, got {self.seeds!r}")
        for name in (self.limits, *self.compare_limits):
            limit_set(name)  # refuses unknown sets by name
        if not isinstance(self.workers, int) or self.workers < 1:
            raise OptimiseError(f"workers must be an int ≥ 1, got {self.workers!r}")
        if not self.relax_steps:
            raise OptimiseError("relax_steps must hold at least one step (use ({},) for no relaxation)")
        for m in self.motors:
            make_problem("ankle", "sea", m, motors=self.catalogue)  # refuses unknown motors by name
        sets = (self.limits, *self.compare_limits)
        known = {c for name in sets for c in LIMIT_SETS[name]}
        for step in self.relax_steps:
            unknown = sorted(set(step) - known)
            if unknown:  # a name no set of the study holds (limit_set's message lists the constraints)
                limit_set(next(n for n in sets), relax={unknown[0]: 1.0})
            for name in sets:
                make_problem(
                    "ankle",
                    "sea",
                    relax=self.relax_for(step, name),
                    energy_weight=self.energy_weight,
                    power_weight=self.power_weight,
                    timestep=self.timestep,
                    limits=name,
                )

    @staticmethod
    def relax_for(step: Mapping[str, float], limits: str) -> dict[str, float]:
        """The part of a relaxation step that applies to limit set ``limits`` (e.g. a gearhead-speed
        relaxation acts on ``strict`` only)."""
        return {k: v for k, v in step.items() if k in LIMIT_SETS[limits]}

    @property
    def seed_values(self) -> tuple[int, ...]:
        """The seeds every case is optimised from."""
        return tuple(range(self.seed, self.seed + self.seeds))

    def relaxed(self, relax: Mapping[str, float]) -> StudySettings:
        """These settings with ``relax`` ({constraint: factor ≥ 1}) applied on top of every relaxation step; a
        factor a step also sets multiplies it (e.g. ``rms_torque`` 1.1 on the ×1.4 step gives ×1.54)."""
        steps = tuple({k: relax.get(k, 1.0) * step.get(k, 1.0) for k in {**relax, **step}}
                      for step in self.relax_steps)
        return dataclasses.replace(self, relax_steps=steps)


def quick_settings(**overrides: Any) -> StudySettings:
    """The ``--quick`` study: 6 particles × 4 iterations at a 2 ms timestep, one relaxation step (RMS torque
    +40 %) (for tests and smoke runs; far from converged)."""
    return StudySettings(
        **{
            "swarm_size": 6,
            "iterations": 4,
            "timestep": 2e-3,
            "relax_steps": ({}, {"rms_torque": 1.4}),
            **overrides,
        }
    )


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
        gait_rows: with several gaits, the chosen design on each gait (:func:`mjleg.search.gaits.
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

    @property
    def case_key(self) -> tuple[str, str, str, str]:
        return (self.joint, self.config, self.motor, self.limits)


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


@dataclasses.dataclass(frozen=True, kw_only=True)
class SupplyCase:
    """Supply results of one design combination (EC30-4p at both joints).

    Attributes:
        name: ``SEA``, ``FSS`` or ``LPS``.
        design: the combined leg design.
        summary: :func:`mjleg.electrical.energy.summary_dict` of the full pipeline.
        trace: the stride of the combined design.
        battery_current: ``{"with_transfer": i_d, "without_transfer": i_d}`` over the stride [A].
        electrical_power: ``{"knee": p_e, "ankle": p_e}`` [W].
        mechanical_power: ``{"knee": p_m, "ankle": p_m}`` [W].
        bus_current: ``{"with_transfer": i_bus, "without_transfer": i_bus}``, the motor drivers' bus current
            [A] (the paper's Fig. 10).
        fallback: the design with the drivers off (open and shorted winding, :mod:`mjleg.sim.fallback`).
    """

    name: str
    design: LegDesign
    summary: dict[str, Any]
    trace: StrideTrace
    battery_current: dict[str, np.ndarray]
    electrical_power: dict[str, np.ndarray]
    mechanical_power: dict[str, np.ndarray]
    bus_current: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)
    fallback: FallbackResult | None = None


@dataclasses.dataclass(frozen=True, kw_only=True)
class StudyResult:
    """Everything :func:`write_report` needs.

    Attributes:
        cases: the best run of every case under the main limit set (:attr:`StudySettings.limits`).
        summaries: ``{limit set: every case's seeds and verdict}``, the main set first.
        tasks_run: optimisations run (seeds × cases, plus re-optimisations under a compared set).
        executor: where the optimisations ran (:meth:`ExecutorSpec.describe`); resumed_cases: optimisations
            loaded from the task store instead of run (a resumed study).
        joints: the joints the study covers (the gait's, ``("knee", "ankle")`` or one of them).
        supply_note: why :attr:`supply` is empty ("" when the supply was simulated).
        net_work: net joint work of the gait per stride [J], the joints covered only.
    """

    settings: StudySettings
    cases: tuple[StudyCase, ...]
    supply: tuple[SupplyCase, ...]
    wall_time_s: float
    gait_source: str
    net_work: dict[str, float]
    summaries: Mapping[str, tuple[CaseSummary, ...]] = dataclasses.field(default_factory=dict)
    tasks_run: int = 0
    executor: str = "local"
    resumed_cases: int = 0
    joints: tuple[str, ...] = ("knee", "ankle")
    supply_note: str = ""

    @property
    def both_joints(self) -> bool:
        """Whether the study covers the knee and the ankle (the supply and the transfer need both)."""
        return {"knee", "ankle"} <= set(self.joints)
    #: with a gait set: each gait's name and weight, ``"name (weight)"``; empty for one gait
    gait_names: tuple[str, ...] = ()

    def summary(self, joint: str, config: str, motor: str, limits: str | None = None) -> CaseSummary:
        name = self.settings.limits if limits is None else limits
        for c in self.summaries.get(name, ()):
            if (c.joint, c.config, c.motor) == (joint, config, motor):
                return c
        raise KeyError(f"{joint}/{config}/{motor} under {name!r} was not run")

    def case(self, joint: str, config: str, motor: str) -> StudyCase:
        for c in self.cases:
            if (c.joint, c.config, c.motor) == (joint, config, motor):
                return c
        raise KeyError(f"{joint}/{config}/{motor} was not run")

    def supply_case(self, name: str) -> SupplyCase:
        for s in self.supply:
            if s.name == name:
                return s
        raise KeyError(name)


# ----------------------------------------------------------------------------------------------- running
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


def run_task(task: StudyTask, gait: Gait | GaitSet, settings: StudySettings) -> StudyCase:
    """One optimisation with the relaxation steps (in whichever process runs it)."""
    warnings.simplefilter("ignore", RuntimeWarning)
    attempts = []
    lines = []
    result = None
    pso = PSOSettings(swarm_size=settings.swarm_size, iterations=settings.iterations, seed=task.seed)
    problems = [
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
    return Task(key=task_key(task, inputs), fn=run_task, args=(task, gait, settings), priority=priority)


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
    inputs = study_inputs(gait, settings)
    main = study_tasks(settings, cases=cases)
    seeds: dict[tuple[str, str, str], list[StudyCase]] = {}
    reused: dict[str, list[CaseSummary]] = {name: [] for name in settings.compare_limits}

    def follow(_: str, run: StudyCase) -> list[Task]:
        if run.limits != settings.limits:
            return []
        done = seeds.setdefault((run.joint, run.config, run.motor), [])
        done.append(run)
        if len(done) < settings.seeds:
            return []
        (cs,) = _summaries(sorted(done, key=lambda r: r.seed), settings.limits)
        jobs = []
        for name in settings.compare_limits:
            if name == settings.limits:
                continue
            answer = compared_case(cs, name, settings)
            if isinstance(answer, CaseSummary):
                reused[name].append(answer)
            else:
                jobs += [_job(t, gait, settings, inputs, priority=1) for t in answer]
        return jobs

    def done(_: str, run: StudyCase, n: int, total: int) -> None:
        if on_case is not None:
            on_case(run, n, total)

    out = run_executor_tasks([_job(t, gait, settings, inputs) for t in main], executor=executor, store=store,
                             resume=resume, on_done=done, follow=follow)
    runs = list(out.results.values())
    order = {(j, c, m): i for i, (j, c, m) in enumerate((t.joint, t.config, t.motor) for t in main)}

    def case_order(cs: CaseSummary) -> int:
        return order[(cs.joint, cs.config, cs.motor)]

    summaries = {settings.limits: tuple(_summaries(
        sorted((r for r in runs if r.limits == settings.limits), key=lambda r: r.seed), settings.limits))}
    for name in settings.compare_limits:
        if name == settings.limits:
            continue
        redone = sorted((r for r in runs if r.limits == name), key=lambda r: r.seed)
        summaries[name] = tuple(sorted(reused[name] + _summaries(redone, name), key=case_order))
    summaries[settings.limits] = tuple(sorted(summaries[settings.limits], key=case_order))
    return StudyRuns(summaries=summaries, tasks_run=len(runs), resumed=len(out.loaded))


def _summaries(runs: Sequence[StudyCase], limits: str, *, reused: bool = False) -> list[CaseSummary]:
    groups: dict[tuple[str, str, str], list[StudyCase]] = {}
    for r in runs:
        groups.setdefault((r.joint, r.config, r.motor), []).append(r)
    return [
        CaseSummary(joint=j, config=c, label=g[0].label, motor=m, limits=limits, runs=tuple(g), reused=reused)
        for (j, c, m), g in groups.items()
    ]


def _supply_case(
    name: str, ankle: OptimisationResult, knee: OptimisationResult, gait: Gait, settings: StudySettings
) -> SupplyCase:
    from mjleg.electrical.energy import run_electrical, summary_dict
    from mjleg.sim.rollout import RolloutSettings, simulate_design

    design = LegDesign(knee=knee.design.knee, ankle=ankle.design.ankle)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        trace = simulate_design(
            design, gait, timestep=DEFAULT_TIMESTEP, settings=RolloutSettings(max_strides=2),
            catalogue=settings.catalogue,
        )
        result = run_electrical(trace, design, options=settings.electrical, motors=settings.catalogue)
        fallback = passive_fallback(design, gait, timestep=DEFAULT_TIMESTEP,
                                    motors=resolve_motors(design, settings.catalogue))
    sup, mot, drv = result["supply"], result["motor"], result["drivetrain"]
    return SupplyCase(
        name=name,
        design=design,
        summary=summary_dict(result),
        trace=trace,
        battery_current={
            "with_transfer": sup.with_transfer.battery_current,
            "without_transfer": sup.without_transfer.battery_current,
        },
        electrical_power={j: mot.joint(j).electrical_power for j in ("knee", "ankle")},
        mechanical_power={j: drv.joint(j).mechanical_power for j in ("knee", "ankle")},
        bus_current={
            "with_transfer": sup.with_transfer.bus_current,
            "without_transfer": sup.without_transfer.bus_current,
        },
        fallback=fallback,
    )


def run_study(
    gait: Gait | GaitSet,
    *,
    settings: StudySettings = StudySettings(),
    on_case: Callable[[StudyCase, int, int], None] | None = None,
    executor: ExecutorSpec | None = None,
    store: TaskStore | None = None,
    resume: bool = False,
) -> StudyResult:
    """Run every optimisation (in parallel) and the supply combinations.

    A one-joint gait runs that joint's cases only and no supply combination
    (:data:`SUPPLY_NEEDS_BOTH_JOINTS`).

    Args:
        gait: the reference stride, or a weighted gait set (each design optimised on the set: weighted-mean
            objective, constraints on the worst gait; the supply combinations and figures use its first gait).
        settings: study settings.
        on_case: called as ``on_case(case, done, total)`` when an optimisation finishes (progress).
        executor: where the optimisations run (default: a local pool of ``settings.workers`` processes).
        store: where each finished optimisation is kept (e.g. ``TaskStore(out / "tasks")``).
        resume: reuse the optimisations ``store`` holds for these inputs and run only the others.
    """
    from mjleg.electrical.energy import run_electrical  # noqa: F401 - fail early if the electrical plugins are missing

    joints = tuple(gait.joints)
    cases_run = cases_for(joints)
    if not cases_run:
        raise OptimiseError(f"{gait.source}: the gait has neither knee nor ankle (joints: {list(joints)})")
    t0 = time.perf_counter()
    spec = executor if executor is not None else ExecutorSpec(workers=settings.workers)
    seam = {"executor": spec, "store": store, "resume": resume}
    if store is not None and not resume:
        store.clear()
    runs = run_optimisations(cases_run, gait, settings, on_case=on_case, **seam)
    summaries = runs.summaries
    cases = tuple(cs.best for cs in summaries[settings.limits])
    names = tuple(f"{n} ({w:.2f})" for n, w in zip(gait.names, gait.weights, strict=True)) \
        if isinstance(gait, GaitSet) else ()
    gait = gait.gaits[0] if isinstance(gait, GaitSet) else gait
    by_key = {(c.joint, c.config, c.motor): c for c in cases}
    supply = []
    motor = FIGURE_MOTOR if FIGURE_MOTOR in settings.motors else settings.motors[0]
    both = {"knee", "ankle"} <= set(joints)
    for name, (ankle_cfg, knee_cfg) in COMBINATIONS.items() if both else ():
        supply.append(
            _supply_case(
                name,
                by_key[("ankle", ankle_cfg, motor)].result,
                by_key[("knee", knee_cfg, motor)].result,
                gait,
                settings,
            )
        )
    if supply:
        ref = supply[0].trace  # 1 ms rollout: the gait's net joint work does not depend on the design
        net = {
            j: float(np.sum(ref.joint(j).gait_torque * ref.joint(j).velocity) * ref.period / ref.time.size)
            for j in ("ankle", "knee")
        }
    else:  # one joint: no supply rollout; the gait's own ∫ tau dtheta (the same quantity, sampled at 4000)
        net = {j: gait.net_work(j) for j in ("ankle", "knee") if j in joints}
    return StudyResult(
        settings=settings,
        cases=cases,
        supply=tuple(supply),
        wall_time_s=time.perf_counter() - t0,
        gait_source=f"{gait.source} ({gait.kinematics} kinematics, torques from {gait.torques})",
        net_work=net,
        summaries=summaries,
        tasks_run=runs.tasks_run,
        executor=spec.describe(),
        resumed_cases=runs.resumed,
        joints=tuple(j for j in ("knee", "ankle") if j in joints),
        supply_note="" if both else SUPPLY_NEEDS_BOTH_JOINTS,
        gait_names=names,
    )
