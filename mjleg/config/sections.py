"""The sections of a run configuration that have no options dataclass in a lower layer.

``[gait]``, ``[limits]``, ``[rollout]``, ``[optimise]`` and ``[motors]`` are defined here; ``[knee]`` and
``[ankle]``
are a :class:`~mjleg.params.LegDesign`, and ``[drivetrain]``, ``[motor_model]``, ``[thermal]``, ``[supply]``
are the electrical stages' own option dataclasses. A field left ``None`` where the docs say "the command's
default" is filled by :meth:`mjleg.config.RunConfig.resolved` (replay, check-lock, optimize and study have
different defaults for the timestep, swarm and iterations), so a resolved configuration holds no ``None`` of
that kind.
"""

from __future__ import annotations

import dataclasses
from enum import StrEnum

from mjleg.electrical import feasibility
from mjleg.electrical.drivetrain import DrivetrainOptions
from mjleg.electrical.motor import MotorModelOptions
from mjleg.electrical.supply import SupplyOptions
from mjleg.electrical.thermal import ThermalOptions
from mjleg.errors import ConfigError
from mjleg.motors import DEFAULT_MOTOR_DATA, MOTOR_DATA
from mjleg.params import MAX_PARTICLES, MAX_SEED, MAX_STEPS, LegDesign, check_count, check_range, motor_key

__all__ = [
    "GaitSection",
    "LimitsSection",
    "RolloutSection",
    "OptimiseSection",
    "MotorsSection",
    "LIMIT_SETS",
    "CONSTRAINT_NAMES",
]

#: Named limit sets (the feasibility rules of every command; :mod:`mjleg.electrical.feasibility`).
LIMIT_SETS: tuple[str, ...] = tuple(sorted(feasibility.LIMIT_SETS))
#: Constraints a relaxation factor may multiply (every constraint of every set).
CONSTRAINT_NAMES: tuple[str, ...] = feasibility.ALL_CONSTRAINTS
#: Kinematic modes and torque sources of the gait (:func:`mjleg.sim.kinematics.load_stride`).
KINEMATICS: tuple[str, ...] = ("tabulated", "segments")
TORQUES: tuple[str, ...] = ("gait", "dynamics")


class Derivative(StrEnum):
    SPLINE = "spline"
    CENTRAL = "central"


def _range(obj: object, field: str, **kwargs: object) -> None:
    name = f"[{obj.SECTION}] {field}"  # type: ignore[attr-defined]
    object.__setattr__(obj, field, check_range(name, getattr(obj, field), error=ConfigError, **kwargs))


def _int(obj: object, field: str, low: int, high: int | None = None) -> None:
    v = getattr(obj, field)
    if isinstance(v, float) and v.is_integer() and abs(v) < 2**53:
        v = int(v)
    name = f"[{obj.SECTION}] {field}"  # type: ignore[attr-defined]
    object.__setattr__(obj, field, check_count(name, v, low=low, high=high, error=ConfigError))


def _flag(obj: object, field: str) -> None:
    if not isinstance(getattr(obj, field), bool):
        raise ConfigError(f"[{obj.SECTION}] {field} must be true or false, got {getattr(obj, field)!r}")  # type: ignore[attr-defined]


def _text(obj: object, field: str, *, optional: bool) -> None:
    v = getattr(obj, field)
    if v is None and optional:
        return
    if not isinstance(v, str) or not v:
        raise ConfigError(f"[{obj.SECTION}] {field} must be a non-empty string, got {v!r}")  # type: ignore[attr-defined]


def _choice(obj: object, field: str, choices: tuple[str, ...]) -> None:
    v = getattr(obj, field)
    if v not in choices:
        raise ConfigError(f"[{obj.SECTION}] {field} must be one of {list(choices)}, got {v!r}")  # type: ignore[attr-defined]
    object.__setattr__(obj, field, str(v))


