"""Particle Swarm Optimisation of one joint's actuation unit on the MuJoCo rollout (paper sections IV.C, V.A).

Every particle's cost is a physics rollout: the whole swarm is written into one batched MuJoCo model (one leg
per particle, :func:`mjleg.sim.model.apply_design`, no recompilation) and simulated together by
:func:`mjleg.sim.rollout.simulate`; the swarm is split into contiguous chunks evaluated in worker processes (one
bank per worker, built once). The electrical figures of each particle come from the electrical plugins'
functions (drivetrain, motor, thermal; the supply ODE is not run inside the objective).

Objective (minimised, dimensionless)::

    J = energy_weight · E_elec + power_weight · P_peak

with E_elec the electrical energy per stride of the optimised joint [J] (> 0 consumed; < 0 harvested, so
minimising it minimises the ankle's consumption and maximises the knee's harvest) and P_peak the peak
absolute electrical power [W]; the weights are in 1/J and 1/W.

Constraints (value ≤ limit · relaxation factor): ``voltage`` peak motor voltage ≤ the supply (24 V bus);
``rms_torque`` RMS lossy motor torque ≤ the motor's nominal torque; ``motor_speed`` peak motor speed ≤ the
motor's maximum; ``gearhead_speed`` peak motor speed ≤ the gearhead's max. continuous input speed (data file,
maxon GP 32 HP: 8000 rpm), applied only when the design has a gearhead (N_red / 150 > 1);
``winding_temperature`` periodic peak winding temperature ≤ the motor's maximum. They enter the cost as a
feasibility-first penalty: a particle violating any constraint costs ``PENALTY_OFFSET + penalty · Σ r_c``
with ``r_c = value/limit − 1`` the relative excess, so every feasible particle beats every infeasible one and
infeasible particles are ranked by their total relative violation.

The PSO loop is driven step by step with ``pyswarms.backend`` (star topology, i.e. global best), in
coordinates normalised to the bounds. pyswarms draws from NumPy's *global* random state; this module swaps a
private state in around every pyswarms call (and restores the caller's), stores it in the checkpoint, and so
gives bit-identical results for the same seed, for any worker count, and after a resume.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import json
import logging
import math
import os
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from mjleg.errors import DesignError, MjlegError, MotorError, OptimiseError
from mjleg.sim.gait import Gait
from mjleg.motors import Motor, get_motor
from mjleg.params import (
    ALLOWED_CONFIGS,
    BALL_SCREW_REDUCTION,
    Config,
    JointDesign,
    JointName,
    LegDesign,
    default_design,
)
from mjleg.files import atomic_write_bytes, atomic_write_text
from mjleg.sim.trace import StrideTrace

__all__ = [
    "Parameter",
    "DesignSpace",
    "default_space",
    "parse_bound",
    "Problem",
    "make_problem",
    "CONSTRAINTS",
    "PENALTY_OFFSET",
    "ConstraintReport",
    "joint_metrics",
    "evaluate_cost",
    "constraint_reports",
    "RolloutEvaluator",
    "PSOSettings",
    "IterationRecord",
    "PSORun",
    "run_pso",
    "checkpoint_history",
    "OptimisationResult",
    "optimise",
    "DEFAULT_TIMESTEP",
]

log = logging.getLogger(__name__)

#: MuJoCo timestep of the optimisation rollouts [s] (see docs/optimise.md for the 1 ms vs 2 ms check).
DEFAULT_TIMESTEP = 1e-3
#: Cost offset of an infeasible particle (larger than any feasible objective value).
PENALTY_OFFSET = 1e6
#: Constraint names, in report order.
CONSTRAINTS: tuple[str, ...] = (
    "voltage",
    "rms_torque",
    "motor_speed",
    "gearhead_speed",
    "winding_temperature",
)
#: Largest relative violation counted per constraint (keeps non-finite metrics ordered).
_MAX_VIOLATION = 1e3
#: Thermal model resolution inside the objective: i² is averaged over blocks of about this length [s].
THERMAL_BLOCK_S = 0.05


# --------------------------------------------------------------------------------------------------- space
@dataclasses.dataclass(frozen=True, kw_only=True)
class Parameter:
    """One bounded design parameter.

    Attributes:
        name: :class:`~mjleg.params.JointDesign` field (e.g. ``series_stiffness``).
        low, high: bounds in SI units (the unit below), ``low < high``.
        unit: unit of the bounds, for reports.
    """

    name: str
    low: float
    high: float
    unit: str

    def __post_init__(self) -> None:
        for side in ("low", "high"):
            v = getattr(self, side)
            if not isinstance(v, int | float) or not math.isfinite(v):
                raise OptimiseError(f"bound {self.name}.{side} must be a finite number, got {v!r}")
            object.__setattr__(self, side, float(v))
        if not self.low < self.high:
            raise OptimiseError(
                f"bounds of {self.name} are empty or inverted: low = {self.low:g} must be below "
                f"high = {self.high:g} [{self.unit}]"
            )


_UNITS = {
    "series_stiffness": "N·m/rad",
    "reduction": "-",
    "parallel_stiffness": "N·m/rad",
    "engagement_angle": "rad",
    "limit_stiffness": "N·m/rad",
}

#: Default bounds per (joint, config), SI units. Reduction: ball screw 150:1 times a gearhead of 1:1 to 10:1.
DEFAULT_BOUNDS: dict[tuple[str, str], dict[str, tuple[float, float]]] = {
    ("ankle", "sea"): {"series_stiffness": (100.0, 3000.0), "reduction": (150.0, 1500.0)},
    ("ankle", "fss"): {
        "series_stiffness": (100.0, 3000.0),
        "reduction": (150.0, 1500.0),
        "parallel_stiffness": (10.0, 2000.0),
        "engagement_angle": (math.radians(-10.0), math.radians(15.0)),
    },
    ("ankle", "lps"): {
        "series_stiffness": (100.0, 3000.0),
        "reduction": (150.0, 1500.0),
        "parallel_stiffness": (10.0, 1500.0),
        "engagement_angle": (math.radians(-20.0), math.radians(10.0)),
    },
    ("knee", "sea"): {
        "series_stiffness": (100.0, 3000.0),
        "reduction": (150.0, 1500.0),
        "limit_stiffness": (10.0, 2000.0),
    },
    ("knee", "lps"): {
        "series_stiffness": (100.0, 3000.0),
        "reduction": (150.0, 1500.0),
        "parallel_stiffness": (10.0, 1500.0),
        "engagement_angle": (0.0, math.radians(40.0)),
        "limit_stiffness": (10.0, 2000.0),
    },
}


@dataclasses.dataclass(frozen=True, kw_only=True)
class DesignSpace:
    """Named, bounded parameters of one (joint, config, motor) and the vector ↔ design mapping.

    Attributes:
        joint, config, motor: what is optimised (motor as a catalogue key or paper alias).
        parameters: the optimised parameters, in vector order.
        base: the unit the fixed fields (e.g. the knee's ``limit_angle``) are taken from.
    """

    joint: JointName
    config: Config
    motor: str
    parameters: tuple[Parameter, ...]
    base: JointDesign

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def dimensions(self) -> int:
        return len(self.parameters)

    @property
    def lower(self) -> np.ndarray:
        return np.array([p.low for p in self.parameters])

    @property
    def upper(self) -> np.ndarray:
        return np.array([p.high for p in self.parameters])

    def to_design(self, x: Sequence[float] | np.ndarray) -> JointDesign:
        """Joint unit for the parameter vector ``x`` (SI units)."""
        x = np.asarray(x, dtype=float)
        if x.shape != (self.dimensions,):
            raise OptimiseError(f"design vector must have shape ({self.dimensions},), got {x.shape}")
        return self.base.replace(**{n: float(v) for n, v in zip(self.names, x, strict=True)})

    def to_leg(self, x: Sequence[float] | np.ndarray, leg: LegDesign | None = None) -> LegDesign:
        """Leg design with the optimised joint set from ``x`` (other joint from ``leg``, default design)."""
        return (leg or default_design()).replace_joint(self.to_design(x))

    def vector(self, unit: JointDesign) -> np.ndarray:
        """Parameter vector of ``unit``."""
        return np.array([getattr(unit, n) for n in self.names], dtype=float)

    def named(self, x: Sequence[float] | np.ndarray) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.names, np.asarray(x, dtype=float), strict=True)}

    def with_bounds(self, overrides: Mapping[str, tuple[float, float]]) -> DesignSpace:
        """Copy with some bounds replaced; keys are parameter names, optionally ``<joint>.``-prefixed."""
        params = {p.name: p for p in self.parameters}
        for key, (low, high) in overrides.items():
            joint, dot, name = key.rpartition(".")
            if dot and joint != self.joint.value:
                raise OptimiseError(
                    f"bound {key!r} names joint {joint!r} but the {self.joint.value} is optimised"
                )
            if name not in params:
                raise OptimiseError(
                    f"bound {key!r}: {name!r} is not optimised for {self.joint.value} "
                    f"{self.config.value}; parameters: {list(params)}"
                )
            params[name] = Parameter(name=name, low=low, high=high, unit=params[name].unit)
        space = dataclasses.replace(self, parameters=tuple(params[p.name] for p in self.parameters))
        space.check()
        return space

    def check(self) -> None:
        """Refuse bounds outside the design's valid range (each corner of the box must be a valid design)."""
        for p in self.parameters:
            for side in ("low", "high"):
                try:
                    self.base.replace(**{p.name: getattr(p, side)})
                except DesignError as exc:
                    raise OptimiseError(
                        f"bound {self.joint.value}.{p.name} {side} = {getattr(p, side):g} "
                        f"[{p.unit}] is infeasible: {exc}"
                    ) from None

    def to_dict(self) -> dict[str, Any]:
        return {
            "joint": self.joint.value,
            "config": self.config.value,
            "motor": self.motor,
            "parameters": [dataclasses.asdict(p) for p in self.parameters],
            "base": self.base.to_dict(),
        }


def default_space(
    joint: str, config: str, motor: str = "EC30_4p", *, base: LegDesign | None = None
) -> DesignSpace:
    """The default design space of ``joint`` in ``config`` with ``motor`` (bounds :data:`DEFAULT_BOUNDS`).

    Raises:
        OptimiseError: unknown joint, configuration not allowed for the joint, or unknown motor.
    """
    try:
        j = JointName(joint)
    except ValueError:
        raise OptimiseError(f"joint must be one of {[v.value for v in JointName]}, got {joint!r}") from None
    try:
        c = Config(config)
    except ValueError:
        c = None
    if c not in ALLOWED_CONFIGS[j]:
        raise OptimiseError(
            f"config {config!r} is not available for the {j.value}; choose one of "
            f"{[v.value for v in ALLOWED_CONFIGS[j]]}"
        )
    try:
        get_motor(motor)
    except MotorError as exc:
        raise OptimiseError(f"motor: {exc}") from None
    bounds = DEFAULT_BOUNDS[(j.value, c.value)]
    params = tuple(Parameter(name=n, low=lo, high=hi, unit=_UNITS[n]) for n, (lo, hi) in bounds.items())
    src = (base or default_design()).joint(j)
    mid = {p.name: 0.5 * (p.low + p.high) for p in params}
    fixed = {"limit_stiffness": 0.0} if j is JointName.ANKLE else {}
    unit = JointDesign(
        joint=j,
        config=c,
        motor=motor,
        series_stiffness=mid["series_stiffness"],
        reduction=mid["reduction"],
        parallel_stiffness=mid.get("parallel_stiffness", 0.0),
        engagement_angle=mid.get("engagement_angle", src.engagement_angle),
        limit_stiffness=mid.get("limit_stiffness", fixed.get("limit_stiffness", src.limit_stiffness)),
        limit_angle=src.limit_angle,
    )
    space = DesignSpace(joint=j, config=c, motor=motor, parameters=params, base=unit)
    space.check()
    return space


def parse_bound(text: str) -> tuple[str, tuple[float, float]]:
    """Parse ``"ankle.series_stiffness=200:2000"`` into ``("ankle.series_stiffness", (200.0, 2000.0))``."""
    key, sep, rng = text.partition("=")
    low, colon, high = rng.partition(":")
    if not sep or not colon or not key.strip():
        raise OptimiseError(
            f"bound {text!r}: expected [JOINT.]NAME=LOW:HIGH, e.g. ankle.series_stiffness=200:2000"
        )
    try:
        return key.strip(), (float(low), float(high))
    except ValueError:
        raise OptimiseError(f"bound {text!r}: LOW and HIGH must be numbers") from None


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
        penalty: weight of the summed relative violation of an infeasible particle [-].
        timestep: MuJoCo timestep of the rollouts [s].
        max_strides: measured strides of each rollout (:class:`~mjleg.sim.rollout.RolloutSettings`); 1 (default):
            a warm-up from the swing peak (≈ 0.3 stride) + 1 measuring + 1 measured stride, which the rollout
            makes periodic to 1e-10 N·m (metrics equal to those with 2 measured strides to 1e-9 relative).
    """

    space: DesignSpace
    energy_weight: float = 1.0
    power_weight: float = 0.01
    supply_voltage: float = 24.0
    relax: Mapping[str, float] = dataclasses.field(default_factory=dict)
    penalty: float = 100.0
    timestep: float = DEFAULT_TIMESTEP
    max_strides: int = 1

    @property
    def joint(self) -> str:
        return self.space.joint.value

    @property
    def motor(self) -> Motor:
        return get_motor(self.space.motor)

    def limits(self, reduction: float | np.ndarray) -> dict[str, np.ndarray]:
        """Relaxed limit of every constraint; ``gearhead_speed`` is inf where N_red/150 ≤ 1 (no gearhead)."""
        m = self.motor
        red = np.asarray(reduction, dtype=float)
        raw = {
            "voltage": np.full(red.shape, self.supply_voltage),
            "rms_torque": np.full(red.shape, m.nominal_torque_Nm),
            "motor_speed": np.full(red.shape, m.max_speed_rad_s),
            "gearhead_speed": np.where(
                red / BALL_SCREW_REDUCTION > 1.0 + 1e-12, _gearhead_input_limit(), np.inf
            ),
            "winding_temperature": np.full(red.shape, m.max_winding_temperature_C),
        }
        return {k: v * self.relax.get(k, 1.0) for k, v in raw.items()}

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
        return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:16]


def _gearhead_input_limit() -> float:
    from mjleg.electrical.drivetrain import gearhead_data

    return float(gearhead_data()["reference_gearhead"]["max_input_speed_rad_s"])


def _check_weight(name: str, value: Any) -> float:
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
) -> Problem:
    """Validated :class:`Problem` for one joint, configuration and motor.

    Raises:
        OptimiseError: unknown joint/config/motor, bad bounds, negative or all-zero weights, unknown
            constraint or factor < 1 in ``relax``, bad supply voltage or timestep.
    """
    space = default_space(joint, config, motor)
    if bounds:
        space = space.with_bounds(bounds)
    ew, pw = _check_weight("energy_weight", energy_weight), _check_weight("power_weight", power_weight)
    if ew == 0.0 and pw == 0.0:
        raise OptimiseError("energy_weight and power_weight are both 0: the objective would be constant")
    sv = _check_weight("supply_voltage", supply_voltage)
    if sv == 0.0:
        raise OptimiseError("supply_voltage must be > 0")
    rel = {}
    for name, factor in (relax or {}).items():
        if name not in CONSTRAINTS:
            raise OptimiseError(f"relax: unknown constraint {name!r}; constraints: {list(CONSTRAINTS)}")
        f = _check_weight(f"relax.{name}", factor)
        if f < 1.0:
            raise OptimiseError(f"relax.{name} = {f:g} must be ≥ 1 (a factor on the limit)")
        rel[name] = f
    pen = _check_weight("penalty", penalty)
    if not 1e-4 <= float(timestep) <= 5e-3:
        raise OptimiseError(f"timestep = {timestep!r} s is out of range [0.0001, 0.005]")
    if not isinstance(max_strides, int) or max_strides < 1:
        raise OptimiseError(f"max_strides must be an int ≥ 1, got {max_strides!r}")
    return Problem(
        space=space,
        energy_weight=ew,
        power_weight=pw,
        supply_voltage=sv,
        relax=rel,
        penalty=pen,
        timestep=float(timestep),
        max_strides=max_strides,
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
    "rms_motor_torque",
    "peak_motor_torque",
    "peak_motor_speed",
    "peak_winding_temperature",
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


def joint_metrics(trace: StrideTrace, design: LegDesign, joint: str) -> dict[str, float]:
    """Electrical figures of ``joint`` on one stride, from the electrical plugins' functions (defaults).

    Drivetrain losses (eq. 11), motor current, voltage and power (eqs. 12–17) and the periodic winding
    temperature (two-node thermal network). The thermal network is driven by i² averaged over blocks of
    about :data:`THERMAL_BLOCK_S` (the winding time constants are 2–22 s; the peak temperature moves by
    < 0.1 K against the full resolution, see docs/optimise.md), which makes it ~25× faster. A design whose
    mean-current
    steady state is already above :data:`THERMAL_SHORTCUT_FACTOR` × the maximum gets that estimate instead.

    The peak electrical power is taken on the power after a periodic running mean over
    :data:`PEAK_POWER_WINDOW_S` (10 ms): the raw peak is a spike at the lock transitions whose height grows as
    the
    timestep shrinks (18 % median change from 1 ms to 0.5 ms on random designs), the filtered one converges
    (see docs/optimise.md); the raw value is kept as ``peak_electrical_power_raw``.

    Returns:
        ``{metric: value}`` for every name in :data:`METRICS`; non-finite values mark a failed rollout.
    """
    from mjleg.electrical.drivetrain import DrivetrainOptions, drivetrain_joint
    from mjleg.electrical.motor import MotorModelOptions, motor_electrical
    from mjleg.electrical.pipeline import PipelineContext, resolve_motors
    from mjleg.sim.signals import peak_abs, rms, stride_integral
    from mjleg.electrical.thermal import ThermalNetwork, ThermalOptions, periodic_steady_state

    jt = trace.joint(joint)
    n = trace.time.size
    dt = trace.period / n
    if not (np.all(np.isfinite(jt.motor_torque)) and np.all(np.isfinite(jt.motor_speed))):
        return {k: math.inf for k in METRICS} | {"reduction": float(jt.reduction)}
    motors = resolve_motors(design)
    ctx = PipelineContext(trace=trace, design=design, motors=motors)
    drive = drivetrain_joint(ctx, joint, DrivetrainOptions())
    mot = motor_electrical(motors[joint], drive.motor_torque, jt.motor_speed, dt, MotorModelOptions())
    topts = ThermalOptions()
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
        "rms_motor_torque": rms(drive.motor_torque),
        "peak_motor_torque": peak_abs(drive.motor_torque),
        "peak_motor_speed": peak_abs(jt.motor_speed),
        "peak_winding_temperature": t_peak,
        "reduction": float(jt.reduction),
    }


_CONSTRAINT_METRIC = {
    "voltage": "peak_voltage",
    "rms_torque": "rms_motor_torque",
    "motor_speed": "peak_motor_speed",
    "gearhead_speed": "peak_motor_speed",
    "winding_temperature": "peak_winding_temperature",
}
_CONSTRAINT_UNIT = {
    "voltage": "V",
    "rms_torque": "N·m",
    "motor_speed": "rad/s",
    "gearhead_speed": "rad/s",
    "winding_temperature": "°C",
}


def _violations(problem: Problem, metrics: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    limits = problem.limits(metrics["reduction"])
    out = {}
    for c in CONSTRAINTS:
        value = np.asarray(metrics[_CONSTRAINT_METRIC[c]], dtype=float)
        if c == "winding_temperature":  # relative excess of the temperature rise over ambient
            amb = 25.0
            with np.errstate(invalid="ignore"):
                r = (value - amb) / (limits[c] - amb) - 1.0
        else:
            with np.errstate(invalid="ignore", divide="ignore"):
                r = value / limits[c] - 1.0
        r = np.where(np.isnan(r), _MAX_VIOLATION, r)
        out[c] = np.clip(r, 0.0, _MAX_VIOLATION)
    return out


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
    violation = sum(_violations(problem, metrics).values())
    bad = ~np.isfinite(objective)
    violation = np.where(bad, np.maximum(violation, _MAX_VIOLATION), violation)
    cost = np.where(violation > 0.0, PENALTY_OFFSET + problem.penalty * violation, objective)
    return cost, np.where(bad, np.inf, objective), violation


@dataclasses.dataclass(frozen=True, kw_only=True)
class ConstraintReport:
    """One constraint at a design.

    Attributes:
        name: constraint name (:data:`CONSTRAINTS`).
        value: the design's value [unit].
        limit: the (relaxed) limit [unit]; inf when the constraint does not apply.
        margin: ``limit − value`` [unit] (negative: violated).
        relative_margin: ``margin / limit`` [-].
        satisfied: ``value ≤ limit``.
        relaxation: factor applied to the nominal limit [-].
        unit: unit of value, limit and margin.
    """

    name: str
    value: float
    limit: float
    margin: float
    relative_margin: float
    satisfied: bool
    relaxation: float
    unit: str


def constraint_reports(problem: Problem, metrics: Mapping[str, float]) -> list[ConstraintReport]:
    """Value, limit and margin of each constraint for one design's metrics."""
    limits = problem.limits(float(metrics["reduction"]))
    out = []
    for c in CONSTRAINTS:
        value, limit = float(metrics[_CONSTRAINT_METRIC[c]]), float(limits[c])
        margin = limit - value
        out.append(
            ConstraintReport(
                name=c,
                value=value,
                limit=limit,
                margin=margin,
                relative_margin=margin / limit if math.isfinite(limit) else math.inf,
                satisfied=bool(value <= limit),
                relaxation=problem.relax.get(c, 1.0),
                unit=_CONSTRAINT_UNIT[c],
            )
        )
    return out


# ----------------------------------------------------------------------------------------------- evaluator
MetricFn = Callable[[StrideTrace, LegDesign, str], Mapping[str, float]]


#: Contact schedules by (id(gait), timestep); the gait is kept alive with it so the id stays valid.
_CONTACTS: dict[tuple[int, float], tuple[Gait, Any]] = {}


class _Bank:
    """A compiled bank of ``size`` legs for one design space, reused for every batch (runs in a worker).

    By default only the optimised joint gets its actuation unit (``build_model(joints=...)``): the other unit
    does not act on it and would cost ~35 % of the engine time; ``whole_leg`` builds both (for the report of
    the best design, whose electrical summary covers both joints).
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
        joints = ("knee", "ankle") if whole_leg else (space.joint.value,)
        self.model = build_model([space.to_leg(mid, self.base_leg)] * size, timestep=timestep,
                                 dynamics_only=True, joints=joints)
        key = (id(gait), float(timestep))
        if key not in _CONTACTS:  # design independent: one MuJoCo collision sweep per gait and timestep
            _CONTACTS[key] = (gait, contact_schedule(gait, timestep=timestep))
        self.contacts = _CONTACTS[key][1]
        self.settings = RolloutSettings(max_strides=max_strides)

    def run(self, x: np.ndarray) -> tuple[list[dict[str, float]], list[StrideTrace]]:
        from mjleg.sim.model import apply_design
        from mjleg.sim.rollout import simulate

        size = self.model.n_legs
        designs = [self.space.to_leg(row, self.base_leg) for row in x]
        padded = designs + [designs[-1]] * (size - len(designs))
        for i, d in enumerate(padded):
            apply_design(self.model, i, d)  # also resets the lock anchors the previous rollout left
        traces = simulate(self.model, self.gait, settings=self.settings, contacts=self.contacts)[
            : len(designs)
        ]
        joint = self.space.joint.value
        return [dict(self.metric(t, d, joint)) for t, d in zip(traces, designs, strict=True)], traces


_WORKER_BANK: _Bank | None = None


def _worker_init(
    space: DesignSpace, gait: Gait, timestep: float, max_strides: int, size: int, metric: MetricFn
) -> None:
    global _WORKER_BANK
    import warnings

    prepare_worker_process()
    warnings.simplefilter("ignore", RuntimeWarning)
    _WORKER_BANK = _Bank(space, gait, timestep, max_strides, size, metric)


def prepare_worker_process(*, ignore_interrupt: bool = True) -> None:
    """Set up a worker process (pool initializer): one BLAS thread, Ctrl-C left to the parent (if
    ``ignore_interrupt``), die with the parent.

    A forked worker inherits the parent's BLAS thread pool (environment variables set after NumPy was imported
    do not change it); two workers with two BLAS threads each on two cores slowed a PSO iteration 3.8×
    through oversubscription (0.66 s → 2.5 s mean per iteration, 40 particles), hence ``threadpoolctl``.
    Ctrl-C goes to the parent only (it keeps the last checkpoint and stops the pool); a worker whose parent
    dies (kill) is terminated by the kernel instead of lingering (Linux ``prctl(PR_SET_PDEATHSIG)``).
    """
    import signal

    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)
    if ignore_interrupt:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL("libc.so.6").prctl(1, signal.SIGTERM)


def _worker_run(x: np.ndarray) -> list[dict[str, float]]:
    assert _WORKER_BANK is not None
    return _WORKER_BANK.run(x)[0]


def _worker_ready(_: int) -> bool:
    time.sleep(0.05)  # keep this worker busy so the next warm-up task starts another one
    return _WORKER_BANK is not None


def _mp_context() -> Any:
    """``fork`` where available (no ``__main__`` guard needed in user scripts, fast start), else ``spawn``."""
    import multiprocessing

    return get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn")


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
        metric: MetricFn = joint_metrics,
    ) -> None:
        if not isinstance(workers, int) or workers < 1:
            raise OptimiseError(f"workers must be an int ≥ 1, got {workers!r}")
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
                mp_context=_mp_context(),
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
        keys = rows[0].keys()
        return {k: np.array([r[k] for r in rows], dtype=float) for k in keys}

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
        if (problem.space, problem.timestep, problem.max_strides) != (p.space, p.timestep, p.max_strides):
            raise OptimiseError("with_problem: the design space, timestep and max_strides must not change")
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


# ----------------------------------------------------------------------------------------------------- PSO
@dataclasses.dataclass(frozen=True, kw_only=True)
class PSOSettings:
    """Swarm settings (global-best PSO with the Clerc–Kennedy constriction coefficients by default).

    Attributes:
        swarm_size: particles, ≥ 2.
        iterations: iterations (objective evaluations of the whole swarm), ≥ 1.
        seed: seed of the swarm's random state (same seed → same result, bit for bit).
        inertia: w [-]; cognitive: c1 [-]; social: c2 [-].
        velocity_clamp: largest velocity component in units of the bound width [-] (``None``: no clamp).
        boundary: pyswarms boundary strategy: ``nearest`` (default: a particle leaving the box lands on the
            bound, so optima on a bound, e.g. N_red = 150 without gearhead, are reachable) or ``reflective``.
    """

    swarm_size: int = 40
    iterations: int = 100
    seed: int = 0
    inertia: float = 0.7298
    cognitive: float = 1.49618
    social: float = 1.49618
    velocity_clamp: float | None = 0.25
    boundary: str = "nearest"

    def __post_init__(self) -> None:
        for name, low in (("swarm_size", 2), ("iterations", 1), ("seed", 0)):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < low:
                raise OptimiseError(f"{name} must be an int ≥ {low}, got {v!r}")
        for name in ("inertia", "cognitive", "social"):
            _check_weight(name, getattr(self, name))
        if self.velocity_clamp is not None and not (0.0 < float(self.velocity_clamp) <= 1.0):
            raise OptimiseError(f"velocity_clamp must be in (0, 1] or None, got {self.velocity_clamp!r}")
        if self.boundary not in ("reflective", "nearest"):
            raise OptimiseError(f"boundary must be 'reflective' or 'nearest', got {self.boundary!r}")

    def fingerprint_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d.pop("iterations")
        return d


@dataclasses.dataclass(frozen=True, kw_only=True)
class IterationRecord:
    """State after one iteration.

    Attributes:
        iteration: 1-based iteration number.
        best_cost: global best cost so far [-].
        best_position: global best parameter vector (physical units).
        iteration_best_cost: best cost of this iteration's positions [-].
        feasible_fraction: share of this iteration's particles below :data:`PENALTY_OFFSET` [-].
        elapsed_s: wall time since the start of this run (not counting earlier, resumed runs) [s].
    """

    iteration: int
    best_cost: float
    best_position: tuple[float, ...]
    iteration_best_cost: float
    feasible_fraction: float
    elapsed_s: float

    def to_dict(self, names: Sequence[str] | None = None) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["best_position"] = list(self.best_position)
        if names is not None:
            d["best_design"] = dict(zip(names, self.best_position, strict=True))
        return d


@dataclasses.dataclass(frozen=True, kw_only=True)
class PSORun:
    """Outcome of :func:`run_pso`.

    Attributes:
        best_position: best parameter vector (physical units).
        best_cost: its cost.
        history: one record per iteration (resumed iterations included).
        iterations: iterations completed.
        resumed_from: iteration the run resumed at (0: fresh start).
        wall_time_s: wall time of this call [s].
    """

    best_position: np.ndarray
    best_cost: float
    history: tuple[IterationRecord, ...]
    iterations: int
    resumed_from: int
    wall_time_s: float


_NO_LOGGING_CONFIG: str | None = None


@contextlib.contextmanager
def _pyswarms_logging_untouched() -> Iterator[None]:
    """Import and instantiate pyswarms objects without their logging side effects.

    Every pyswarms ``Reporter`` (created at import and by ``Star()`` and the handlers) calls
    ``logging.config.dictConfig`` on the *root* logger: INFO level, a stderr handler and a ``report.log`` file
    in the current directory. pyswarms reads the configuration from the file named by ``$LOG_CFG`` instead
    when it exists, so we point it at an incremental, empty configuration for the duration.
    """
    global _NO_LOGGING_CONFIG
    import tempfile

    if _NO_LOGGING_CONFIG is None or not os.path.exists(_NO_LOGGING_CONFIG):
        fd, path = tempfile.mkstemp(prefix="mjleg-pyswarms-logging-", suffix=".yaml")
        with os.fdopen(fd, "w") as fh:
            fh.write("version: 1\nincremental: true\n")
        _NO_LOGGING_CONFIG = path
        import atexit

        atexit.register(lambda: os.path.exists(path) and os.unlink(path))
    saved = os.environ.get("LOG_CFG")
    os.environ["LOG_CFG"] = _NO_LOGGING_CONFIG
    try:
        yield
    finally:
        if saved is None:
            os.environ.pop("LOG_CFG", None)
        else:
            os.environ["LOG_CFG"] = saved


@contextlib.contextmanager
def _rng_scope(holder: list[Any]) -> Iterator[None]:
    """Run pyswarms with the private state ``holder[0]`` as NumPy's global state; store the advanced state."""
    saved = np.random.get_state()
    np.random.set_state(holder[0])
    try:
        yield
    finally:
        holder[0] = np.random.get_state()
        np.random.set_state(saved)


