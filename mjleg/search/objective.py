"""The optimisation problem: per-particle metrics from a stride, constraints, and the penalised cost.

Objective (minimised, dimensionless)::

    J = energy_weight · E_elec + power_weight · P_peak

with E_elec the electrical energy per stride of the optimised joint [J] (> 0 consumed; < 0 harvested) and
P_peak the filtered peak absolute electrical power [W]; the weights are in 1/J and 1/W. A particle violating
any constraint costs ``PENALTY_OFFSET + penalty · Σ r_c`` with ``r_c = value/limit − 1`` the relative excess,
so every feasible particle beats every infeasible one (see :mod:`mjleg.search.optimise` for the constraint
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
    trace_metrics,
)
from mjleg.electrical.options import ElectricalOptions
from mjleg.errors import OptimiseError
from mjleg.motors import Motor, get_motor
from mjleg.params import LegDesign, check_count
from mjleg.search.space import DesignSpace, default_space
from mjleg.sim.trace import StrideTrace

#: MuJoCo timestep of the optimisation rollouts [s] (see docs/optimise.md for the 1 ms vs 2 ms check).
DEFAULT_TIMESTEP = 1e-3
#: Cost offset of an infeasible particle (larger than any feasible objective value).
PENALTY_OFFSET = 1e6
#: Every constraint any limit set knows, in report order (:data:`mjleg.electrical.feasibility.LIMIT_SETS`).
CONSTRAINTS: tuple[str, ...] = ALL_CONSTRAINTS
#: Thermal model resolution inside the objective: i² is averaged over blocks of about this length [s].
THERMAL_BLOCK_S = 0.05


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

    def metric(self) -> Any:
        """The per-particle metric function with this problem's electrical options and motors (picklable)."""
        import functools

        return functools.partial(joint_metrics, options=self.electrical, motors=self.space.catalogue)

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


# ------------------------------------------------------------------------------------------------- metrics
#: Per-particle metrics produced by :func:`joint_metrics` (all floats, SI units).
METRICS: tuple[str, ...] = (
    "electrical_energy",
    "regenerated_energy",
    "mechanical_energy",
    "joint_work",
    "peak_electrical_power",
    "peak_electrical_power_raw",
    "peak_voltage",
    "rms_lossy_motor_torque",
    "peak_lossy_motor_torque",
    "peak_motor_speed",
    "peak_winding_temperature",
    "rms_gearhead_torque",
    "peak_gearhead_torque",
    "lock_not_periodic",
    "torque_delivery_error",
    "reduction",
)


def _block_length(n: int, dt: float) -> int:
    target = max(1, int(round(THERMAL_BLOCK_S / dt)))
    for b in range(target, 0, -1):
        if n % b == 0:
            return b
    return 1


#: Skip the periodic thermal solution when the mean-current steady state already exceeds this multiple of the
#: motor's maximum winding temperature (the design is far infeasible; its value is then that estimate).
THERMAL_SHORTCUT_FACTOR = 1.5


#: Window of the periodic running mean applied to the electrical power before taking its peak [s].
PEAK_POWER_WINDOW_S = 0.01


def peak_filtered(values: np.ndarray, dt: float, window_s: float = PEAK_POWER_WINDOW_S) -> float:
    """Peak |value| after a centred periodic running mean over ``window_s`` (at least one sample ``dt``)."""
    from mjleg.sim.signals import peak_abs, periodic_running_mean

    return peak_abs(periodic_running_mean(values, max(1, int(round(window_s / dt)))))


def _mean_winding_temperature(net: Any, mean_current_sq: float) -> float:
    """Winding temperature of the network's steady state under the stride-mean i² [°C] (inf: runaway)."""
    a = net.a0 + mean_current_sq * net.a1
    if np.max(np.linalg.eigvals(a).real) >= 0.0:
        return math.inf
    return float(np.linalg.solve(a, -(net.b0 + mean_current_sq * net.b1))[0])


