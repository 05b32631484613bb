"""The design space of one joint's optimisation: named, bounded parameters in SI units (``--bound``)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from mjleg.errors import DesignError, MotorError, OptimiseError
from mjleg.motors import Motor, builtin_catalogue, get_motor
from mjleg.params import (
    ALLOWED_CONFIGS,
    Config,
    JointDesign,
    JointName,
    LegDesign,
    default_design,
)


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
        user_motors: motors added to (or overriding) the built-in catalogue, e.g. from
            :func:`mjleg.motors.load_catalogue`; they travel with the space to the worker processes.
    """

    joint: JointName
    config: Config
    motor: str
    parameters: tuple[Parameter, ...]
    base: JointDesign
    user_motors: tuple[Motor, ...] = ()

    @property
    def catalogue(self) -> dict[str, Motor] | None:
        """The user motors by key (extending the built-in catalogue), or ``None`` if there are none."""
        return {m.key: m for m in self.user_motors} or None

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
            **({"user_motors": [dataclasses.asdict(m) for m in self.user_motors]}
               if self.user_motors else {}),
        }


def default_space(
    joint: str,
    config: str,
    motor: str = "EC30_4p",
    *,
    base: LegDesign | None = None,
    motors: Mapping[str, Motor] | None = None,
) -> DesignSpace:
    """The default design space of ``joint`` in ``config`` with ``motor`` (bounds :data:`DEFAULT_BOUNDS`).

    ``motors`` extends the built-in catalogue (its motors win on a shared key); only the motors that differ
    from the built-in ones are kept in :attr:`DesignSpace.user_motors`.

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
        motor = get_motor(motor, motors).key  # the catalogue's key, however the caller spelled it
    except MotorError as exc:
        raise OptimiseError(f"motor: {exc}") from None
    bounds = DEFAULT_BOUNDS[(j.value, c.value)]
    params = tuple(Parameter(name=n, low=lo, high=hi, unit=_UNITS[n]) for n, (lo, hi) in bounds.items())
    unit = search_unit(j, c, motor, {p.name: 0.5 * (p.low + p.high) for p in params}, base=base)
    builtin = builtin_catalogue()
    user = tuple(m for k, m in sorted((motors or {}).items()) if builtin.get(k) != m)
    space = DesignSpace(joint=j, config=c, motor=motor, parameters=params, base=unit, user_motors=user)
    space.check()
    return space


def search_unit(joint: JointName | str, config: Config | str, motor: str, values: Mapping[str, float], *,
                base: LegDesign | None = None) -> JointDesign:
    """The unit a design space builds from ``values`` (its searched parameters: ``series_stiffness`` and
    ``reduction``, and those of the configuration); the others as every space fixes them on ``base`` (default:
    the built-in design): no parallel spring unless searched, ``base``'s engagement and limit angles, its
    hyperextension stop at the knee and none at the ankle."""
    j = JointName(joint)
    src = (base or default_design()).joint(j)
    return JointDesign(
        joint=j,
        config=Config(config),
        motor=motor,
        series_stiffness=values["series_stiffness"],
        reduction=values["reduction"],
        parallel_stiffness=values.get("parallel_stiffness", 0.0),
        engagement_angle=values.get("engagement_angle", src.engagement_angle),
        limit_stiffness=values.get("limit_stiffness", 0.0 if j is JointName.ANKLE else src.limit_stiffness),
        limit_angle=src.limit_angle,
    )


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
