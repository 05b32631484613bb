"""The paper's study (section V): every optimisation, the supply with and without transfer, and a report.

:func:`run_study` runs the optimisations of Tables II and III on one gait (ankle: SEA, FSS+SEA, LPS+SEA; knee:
SEA+FSS, i.e. our knee ``sea`` with the K_p2 stop, and LPS+SEA; each with EC30-4p, EC22-4p and BP3274-4p;
:mod:`mjleg.study.settings`) as independent tasks (:mod:`mjleg.study.tasks`: one optimisation
per task and core, on a local process pool by default or a Dask cluster), each finished one kept in a task
store so an interrupted study resumes. An optimisation with no feasible design is rerun with the RMS-torque
limit relaxed step by step (the paper's +20 % and +40 %, :attr:`StudySettings.relax_steps`); the report says
which relaxation each design needed, and flags designs that stay infeasible (the least-violating design is
then reported).

Then the supply model (:mod:`mjleg.electrical.supply`, through :func:`mjleg.electrical.energy.run_electrical`)
runs on the combinations of best designs with the EC30-4p at both joints (the paper's Fig. 10–11): SEA (ankle
SEA + knee SEA+FSS), FSS (ankle FSS+SEA + knee SEA+FSS) and LPS (ankle LPS+SEA + knee LPS+SEA), with and
without energy transfer.

A one-joint gait (:attr:`mjleg.sim.gait.Gait.joints` ``("ankle",)`` or ``("knee",)``) runs only that joint's
optimisations (:func:`cases_for`); the supply combinations, the energy-transfer comparison and Fig. 10–11 need
both joints and are not computed (:attr:`StudyResult.supply` is empty, :attr:`StudyResult.supply_note` says
why), and the absent joint appears in no output.

:func:`mjleg.study.report.write_report` writes the report folder (tables, figures, ``report.md`` and
``study.json``). The names of the two modules above are importable from here too (the study's front door).
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from mjleg.errors import OptimiseError
from mjleg.optimise.gaits import GaitSet
from mjleg.optimise.objective import DEFAULT_TIMESTEP
from mjleg.optimise.optimiser import OptimisationResult
from mjleg.params import LegDesign, motor_key
from mjleg.runs.executors import ExecutorSpec, Task, dask_client, run_tasks
from mjleg.runs.task_store import TaskStore
from mjleg.sim.fallback import FallbackResult, passive_fallback
from mjleg.sim.gait import Gait
from mjleg.sim.trace import StrideTrace
from mjleg.study.settings import CASES, MOTORS, StudySettings, cases_for, quick_settings
from mjleg.study.tasks import (
    CaseSummary,
    StudyCase,
    StudyRuns,
    StudyTask,
    compared_case,
    run_optimisation_batches,
    run_optimisations,
    run_task,
    study_inputs,
    study_tasks,
    task_key,
)

__all__ = [
    "StudySettings",
    "supply_case",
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
    "SupplyCase",
    "PAPER",
    "SUPPLY_NEEDS_BOTH_JOINTS",
    "cases_for",
    "CASES",
    "MOTORS",
    "run_study",
    "run_studies",
    "quick_settings",
]

log = logging.getLogger(__name__)

#: Why a one-joint study has no supply section (:attr:`StudyResult.supply_note`).
SUPPLY_NEEDS_BOTH_JOINTS = (
    "the supply combinations (SEA, FSS, LPS), the energy transfer between the knee and the ankle and "
    "Fig. 10-11 need both joints and are not computed for a one-joint gait"
)


#: Supply combinations: name → (ankle config, knee config).
COMBINATIONS: dict[str, tuple[str, str]] = {
    "SEA": ("sea", "sea"),
    "FSS": ("fss", "sea"),
    "LPS": ("lps", "lps"),
}
#: Motor of the supply combinations and the torque/power figures (the paper's Fig. 8–11 use the EC30 4-pole).
FIGURE_MOTOR = "EC30_4p"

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
    #: with a gait set: each gait's name and weight, ``"name (weight)"``; empty for one gait
    gait_names: tuple[str, ...] = ()
    #: the sensitivity table (:func:`mjleg.study.sensitivity.run_sensitivity`), if it was run
    sensitivity: Any = None

    @property
    def both_joints(self) -> bool:
        """Whether the study covers the knee and the ankle (the supply and the transfer need both)."""
        return {"knee", "ankle"} <= set(self.joints)

    def summary(self, joint: str, config: str, motor: str, limits: str | None = None) -> CaseSummary:
        name = self.settings.limits if limits is None else limits
        for c in self.summaries.get(name, ()):
            if (c.joint, c.config, c.motor) == (joint, config, motor_key(motor)):
                return c
        raise KeyError(f"{joint}/{config}/{motor} under {name!r} was not run")

    def case(self, joint: str, config: str, motor: str) -> StudyCase:
        for c in self.cases:
            if (c.joint, c.config, c.motor) == (joint, config, motor_key(motor)):
                return c
        raise KeyError(f"{joint}/{config}/{motor} was not run")

    def supply_case(self, name: str) -> SupplyCase:
        for s in self.supply:
            if s.name == name:
                return s
        raise KeyError(name)


def supply_case(
    name: str, ankle: OptimisationResult, knee: OptimisationResult, gait: Gait, settings: StudySettings,
    *, fallback: bool = True, lock: Any = None,  # noqa: ANN401 - mjleg.sim.lock.LockSettings
) -> SupplyCase:
    """Supply combination ``name`` of the ankle design of ``ankle`` and the knee design of ``knee``: a 1 ms
    rollout of both (two strides; ``lock``: the lock's :class:`~mjleg.sim.lock.LockSettings`, default
    mjleg's), the supply with and without transfer, and (``fallback``) the drivers-off stride."""
    from mjleg.electrical.energy import run_electrical, summary_dict
    from mjleg.sim.rollout import RolloutSettings, simulate_design

    design = LegDesign(knee=knee.design.knee, ankle=ankle.design.ankle)
    rollout = RolloutSettings(max_strides=2) if lock is None else RolloutSettings(max_strides=2, lock=lock)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        trace = simulate_design(
            design, gait, timestep=DEFAULT_TIMESTEP, settings=rollout, catalogue=settings.catalogue,
        )
        result = run_electrical(trace, design, options=settings.electrical, motors=settings.catalogue)
        passive = (passive_fallback(design, gait, timestep=DEFAULT_TIMESTEP, catalogue=settings.catalogue)
                   if fallback else None)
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
        fallback=passive,
    )