@dataclasses.dataclass(frozen=True, kw_only=True)
class GaitSection:
    """``[gait]``: the reference stride and its processing (see :func:`mjleg.sim.gait.load_gait`).

    Attributes:
        file: stride CSV; ``None`` (key left out): the embedded Winter (2009) stride. A relative path is taken
            relative to the configuration file.
        subject_mass_kg: mass the moments are scaled to [kg], in [20, 250].
        period_s: stride period [s], in [0.4, 3]; ``None`` (key left out, default): the file's
            ``# period_s`` header line, else its ``time_s`` span, else (a percent-of-stride file) 1.06 s,
            said in the output.
        data_mass_kg: the data subject's mass [kg] when the file's moments are in N·m and it does not say.
        cutoff_hz: zero-phase low-pass cut-off [Hz], in [0.5, 100]; ``None`` (0 in a file, default): no
            filter, as the paper describes its gait processing (docs/model.md, "The gait").
        closure_fraction: fraction of the stride over which each end is blended to close the loop, (0, 0.25].
        derivative: ``"central"`` (2nd-order centred difference, the paper's, default) or ``"spline"``.
        kinematics: ``"tabulated"`` (the data's joint angles) or ``"segments"`` (joint angles from the segment
            angles, foot grounded); ``None``: the command's default (check-lock segments, else tabulated).
        torques: ``"gait"`` (the data's moments) or ``"dynamics"`` (inverse dynamics of the leg model).
    """

    SECTION = "gait"

    file: str | None = None
    subject_mass_kg: float = 75.0
    period_s: float | None = None
    data_mass_kg: float | None = None
    cutoff_hz: float | None = None  # mjleg.sim.gait.DEFAULT_CUTOFF_HZ: no filter (the paper mentions none)
    closure_fraction: float = 0.05
    derivative: str = "central"  # mjleg.sim.gait.DEFAULT_DERIVATIVE, the paper's
    kinematics: str | None = None
    torques: str = "gait"

    def __post_init__(self) -> None:
        _text(self, "file", optional=True)
        _range(self, "subject_mass_kg", low=20.0, high=250.0)
        if self.period_s is not None:
            _range(self, "period_s", low=0.4, high=3.0)
        if self.data_mass_kg is not None:
            _range(self, "data_mass_kg", low=20.0, high=250.0)
        if self.cutoff_hz is not None:
            if not isinstance(self.cutoff_hz, bool) and self.cutoff_hz == 0:
                object.__setattr__(self, "cutoff_hz", None)
            else:
                _range(self, "cutoff_hz", low=0.5, high=100.0)
        _range(self, "closure_fraction", low=0.0, high=0.25, low_inclusive=False)
        _choice(self, "derivative", tuple(d.value for d in Derivative))
        if self.kinematics is not None:
            _choice(self, "kinematics", KINEMATICS)
        _choice(self, "torques", TORQUES)


@dataclasses.dataclass(frozen=True, kw_only=True)
class LimitsSection:
    """``[limits]``: the feasibility limits of the optimiser.

    Attributes:
        set: named limit set: ``"paper"`` (bus voltage, nominal torque, maximum motor speed, maximum winding
            temperature) or ``"strict"`` (paper + the gearhead's input-speed and output-torque limits).
        voltage, rms_torque, motor_speed, gearhead_speed, winding_temperature, gearhead_torque_rms,
            gearhead_torque_peak: relaxation factor ≥ 1 on that constraint's limit [-] (1: the set's limit);
            a factor other than 1 must name a constraint of the set.
    """

    SECTION = "limits"

    set: str = "paper"
    voltage: float = 1.0
    rms_torque: float = 1.0
    motor_speed: float = 1.0
    gearhead_speed: float = 1.0
    winding_temperature: float = 1.0
    gearhead_torque_rms: float = 1.0
    gearhead_torque_peak: float = 1.0

    def __post_init__(self) -> None:
        _choice(self, "set", LIMIT_SETS)
        for name in CONSTRAINT_NAMES:
            _range(self, name, low=1.0, high=100.0)

    def relax(self) -> dict[str, float]:
        """The factors that differ from 1, ``{constraint: factor}``."""
        return {n: getattr(self, n) for n in CONSTRAINT_NAMES if getattr(self, n) != 1.0}


