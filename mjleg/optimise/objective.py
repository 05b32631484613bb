"""The optimisation problem: design space, weights and constraints, and the penalised cost of the
per-particle metrics (:mod:`mjleg.optimise.particle_metrics`, re-exported here).

Objective (minimised, dimensionless)::

    J = energy_weight · E_elec + power_weight · P_peak

with E_elec the electrical energy per stride of the optimised joint [J] (> 0 consumed; < 0 harvested) and
P_peak the filtered peak absolute electrical power [W]; the weights are in 1/J and 1/W. A particle violating
any constraint costs ``PENALTY_OFFSET + penalty · Σ r_c`` with ``r_c = value/limit − 1`` the relative excess,
so every feasible particle beats every infeasible one (see :mod:`mjleg.optimise.optimiser` for the constraint
list).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from mjleg.electrical.feasibility import (
    ALL_CONSTRAINTS,
    DEFAULT_LIMITS,
    MAX_EXCESS,
    ConstraintCheck,
    LimitSet,
    Verdict,
    limit_set,
)
from mjleg.electrical.options import ElectricalOptions
from mjleg.errors import OptimiseError
from mjleg.motors import Motor, get_motor
from mjleg.optimise.particle_metrics import (  # noqa: F401  (the objective's metrics, re-exported)
    METRICS,
    PEAK_POWER_WINDOW_S,
    THERMAL_BLOCK_S,
    THERMAL_SHORTCUT_FACTOR,
    JointMetrics,
    joint_metrics,
    peak_filtered,
)
from mjleg.optimise.space import DesignSpace, default_space
from mjleg.params import check_count

#: MuJoCo timestep of the optimisation rollouts [s] (see docs/optimise.md for the 1 ms vs 2 ms check).
DEFAULT_TIMESTEP = 1e-3
#: Cost offset of an infeasible particle (larger than any feasible objective value).
PENALTY_OFFSET = 1e6
#: Every constraint any limit set knows, in report order (:data:`mjleg.electrical.feasibility.LIMIT_SETS`).
CONSTRAINTS: tuple[str, ...] = ALL_CONSTRAINTS


# ------------------------------------------------------------------------------------------------- problem
@dataclasses.dataclass(frozen=True, kw_only=True)
class Problem:
    """One optimisation: design space, objective weights and constraint settings.

    Attributes:
        space: parameters and bounds.
        energy_weight: weight of the electrical energy per stride [1/J], ≥ 0.
        power_weight: weight of the peak electrical power [1/W], ≥ 0 (not both zero).
        supply_voltage: bus voltage the motor voltage must stay within [V] (24 V battery).
        relax: ``{constraint name: factor ≥ 1}`` multiplying that constraint's limit.
        limits: name of the limit set (:data:`mjleg.electrical.feasibility.LIMIT_SETS`): ``paper``
            (default) or ``strict``.
        penalty: weight of the summed relative violation of an infeasible particle [-].
        timestep: MuJoCo timestep of the rollouts [s].
        max_strides: measured strides of each rollout (:class:`~mjleg.sim.rollout.RolloutSettings`); 1
        (default):
            a warm-up (from the swing peak, ≈ 0.3 stride; an ankle bank ≈ 0.1 stride) + 1 measuring + 1
            measured stride, which the rollout
            makes periodic to 1e-10 N·m (metrics equal to those with 2 measured strides to 1e-9 relative).
        electrical: options of the drivetrain, motor and thermal models the metrics use (supply: unused).
    """

    space: DesignSpace
    energy_weight: float = 1.0
    power_weight: float = 0.01
    supply_voltage: float = 24.0
    relax: Mapping[str, float] = dataclasses.field(default_factory=dict)
    penalty: float = 100.0
    timestep: float = DEFAULT_TIMESTEP
    max_strides: int = 1
    limits: str = DEFAULT_LIMITS
    electrical: ElectricalOptions = dataclasses.field(default_factory=ElectricalOptions)

    @property
    def joint(self) -> str:
        return self.space.joint.value

    @property
    def motor(self) -> Motor:
        return get_motor(self.space.motor, self.space.catalogue)

    def metric(self) -> JointMetrics:
        """The per-particle metric function with this problem's electrical options and motors (picklable;
        its :meth:`~mjleg.optimise.particle_metrics.JointMetrics.bank` computes a whole bank at once)."""
        return JointMetrics(options=self.electrical, motors=self.space.catalogue)

    @property
    def limit_set(self) -> LimitSet:
        """The active limit set with this problem's relaxations and supply voltage."""
        return limit_set(self.limits, relax=self.relax, supply_voltage=self.supply_voltage)

    def limit_values(self, reduction: float | np.ndarray) -> dict[str, np.ndarray]:
        """Relaxed limit of every constraint of the limit set; a gearhead limit is inf where N_red/150 ≤ 1."""
        return self.limit_set.limit_values(self.motor, reduction)

    def fingerprint(self) -> str:
        """Hash of everything that changes the optimisation's result (for resuming)."""
        payload = {
            "space": self.space.to_dict(),
            "energy_weight": self.energy_weight,
            "power_weight": self.power_weight,
            "supply_voltage": self.supply_voltage,
            "relax": dict(sorted(self.relax.items())),
            "penalty": self.penalty,
            "timestep": self.timestep,
            "max_strides": self.max_strides,
        }
        if self.limits != DEFAULT_LIMITS:  # keeps the fingerprints of runs made before limit sets existed
            payload["limits"] = self.limits
        if self.electrical != ElectricalOptions():
            payload["electrical"] = {k: dataclasses.asdict(v) for k, v in vars(self.electrical).items()}
        return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:16]


