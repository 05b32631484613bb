"""What the paper's study optimises (:data:`CASES` × :data:`MOTORS`) and with which settings
(:class:`StudySettings`: PSO budget, seeds, limit sets, relaxation steps, objective weights, motors)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

from mjleg.electrical.feasibility import DEFAULT_LIMITS, LIMIT_SETS, limit_set
from mjleg.electrical.options import ElectricalOptions
from mjleg.errors import OptimiseError
from mjleg.motors import MOTOR_DATA, Motor, paper_motors
from mjleg.optimise.objective import DEFAULT_TIMESTEP, make_problem
from mjleg.optimise.swarm import PSOSettings
from mjleg.params import MAX_WORKERS, check_count, motor_key

__all__ = ["MOTORS", "CASES", "cases_for", "StudySettings", "quick_settings"]

#: The paper's motors (Table I) by their catalogue keys (the paper's EC30-4p, EC22-4p and BP3274-4p).
MOTORS: tuple[str, ...] = ("EC30_4p", "EC22_4p", "FH3274_BP4")
#: (joint, config, paper's label) of every optimisation.
CASES: tuple[tuple[str, str, str], ...] = (
    ("ankle", "sea", "SEA"),
    ("ankle", "fss", "FSS+SEA"),
    ("ankle", "lps", "LPS+SEA"),
    ("knee", "sea", "SEA+FSS"),
    ("knee", "lps", "LPS+SEA"),
)


def cases_for(joints: Sequence[str]) -> tuple[tuple[str, str, str], ...]:
    """The cases of :data:`CASES` on the joints ``joints`` (the gait's), in the paper's order."""
    return tuple(case for case in CASES if case[0] in joints)


@dataclasses.dataclass(frozen=True, kw_only=True)
class StudySettings:
    """Settings of the whole study.

    Attributes:
        swarm_size, iterations: PSO settings of every optimisation (default 40 × 100, mjleg's choice: the
            paper states no budget).
        seed: first seed; seeds: optimisations per case, from seeds ``seed, seed + 1, …`` (the tables report
            the best, the spread and the winning seed).
        limits: limit set of the optimisations (``paper``, default, or ``strict``).
        compare_limits: further limit sets reported side by side (default ``("strict",)``); a case whose best
            design already satisfies such a set is not re-optimised under it
            (:func:`mjleg.study.tasks.compared_case`).
        timestep: MuJoCo timestep of the optimisation rollouts [s].
        workers: optimisations run at once (one process each).
        relax_steps: relaxations tried in turn while an optimisation has no feasible design.
        energy_weight [1/J], power_weight [1/W]: objective weights (mjleg's choice: the paper minimises "a
            weighted sum of the peak power and the electrical energy" without stating the weights).
        motors: motors to run (default all three of the paper).
        motor_data: where the paper's three motors' figures come from: ``table1`` (default, the paper's
            Table I; :func:`mjleg.motors.table1_catalogue`) or ``datasheet`` (the built-in catalogue).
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
    motor_data: str = "table1"
    user_motors: tuple[Motor, ...] = ()
    electrical: ElectricalOptions = dataclasses.field(default_factory=ElectricalOptions)

    @property
    def catalogue(self) -> dict[str, Motor] | None:
        """The paper's motors from :attr:`motor_data` (``None`` for the datasheets, the built-in catalogue)
        and the user motors by key (these win), or ``None``."""
        paper = paper_motors(self.motor_data) if self.motor_data != "datasheet" else {}
        return {**paper, **{m.key: m for m in self.user_motors}} or None

    def __post_init__(self) -> None:
        PSOSettings(swarm_size=self.swarm_size, iterations=self.iterations, seed=self.seed)  # validates
        if self.motor_data not in MOTOR_DATA:
            raise OptimiseError(f"motor_data {self.motor_data!r}: must be one of {list(MOTOR_DATA)}")
        check_count("seeds", self.seeds, low=1, high=1000, error=OptimiseError)
        for name in (self.limits, *self.compare_limits):
            limit_set(name)  # refuses unknown sets by name
        check_count("workers", self.workers, low=1, high=MAX_WORKERS, error=OptimiseError)
        if not self.relax_steps:
            raise OptimiseError("relax_steps must hold at least one step (use ({},) for no relaxation)")
        object.__setattr__(self, "motors", tuple(motor_key(m) for m in self.motors))  # one spelling out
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