@dataclasses.dataclass(frozen=True, kw_only=True)
class RolloutSection:
    """``[rollout]``: the MuJoCo stride rollout (see :class:`mjleg.sim.rollout.RolloutSettings`).

    Attributes:
        timestep: MuJoCo timestep [s], in [1e-4, 5e-3]; ``None``: the command's default (replay and check-lock
            1 ms, optimize 1 ms, study 1 ms, quick study 2 ms).
        smoothing_window: running-mean window on the measured parallel/limit torques [s], in [0, 0.2].
        periodic_tolerance: strides agreeing to this count as periodic [N·m], > 0.
        max_strides: most measured strides of a replay (the optimiser always measures 1), ≥ 1.
        settle_time: controller settling before the measured strides [s], in (0, 0.5].
    """

    SECTION = "rollout"

    timestep: float | None = None
    smoothing_window: float = 0.01
    periodic_tolerance: float = 1e-6
    max_strides: int = 4
    settle_time: float = 0.1

    def __post_init__(self) -> None:
        if self.timestep is not None:
            _range(self, "timestep", low=1e-4, high=5e-3)
        _range(self, "smoothing_window", low=0.0, high=0.2)
        _range(self, "periodic_tolerance", low=0.0, low_inclusive=False, high=1.0)
        _int(self, "max_strides", 1)
        if self.max_strides > 50:
            raise ConfigError(f"[rollout] max_strides = {self.max_strides} is out of range [1, 50]")
        _range(self, "settle_time", low=0.0, high=0.5, low_inclusive=False)


@dataclasses.dataclass(frozen=True, kw_only=True)
class OptimiseSection:
    """``[optimise]``: what ``mjleg optimize`` optimises and the swarm of ``optimize`` and ``study``.

    Attributes:
        joint: ``"knee"`` or ``"ankle"`` (optimize).
        actuator: ``"sea"``, ``"fss"`` (ankle) or ``"lps"`` (optimize).
        motor: motor key or paper name (optimize); stored as the catalogue key.
        study_motors: motors of ``mjleg study`` (default the paper's three), stored as catalogue keys.
        swarm_size: particles, ≥ 2; ``None``: the command's default (40; quick study 6).
        iterations: iterations, ≥ 1; ``None``: the command's default (optimize 100, study 50, quick study 4).
        seed: seed of the swarm, ≥ 0 (same seed, same result).
        energy_weight: weight of the energy per stride [1/J], ≥ 0.
        power_weight: weight of the peak electrical power [1/W], ≥ 0 (not both 0).
        bounds: ``((name, low, high), ...)`` bound overrides, name ``[joint.]parameter`` (SI units, rad).
        relax_if_infeasible: relaxation steps tried in turn while no feasible design is found, each a tuple of
            ``(constraint, factor)``; ``None``: the command's default (optimize none, study the paper's
            rms_torque ×1.2 then ×1.4; quick study ×1.4).
    """

    SECTION = "optimise"

    joint: str = "ankle"
    actuator: str = "sea"
    motor: str = "EC30_4p"
    study_motors: tuple[str, ...] = ("EC30_4p", "EC22_4p", "FH3274_BP4")
    swarm_size: int | None = None
    iterations: int | None = None
    seed: int = 0
    energy_weight: float = 1.0
    power_weight: float = 0.01
    bounds: tuple[tuple[str, float, float], ...] = ()
    relax_if_infeasible: tuple[tuple[tuple[str, float], ...], ...] | None = None

    def __post_init__(self) -> None:
        _choice(self, "joint", ("knee", "ankle"))
        allowed = ("sea", "lps") if self.joint == "knee" else ("sea", "fss", "lps")
        _choice(self, "actuator", allowed)
        _text(self, "motor", optional=False)
        if isinstance(self.study_motors, str) or not isinstance(self.study_motors, tuple | list):
            raise ConfigError(
                f"[optimise] study_motors must be a list of motor names, got {self.study_motors!r}"
            )
        if not self.study_motors or not all(isinstance(m, str) and m for m in self.study_motors):
            raise ConfigError(
                f"[optimise] study_motors must be a non-empty list of motor names, got {self.study_motors!r}"
            )
        object.__setattr__(self, "motor", motor_key(self.motor))
        object.__setattr__(self, "study_motors", tuple(motor_key(m) for m in self.study_motors))
        for f, low, high in (("swarm_size", 2, MAX_PARTICLES), ("iterations", 1, MAX_STEPS)):
            if getattr(self, f) is not None:
                _int(self, f, low, high)
        _int(self, "seed", 0, MAX_SEED)
        _range(self, "energy_weight", low=0.0, high=1e6)
        _range(self, "power_weight", low=0.0, high=1e6)
        if self.energy_weight == 0.0 and self.power_weight == 0.0:
            raise ConfigError(
                "[optimise] energy_weight and power_weight are both 0: the objective is constant"
            )
        bounds = []
        for item in self.bounds:
            if (
                not isinstance(item, tuple | list)
                or len(item) != 3
                or not isinstance(item[0], str)
                or not item[0]
            ):
                raise ConfigError(f"[optimise] bounds: expected name = [low, high], got {item!r}")
            name = item[0]
            low = check_range(f"[optimise] bounds.{name} low", item[1], error=ConfigError)
            high = check_range(f"[optimise] bounds.{name} high", item[2], error=ConfigError)
            if not low < high:
                raise ConfigError(
                    f"[optimise] bounds.{name} is inverted or empty: low {low:g} must be below high {high:g}"
                )
            bounds.append((name, low, high))
        object.__setattr__(self, "bounds", tuple(bounds))
        if self.relax_if_infeasible is not None:
            steps = []
            for i, step in enumerate(self.relax_if_infeasible):
                pairs = []
                for pair in step:
                    if (
                        not isinstance(pair, tuple | list)
                        or len(pair) != 2
                        or pair[0] not in CONSTRAINT_NAMES
                    ):
                        raise ConfigError(
                            f"[optimise] relax_if_infeasible step {i + 1}: expected constraint = factor with "
                            f"constraint one of {list(CONSTRAINT_NAMES)}, got {pair!r}"
                        )
                    f = check_range(
                        f"[optimise] relax_if_infeasible step {i + 1} {pair[0]}",
                        pair[1],
                        low=1.0,
                        high=100.0,
                        error=ConfigError,
                    )
                    pairs.append((pair[0], f))
                steps.append(tuple(pairs))
            object.__setattr__(self, "relax_if_infeasible", tuple(steps))

    def bound_map(self) -> dict[str, tuple[float, float]]:
        return {name: (low, high) for name, low, high in self.bounds}