def run_study(
    gait: Gait | GaitSet,
    *,
    settings: StudySettings = StudySettings(),
    on_case: Callable[[StudyCase, int, int], None] | None = None,
    executor: ExecutorSpec | None = None,
    store: TaskStore | None = None,
    resume: bool = False,
    fallback: bool = True,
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
        store: where each finished optimisation is kept (e.g. ``TaskStore(out / "tasks")``); checked first by
            :meth:`~mjleg.runs.task_store.TaskStore.begin` (raises ``StoreError``: results of other code on
            resume, or finished results without resume unless the store was made with ``fresh=True``).
        resume: reuse the optimisations ``store`` holds for these inputs and run only the others.
        fallback: simulate each supply combination with the drivers off too (:attr:`SupplyCase.fallback`).
    """
    (result,) = run_studies([(gait, settings)], on_case=on_case, executor=executor, store=store,
                            resume=resume, fallback=fallback)
    return result


def run_studies(
    studies: Sequence[tuple[Gait | GaitSet, StudySettings]],
    *,
    on_case: Callable[[StudyCase, int, int], None] | None = None,
    on_study_case: Callable[[int, StudyCase, int, int], None] | None = None,
    executor: ExecutorSpec | None = None,
    store: TaskStore | None = None,
    resume: bool = False,
    fallback: bool | Sequence[bool] = True,
) -> list[StudyResult]:
    """:func:`run_study` of several ``(gait, settings)``: their optimisations run as one batch of tasks (no
    worker waits for one study's last optimisation while another's wait), then every study's supply
    combinations as one more batch (``fallback``: with the drivers-off stride, for all studies or per study).
    Studies with the same inputs run once and share their result (e.g. a ``--quick`` study and its
    sensitivity's baseline). The executor defaults to a local pool of the first settings' ``workers``; each
    result's ``wall_time_s`` runs from the batch's start to the end of the supply batch.

    ``on_case(case, done, total)`` or ``on_study_case(study, case, done, total)`` is called as each
    optimisation finishes (``study``: the index in ``studies`` of the first study it belongs to).

    Raises:
        OptimiseError: a gait with neither joint.
    """
    from mjleg.electrical.energy import run_electrical  # noqa: F401 - fail early if the electrical plugins are missing

    fallbacks = [fallback] * len(studies) if isinstance(fallback, bool) else list(fallback)
    inputs = [study_inputs(gait, settings) for gait, settings in studies]
    unique = list(dict.fromkeys(inputs))  # each distinct study once, in the order of its first appearance
    first = [inputs.index(key) for key in unique]
    plans = []
    for i in first:
        gait, settings = studies[i]
        one = gait.gaits[0] if isinstance(gait, GaitSet) else gait  # a set's gaits share their joints
        cases_run = cases_for(tuple(one.joints))
        if not cases_run:
            raise OptimiseError(f"{one.source}: the gait has neither knee nor ankle (joints: "
                                f"{list(one.joints)})")
        plans.append((cases_run, gait, settings))
    t0 = time.perf_counter()
    spec = executor if executor is not None else ExecutorSpec(workers=studies[0][1].workers)
    if store is not None:
        store.begin(resume=resume)

    def plan_case(plan: int, case: StudyCase, done: int, total: int) -> None:
        if on_case is not None:
            on_case(case, done, total)
        if on_study_case is not None:
            on_study_case(first[plan], case, done, total)

    # One Dask client for the optimisations and the supply (a LocalCluster is started once).
    with dask_client(spec) if spec.kind == "dask" else contextlib.nullcontext() as client:
        batch = run_optimisation_batches(plans, on_plan_case=plan_case, executor=spec, store=store,
                                         resume=resume, client=client)
        # Every distinct study's supply combinations as one more batch of tasks (each a whole-leg rollout,
        # both supplies and the fallback: ~0.5 s, 33 of them in a study with its sensitivity).
        with_fallback = dict.fromkeys(unique, False)  # a study run once for several: any of theirs asks
        for key, wanted in zip(inputs, fallbacks, strict=True):
            with_fallback[key] |= wanted
        tasks = [task for u, (i, runs) in enumerate(zip(first, batch, strict=True))
                 for task in _supply_tasks(u, *studies[i], runs, fallback=with_fallback[unique[u]])]
        supplies = run_tasks(tasks, executor=spec, client=client).results if tasks else {}
    results = [_finish_study(*studies[i], runs, executor=spec, started=t0,
                             supply=tuple(v for k, v in supplies.items() if k.startswith(f"supply.{u}.")))
               for u, (i, runs) in enumerate(zip(first, batch, strict=True))]
    return [results[unique.index(key)] for key in inputs]


def _supply_tasks(index: int, gait: Gait | GaitSet, settings: StudySettings, runs: StudyRuns, *,
                  fallback: bool) -> list[Task]:
    """The supply combinations (:data:`COMBINATIONS`, EC30-4p where the study has it) of study ``index``
    as tasks (none for a one-joint gait); a gait set's first gait."""
    gait = gait.gaits[0] if isinstance(gait, GaitSet) else gait
    if not {"knee", "ankle"} <= set(gait.joints):
        return []
    by_key = {(c.joint, c.config, c.motor): c for c in (cs.best for cs in runs.summaries[settings.limits])}
    motor = FIGURE_MOTOR if FIGURE_MOTOR in settings.motors else settings.motors[0]
    return [Task(key=f"supply.{index}.{name}", fn=_supply_task,
                 args=(name, by_key[("ankle", ankle_cfg, motor)].result,
                       by_key[("knee", knee_cfg, motor)].result, gait, settings, fallback))
            for name, (ankle_cfg, knee_cfg) in COMBINATIONS.items()]


def _supply_task(name: str, ankle: OptimisationResult, knee: OptimisationResult, gait: Gait,
                 settings: StudySettings, fallback: bool) -> SupplyCase:
    """:func:`supply_case` with positional arguments (a task's)."""
    return supply_case(name, ankle, knee, gait, settings, fallback=fallback)


def _finish_study(gait: Gait | GaitSet, settings: StudySettings, runs: StudyRuns, *, executor: ExecutorSpec,
                  started: float, supply: tuple[SupplyCase, ...]) -> StudyResult:
    """The study's result from its optimisations and supply combinations: the cases and the net work."""
    cases = tuple(cs.best for cs in runs.summaries[settings.limits])
    names = tuple(f"{n} ({w:.2f})" for n, w in zip(gait.names, gait.weights, strict=True)) \
        if isinstance(gait, GaitSet) else ()
    gait = gait.gaits[0] if isinstance(gait, GaitSet) else gait
    joints = tuple(gait.joints)
    both = {"knee", "ankle"} <= set(joints)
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
        wall_time_s=time.perf_counter() - started,
        gait_source=f"{gait.source} ({gait.kinematics} kinematics, torques from {gait.torques})",
        net_work=net,
        summaries=runs.summaries,
        tasks_run=runs.tasks_run,
        executor=executor.describe(),
        resumed_cases=runs.resumed,
        joints=tuple(j for j in ("knee", "ankle") if j in joints),
        supply_note="" if both else SUPPLY_NEEDS_BOTH_JOINTS,
        gait_names=names,
    )