def joint_metrics(
    trace: StrideTrace,
    design: LegDesign,
    joint: str,
    *,
    options: ElectricalOptions | None = None,
    motors: Mapping[str, Motor] | None = None,
) -> dict[str, float]:
    """Electrical figures of ``joint`` on one stride, from the electrical plugins' functions.

    ``options`` (default: the paper's) give the drivetrain, motor and thermal models; ``motors`` extends the
    built-in catalogue.

    Drivetrain losses (eq. 11), motor current, voltage and power (eqs. 12–17) and the periodic winding
    temperature (two-node thermal network). The thermal network is driven by i² averaged over blocks of
    about :data:`THERMAL_BLOCK_S` (the winding time constants are 2–22 s; the peak temperature moves by
    < 0.1 K against the full resolution, see docs/optimise.md), which makes it ~25× faster. A design whose
    mean-current steady state is already above :data:`THERMAL_SHORTCUT_FACTOR` × the maximum gets that
    estimate instead.

    The peak electrical power is taken on the power after a periodic running mean over
    :data:`PEAK_POWER_WINDOW_S` (10 ms): the raw peak is a spike at the lock transitions whose height grows as
    the timestep shrinks (18 % median change from 1 ms to 0.5 ms on random designs), the filtered one
    converges (see docs/optimise.md); the raw value is kept as ``peak_electrical_power_raw``.

    Returns:
        ``{metric: value}`` for every name in :data:`METRICS`; non-finite values mark a failed rollout.
    """
    from mjleg.electrical.drivetrain import drivetrain_joint
    from mjleg.electrical.motor import motor_electrical
    from mjleg.electrical.pipeline import PipelineContext, resolve_motors
    from mjleg.electrical.thermal import ThermalNetwork, periodic_steady_state
    from mjleg.sim.signals import peak_abs, rms, stride_integral

    jt = trace.joint(joint)
    n = trace.time.size
    dt = trace.period / n
    if not (np.all(np.isfinite(jt.motor_torque)) and np.all(np.isfinite(jt.motor_speed))):
        return {k: math.inf for k in METRICS} | {"reduction": float(jt.reduction)}
    from_trace = trace_metrics(trace, joint)  # the feasibility module's own rollout figures
    opts = options or ElectricalOptions()
    motors = resolve_motors(design, motors)
    ctx = PipelineContext(trace=trace, design=design, motors=motors)
    drive = drivetrain_joint(ctx, joint, opts.drivetrain)
    mot = motor_electrical(motors[joint], drive.motor_torque, jt.motor_speed, dt, opts.motor_model)
    topts = opts.thermal
    net = ThermalNetwork.from_motor(motors[joint], topts)
    b = _block_length(n, dt)
    q = np.square(mot.current).reshape(-1, b).mean(axis=1)
    t_peak = _mean_winding_temperature(net, float(np.mean(q)))
    if t_peak <= THERMAL_SHORTCUT_FACTOR * motors[joint].max_winding_temperature_C:
        start = np.full(net.size, topts.ambient_C)
        orbit = periodic_steady_state(net, q, dt * b, start=start, tolerance=None)
        t_peak = math.inf if orbit.spectral_radius >= 1.0 - 1e-12 else float(np.max(orbit.states[:, 0]))
    return {
        "electrical_energy": stride_integral(mot.electrical_power, dt),
        "regenerated_energy": -stride_integral(np.minimum(mot.electrical_power, 0.0), dt),
        "mechanical_energy": stride_integral(drive.mechanical_power, dt),
        "joint_work": stride_integral(jt.gait_torque * jt.velocity, dt),
        "peak_electrical_power": peak_filtered(mot.electrical_power, dt),
        "peak_electrical_power_raw": peak_abs(mot.electrical_power),
        "peak_voltage": mot.peak_voltage,
        "rms_lossy_motor_torque": rms(drive.motor_torque),
        "peak_lossy_motor_torque": peak_abs(drive.motor_torque),
        "peak_winding_temperature": t_peak,
        **from_trace,
    }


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