@dataclasses.dataclass(frozen=True, kw_only=True)
class MotorsSection:
    """``[motors]``: where the paper's motors' figures come from, and a user motor file extending the
    catalogue.

    Attributes:
        data: the figures of the paper's three motors, ``table1`` (default: the paper's Table I, what the
            study reproduces, so every command gives the study's number for one design) or ``datasheet``
            (the manufacturers' datasheets); :data:`mjleg.motors.MOTOR_DATA`.
        file: TOML file of ``[motors.<key>]`` tables (format: docs/configuration.md); ``None``: none. A
            relative path is taken relative to the configuration file.
        override: let a user motor replace a built-in one of the same key (otherwise a clash is refused).
    """

    SECTION = "motors"

    data: str = DEFAULT_MOTOR_DATA
    file: str | None = None
    override: bool = False

    def __post_init__(self) -> None:
        _text(self, "file", optional=True)
        _flag(self, "override")
        _choice(self, "data", MOTOR_DATA)


#: Section name → the dataclass holding it (``knee``/``ankle`` together are a :class:`LegDesign`).
SECTIONS: dict[str, type] = {
    "gait": GaitSection,
    "knee": LegDesign,
    "ankle": LegDesign,
    "drivetrain": DrivetrainOptions,
    "motor_model": MotorModelOptions,
    "thermal": ThermalOptions,
    "supply": SupplyOptions,
    "limits": LimitsSection,
    "rollout": RolloutSection,
    "optimise": OptimiseSection,
    "motors": MotorsSection,
}
