"""The paper's study (section V): every optimisation, the supply with and without transfer, and a report.

:func:`run_study` runs the optimisations of Tables II and III on one gait (ankle: SEA, FSS+SEA, LPS+SEA; knee:
SEA+FSS, i.e. our knee ``sea`` with the K_p2 stop, and LPS+SEA; each with EC30-4p, EC22-4p and BP3274-4p),
independent optimisations in parallel worker processes (one optimisation per process, one core each). An
optimisation with no feasible design is rerun with the RMS-torque limit relaxed step by step (the paper's
+20 %
and +40 %, :attr:`StudySettings.relax_steps`); the report says which relaxation each design needed, and flags
designs that stay infeasible (the least-violating design is then reported).

Then the supply model (:mod:`mjleg.electrical.supply`, through
:func:`mjleg.electrical.energy.run_electrical`) runs on the
combinations of best designs with the EC30-4p at both joints (the paper's Fig. 10–11): SEA (ankle SEA + knee
SEA+FSS), FSS (ankle FSS+SEA + knee SEA+FSS) and LPS (ankle LPS+SEA + knee LPS+SEA), with and without energy
transfer.

:func:`write_report` writes a directory with ``table2_ankle.{md,csv}``, ``table3_knee.{md,csv}``,
``supply.{md,csv}``, ``comparison.{md,csv}`` (ratios against the paper's headline figures),
``fig8_ankle.png``,
``fig9_knee.png``, ``fig10_battery_current.png``, ``fig11_total_energy.png``, ``report.md`` (all of it, with
the notes on why absolute values differ) and ``study.json`` (every optimisation result).
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import time
import warnings
from collections.abc import Callable, Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

import numpy as np

from mjleg.electrical.options import ElectricalOptions
from mjleg.errors import OptimiseError
from mjleg.motors import Motor
from mjleg.params import LegDesign
from mjleg.search.evaluator import RolloutEvaluator, mp_context, prepare_worker_process
from mjleg.search.objective import DEFAULT_TIMESTEP, make_problem
from mjleg.search.optimise import OptimisationResult, optimise
from mjleg.search.swarm import PSOSettings
from mjleg.sim.gait import Gait
from mjleg.sim.trace import StrideTrace

__all__ = [
    "StudySettings",
    "StudyCase",
    "StudyResult",
    "PAPER",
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
        swarm_size, iterations, seed: PSO settings of every optimisation.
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
    iterations: int = 50
    seed: int = 0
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
        if not isinstance(self.workers, int) or self.workers < 1:
            raise OptimiseError(f"workers must be an int ≥ 1, got {self.workers!r}")
        if not self.relax_steps:
            raise OptimiseError("relax_steps must hold at least one step (use ({},) for no relaxation)")
        for m in self.motors:
            make_problem("ankle", "sea", m, motors=self.catalogue)  # refuses unknown motors by name
        for step in self.relax_steps:
            make_problem(
                "ankle",
                "sea",
                relax=step,
                energy_weight=self.energy_weight,
                power_weight=self.power_weight,
                timestep=self.timestep,
            )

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
    """

    joint: str
    config: str
    label: str
    motor: str
    result: OptimisationResult
    attempts: tuple[tuple[dict[str, float], bool], ...]

    @property
    def key(self) -> str:
        return f"{self.joint}/{self.config}/{self.motor}"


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
    """

    name: str
    design: LegDesign
    summary: dict[str, Any]
    trace: StrideTrace
    battery_current: dict[str, np.ndarray]
    electrical_power: dict[str, np.ndarray]
    mechanical_power: dict[str, np.ndarray]


@dataclasses.dataclass(frozen=True, kw_only=True)
class StudyResult:
    """Everything :func:`write_report` needs."""

    settings: StudySettings
    cases: tuple[StudyCase, ...]
    supply: tuple[SupplyCase, ...]
    wall_time_s: float
    gait_source: str
    net_work: dict[str, float]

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
def _run_case(
    joint: str, config: str, label: str, motor: str, gait: Gait, settings: StudySettings
) -> StudyCase:
    """One optimisation with the relaxation steps (runs in a worker process)."""
    warnings.simplefilter("ignore", RuntimeWarning)
    attempts = []
    result = None
    pso = PSOSettings(swarm_size=settings.swarm_size, iterations=settings.iterations, seed=settings.seed)
    problems = [
        make_problem(
            joint,
            config,
            motor,
            relax=step,
            energy_weight=settings.energy_weight,
            power_weight=settings.power_weight,
            timestep=settings.timestep,
            motors=settings.catalogue,
            electrical=settings.electrical,
        )
        for step in settings.relax_steps
    ]
    with RolloutEvaluator(problems[0], gait, swarm_size=pso.swarm_size, workers=1) as evaluator:
        for step, problem in zip(settings.relax_steps, problems, strict=True):
            result = optimise(problem, gait, settings=pso, keep_trace=True, evaluator=evaluator)
            attempts.append((dict(step), result.feasible))
            if result.feasible:
                break
    assert result is not None
    return StudyCase(
        joint=joint, config=config, label=label, motor=motor, result=result, attempts=tuple(attempts)
    )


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
    )


def run_study(
    gait: Gait,
    *,
    settings: StudySettings = StudySettings(),
    on_case: Callable[[StudyCase, int, int], None] | None = None,
) -> StudyResult:
    """Run every optimisation (in parallel) and the supply combinations.

    Args:
        gait: the reference stride.
        settings: study settings.
        on_case: called as ``on_case(case, done, total)`` when an optimisation finishes (progress).
    """
    from mjleg.electrical.energy import run_electrical  # noqa: F401 - fail early if the electrical plugins are missing

    if tuple(gait.joints) != ("knee", "ankle"):
        raise OptimiseError(
            f"{gait.source}: the study needs a gait with both joints (its supply comparison is about energy "
            f"transfer between the knee and the ankle); this gait has {list(gait.joints)} only. Use mjleg "
            "optimize (and replay) for a one-joint gait")
    t0 = time.perf_counter()
    jobs = [(j, c, label, m) for j, c, label in CASES for m in settings.motors]
    done: dict[tuple[str, str, str], StudyCase] = {}
    if settings.workers == 1:
        for job in jobs:
            case = _run_case(*job, gait, settings)
            done[job[:2] + (job[3],)] = case
            if on_case is not None:
                on_case(case, len(done), len(jobs))
    else:
        with ProcessPoolExecutor(
            max_workers=min(settings.workers, len(jobs)), mp_context=mp_context(),
            initializer=functools.partial(prepare_worker_process, ignore_interrupt=False),
        ) as pool:
            futures = {pool.submit(_run_case, *job, gait, settings): job for job in jobs}
            for fut in as_completed(futures):
                job = futures[fut]
                case = fut.result()
                done[job[:2] + (job[3],)] = case
                if on_case is not None:
                    on_case(case, len(done), len(jobs))
    cases = tuple(done[(j, c, m)] for j, c, _, m in jobs)
    by_key = {(c.joint, c.config, c.motor): c for c in cases}
    supply = []
    motor = FIGURE_MOTOR if FIGURE_MOTOR in settings.motors else settings.motors[0]
    for name, (ankle_cfg, knee_cfg) in COMBINATIONS.items():
        supply.append(
            _supply_case(
                name,
                by_key[("ankle", ankle_cfg, motor)].result,
                by_key[("knee", knee_cfg, motor)].result,
                gait,
                settings,
            )
        )
    ref = supply[0].trace  # 1 ms rollout: the gait's net joint work does not depend on the design
    net = {
        j: float(np.sum(ref.joint(j).gait_torque * ref.joint(j).velocity) * ref.period / ref.time.size)
        for j in ("ankle", "knee")
    }
    return StudyResult(
        settings=settings,
        cases=cases,
        supply=tuple(supply),
        wall_time_s=time.perf_counter() - t0,
        gait_source=str(gait.source),
        net_work=net,
    )