def check_weight(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise OptimiseError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v < 0.0:
        raise OptimiseError(f"{name} must be finite and ≥ 0, got {value!r}")
    return v


def make_problem(
    joint: str,
    config: str,
    motor: str = "EC30_4p",
    *,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    energy_weight: float = 1.0,
    power_weight: float = 0.01,
    supply_voltage: float = 24.0,
    relax: Mapping[str, float] | None = None,
    penalty: float = 100.0,
    timestep: float = DEFAULT_TIMESTEP,
    max_strides: int = 1,
    limits: str = DEFAULT_LIMITS,
    motors: Mapping[str, Motor] | None = None,
    electrical: ElectricalOptions | None = None,
) -> Problem:
    """Validated :class:`Problem` for one joint, configuration and motor.

    Raises:
        OptimiseError: unknown joint/config/motor, bad bounds, negative or all-zero weights, bad supply
            voltage or timestep.
        LimitsError: unknown limit set, a constraint in ``relax`` the set does not hold, or a factor < 1.
    """
    space = default_space(joint, config, motor, motors=motors)
    if bounds:
        space = space.with_bounds(bounds)
    ew, pw = check_weight("energy_weight", energy_weight), check_weight("power_weight", power_weight)
    if ew == 0.0 and pw == 0.0:
        raise OptimiseError("energy_weight and power_weight are both 0: the objective would be constant")
    sv = check_weight("supply_voltage", supply_voltage)
    if sv == 0.0:
        raise OptimiseError("supply_voltage must be > 0")
    rel = dict(limit_set(limits, relax=relax, supply_voltage=sv).relax)  # validates the set and relaxations
    pen = check_weight("penalty", penalty)
    if not 1e-4 <= float(timestep) <= 5e-3:
        raise OptimiseError(f"timestep = {timestep!r} s is out of range [0.0001, 0.005]")
    check_count("max_strides", max_strides, low=1, error=OptimiseError)
    return Problem(
        space=space,
        energy_weight=ew,
        power_weight=pw,
        supply_voltage=sv,
        relax=rel,
        penalty=pen,
        timestep=float(timestep),
        max_strides=max_strides,
        limits=limits,
        electrical=electrical or ElectricalOptions(),
    )


# ------------------------------------------------------------------------------------------------- cost
def constraint_violations(problem: Problem, metrics: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Relative excess of each constraint of the problem's limit set, ``{name: (n,)}`` clipped to [0, 1e3]
    (the feasibility module decides)."""
    return problem.limit_set.violations(problem.motor, metrics)


def evaluate_cost(
    problem: Problem, metrics: Mapping[str, np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cost, objective and summed relative violation of every particle.

    Returns:
        ``(cost, objective, violation)``, arrays ``(n,)``; ``cost = objective`` where feasible, else
        ``PENALTY_OFFSET + penalty · violation``.
    """
    e = np.asarray(metrics["electrical_energy"], dtype=float)
    p = np.asarray(metrics["peak_electrical_power"], dtype=float)
    objective = problem.energy_weight * e + problem.power_weight * p
    violation = sum(constraint_violations(problem, metrics).values())
    bad = ~np.isfinite(objective)
    violation = np.where(bad, np.maximum(violation, MAX_EXCESS), violation)
    cost = np.where(violation > 0.0, PENALTY_OFFSET + problem.penalty * violation, objective)
    return cost, np.where(bad, np.inf, objective), violation


#: One constraint at a design (the feasibility module's record: name, value, limit, margin, satisfied, ...).
ConstraintReport = ConstraintCheck


def constraint_reports(problem: Problem, metrics: Mapping[str, float]) -> list[ConstraintReport]:
    """Value, limit and margin of each constraint of the problem's limit set for one design's metrics."""
    return list(verdict(problem, metrics).checks)


def verdict(problem: Problem, metrics: Mapping[str, float]) -> Verdict:
    """Feasibility verdict of one design's metrics (:meth:`mjleg.electrical.feasibility.LimitSet.check`)."""
    return problem.limit_set.check(problem.motor, metrics, joint=problem.joint)