def _save_checkpoint(
    path: Path, swarm: Any, iteration: int, rng: Any, history: Sequence[IterationRecord], fingerprint: str
) -> None:
    name, keys, pos, has_gauss, cached = rng
    header = {
        "fingerprint": fingerprint,
        "iteration": iteration,
        "rng_name": name,
        "rng_pos": int(pos),
        "rng_has_gauss": int(has_gauss),
        "rng_cached": float(cached),
        "history": [dataclasses.asdict(h) for h in history],
    }
    buf = io.BytesIO()
    np.savez(
        buf,
        position=swarm.position,
        velocity=swarm.velocity,
        pbest_pos=swarm.pbest_pos,
        pbest_cost=swarm.pbest_cost,
        best_pos=swarm.best_pos,
        best_cost=np.array([swarm.best_cost]),
        rng_keys=np.asarray(keys, dtype=np.uint32),
        header=np.frombuffer(json.dumps(header).encode(), dtype=np.uint8),
    )
    atomic_write_bytes(path, buf.getvalue())


def _read_checkpoint(path: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Arrays and JSON header of a checkpoint file."""
    try:
        with np.load(path) as z:
            data = {k: z[k] for k in z.files}
        header = json.loads(bytes(data.pop("header")).decode())
    except (OSError, ValueError, KeyError) as exc:
        raise OptimiseError(f"{path}: cannot read checkpoint ({exc})") from None
    return data, header


def _load_checkpoint(path: Path, fingerprint: str, n: int, d: int) -> dict[str, Any]:
    data, header = _read_checkpoint(path)
    if header["fingerprint"] != fingerprint:
        raise OptimiseError(
            f"{path}: checkpoint belongs to a different optimisation (settings fingerprint "
            f"{header['fingerprint']}, this run {fingerprint}); delete it or drop --resume"
        )
    if data["position"].shape != (n, d):
        raise OptimiseError(f"{path}: checkpoint swarm has shape {data['position'].shape}, expected {(n, d)}")
    data["header"] = header
    return data


def checkpoint_history(path: str | Path) -> list[IterationRecord]:
    """Iteration records stored in a checkpoint (empty if the file does not exist)."""
    p = Path(path)
    if not p.exists():
        return []
    return _records(_read_checkpoint(p)[1]["history"])


def _records(rows: Sequence[Mapping[str, Any]]) -> list[IterationRecord]:
    return [IterationRecord(**{**r, "best_position": tuple(r["best_position"])}) for r in rows]


def run_pso(
    objective: Callable[[np.ndarray], np.ndarray],
    lower: Sequence[float] | np.ndarray,
    upper: Sequence[float] | np.ndarray,
    *,
    settings: PSOSettings = PSOSettings(),
    checkpoint: str | Path | None = None,
    resume: bool = False,
    fingerprint: str = "",
    on_iteration: Callable[[IterationRecord], None] | None = None,
) -> PSORun:
    """Minimise a vectorised ``objective`` over the box ``[lower, upper]`` with pyswarms' backend.

    Args:
        objective: maps positions ``(n, d)`` (physical units) to costs ``(n,)``.
        lower, upper: bounds ``(d,)``.
        settings: swarm settings (size, iterations, seed, coefficients).
        checkpoint: file written atomically after every iteration (swarm, iteration, RNG state, history).
        resume: continue from ``checkpoint`` if it exists (it must have the same ``fingerprint``); a
            resumed run reaches the same result, bit for bit, as an uninterrupted one.
        fingerprint: identifies the problem, to refuse resuming someone else's checkpoint.
        on_iteration: called with each :class:`IterationRecord` (progress, logging).

    Raises:
        OptimiseError: bad bounds or a checkpoint that does not match.
    """
    with _pyswarms_logging_untouched():
        from pyswarms.backend.generators import create_swarm
        from pyswarms.backend.handlers import BoundaryHandler, VelocityHandler
        from pyswarms.backend.operators import compute_pbest
        from pyswarms.backend.topology import Star

    t_start = time.perf_counter()
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    if lo.shape != hi.shape or lo.ndim != 1 or not np.all(np.isfinite(lo)) or not np.all(lo < hi):
        raise OptimiseError(f"bounds must be finite 1-D arrays with lower < upper, got {lo} and {hi}")
    n, d = settings.swarm_size, lo.size
    fp = hashlib.sha256(
        json.dumps(
            [fingerprint, lo.tolist(), hi.tolist(), settings.fingerprint_dict()], sort_keys=True
        ).encode()
    ).hexdigest()[:16]
    unit = (np.zeros(d), np.ones(d))
    vmax = settings.velocity_clamp
    clamp = None if vmax is None else (-float(vmax), float(vmax))
    options = {"c1": settings.cognitive, "c2": settings.social, "w": settings.inertia}
    with _pyswarms_logging_untouched():
        topology = Star()
        bh, vh = BoundaryHandler(strategy=settings.boundary), VelocityHandler(strategy="unmodified")
    ckpt = Path(checkpoint) if checkpoint is not None else None

    history: list[IterationRecord] = []
    start_iteration = 0
    if resume and ckpt is not None and ckpt.exists():
        data = _load_checkpoint(ckpt, fp, n, d)
        h = data["header"]
        rng = [(h["rng_name"], data["rng_keys"], h["rng_pos"], h["rng_has_gauss"], h["rng_cached"])]
        with _rng_scope(rng):
            swarm = create_swarm(n, d, options=options, bounds=unit, clamp=clamp)
        rng = [(h["rng_name"], data["rng_keys"], h["rng_pos"], h["rng_has_gauss"], h["rng_cached"])]
        swarm.position, swarm.velocity = data["position"], data["velocity"]
        swarm.pbest_pos, swarm.pbest_cost = data["pbest_pos"], data["pbest_cost"]
        swarm.best_pos, swarm.best_cost = data["best_pos"], float(data["best_cost"][0])
        start_iteration = int(h["iteration"])
        history = _records(h["history"])
        log.info("resuming from %s at iteration %d", ckpt, start_iteration)
    else:
        rng = [np.random.RandomState(settings.seed).get_state()]
        with _rng_scope(rng):
            swarm = create_swarm(n, d, options=options, bounds=unit, clamp=clamp)
        swarm.pbest_pos = swarm.position.copy()
        swarm.pbest_cost = np.full(n, np.inf)
        swarm.best_pos = swarm.position[0].copy()
        swarm.best_cost = np.inf

    for iteration in range(start_iteration, settings.iterations):
        cost = np.asarray(objective(lo + swarm.position * (hi - lo)), dtype=float)
        if cost.shape != (n,):
            raise OptimiseError(f"objective returned shape {cost.shape}, expected ({n},)")
        swarm.current_cost = np.where(np.isnan(cost), np.inf, cost)
        swarm.pbest_pos, swarm.pbest_cost = compute_pbest(swarm)
        swarm.best_pos, swarm.best_cost = topology.compute_gbest(swarm)
        swarm.best_pos = np.array(swarm.best_pos, copy=True)
        with _rng_scope(rng):
            swarm.velocity = topology.compute_velocity(swarm, clamp=clamp, vh=vh, bounds=unit)
            swarm.position = topology.compute_position(swarm, bounds=unit, bh=bh)
        record = IterationRecord(
            iteration=iteration + 1,
            best_cost=float(swarm.best_cost),
            best_position=tuple(float(v) for v in lo + swarm.best_pos * (hi - lo)),
            iteration_best_cost=float(np.min(swarm.current_cost)),
            feasible_fraction=float(np.mean(swarm.current_cost < PENALTY_OFFSET)),
            elapsed_s=time.perf_counter() - t_start,
        )
        history.append(record)
        if ckpt is not None:
            _save_checkpoint(ckpt, swarm, iteration + 1, rng[0], history, fp)
        if on_iteration is not None:
            on_iteration(record)

    return PSORun(
        best_position=lo + swarm.best_pos * (hi - lo),
        best_cost=float(swarm.best_cost),
        history=tuple(history),
        iterations=max(settings.iterations, start_iteration),
        resumed_from=start_iteration,
        wall_time_s=time.perf_counter() - t_start,
    )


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
        feasible: every constraint satisfied at the best design.
        metrics: the best design's figures (:data:`METRICS`).
        constraints: per-constraint report.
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
    electrical: dict[str, Any]
    history: tuple[IterationRecord, ...]
    resumed_from: int
    wall_time_s: float
    workers: int
    trace: StrideTrace | None = None

    @property
    def message(self) -> str:
        if self.feasible:
            return "feasible design found"
        bad = [c.name for c in self.constraints if not c.satisfied]
        relax = ", ".join(f"{k} ×{v:g}" for k, v in self.problem.relax.items()) or "none"
        return (
            f"NO FEASIBLE DESIGN: the best design still violates {bad} (relaxation: {relax}); "
            "relax a limit (e.g. --relax rms_torque=1.2), widen the bounds or choose a larger motor"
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
            "constraints": [
                {k: _json_float(v) for k, v in dataclasses.asdict(c).items()} for c in self.constraints
            ],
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
            "history": [h.to_dict(self.problem.space.names) for h in self.history],
            "versions": {
                "mjleg": __version__,
                "mujoco": mujoco.__version__,
                "pyswarms": version("pyswarms"),
                "numpy": np.__version__,
            },
            "wall_time_s": self.wall_time_s,
        }

    def write_json(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` atomically."""
        return atomic_write_text(path, json.dumps(self.to_dict(), indent=2, allow_nan=False))


def _json_float(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return v


def _electrical_summary(trace: StrideTrace, design: LegDesign) -> dict[str, Any]:
    import warnings

    from mjleg.electrical.energy import run_electrical, summary_dict

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            # thermal is in the metrics already (and is the slow stage); supply is the study's business
            result = run_electrical(trace, design, stages=("drivetrain", "motor", "energy"))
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
        )
        best = run.best_position
        metrics, trace = ev.evaluate_one(best)
    finally:
        if own:
            ev.close()
    arrays = {k: np.array([v]) for k, v in metrics.items()}
    cost, objective, _ = evaluate_cost(problem, arrays)
    reports = tuple(constraint_reports(problem, metrics))
    design = problem.space.to_leg(best)
    return OptimisationResult(
        problem=problem,
        settings=settings,
        design=design,
        parameters=problem.space.named(best),
        cost=float(cost[0]),
        objective=float(objective[0]),
        feasible=all(c.satisfied for c in reports),
        metrics=metrics,
        constraints=reports,
        electrical=_electrical_summary(trace, design),
        history=run.history,
        resumed_from=run.resumed_from,
        wall_time_s=time.perf_counter() - t0,
        workers=ev.workers,
        trace=trace if keep_trace else None,
    )
