"""Motor catalogue: validated datasheet constants of the brushless DC motors (SI units).

The built-in catalogue ``mjleg/data/motors.toml`` holds the paper's three motors (Table I) with every figure's
source (see ``mjleg/data/motors-sources.md``; estimates are marked ESTIMATE there). Users add motors from
their own TOML file with the same keys.
"""

from __future__ import annotations

import dataclasses
import json
import re
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from mjleg.errors import MotorError
from mjleg.params import MOTOR_ALIASES, check_range, motor_key, read_text_file
from mjleg.reading import parse_toml

__all__ = ["Motor", "load_catalogue", "builtin_catalogue", "get_motor", "extend_catalogue", "user_catalogue",
           "motor_key", "TABLE_I", "MOTOR_DATA", "DEFAULT_MOTOR_DATA", "table1_catalogue", "paper_motors",
           "base_catalogue", "run_catalogue", "paper_name"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class Motor:
    """Datasheet constants of one motor. Units are in the field names.

    Optional figures default to 0 ("not given"): ``inductance_H`` (terminal inductance, phase to phase) and
    ``viscous_friction_Nm_s_per_rad`` (dynamic friction). ``resistance_reference_temperature_C`` is the
    temperature the datasheet resistance refers to (maxon 25 °C, FAULHABER 22 °C).
    """

    key: str
    name: str
    rated_power_W: float
    nominal_torque_Nm: float
    torque_constant_Nm_per_A: float
    resistance_ohm: float
    rotor_inertia_kg_m2: float
    mass_kg: float
    max_speed_rad_s: float
    thermal_resistance_winding_housing_K_per_W: float
    thermal_resistance_housing_ambient_K_per_W: float
    thermal_time_constant_winding_s: float
    thermal_time_constant_motor_s: float
    max_winding_temperature_C: float
    max_efficiency: float
    source: str = ""
    inductance_H: float = 0.0
    viscous_friction_Nm_s_per_rad: float = 0.0
    resistance_reference_temperature_C: float = 25.0

    def __post_init__(self) -> None:
        p = f"motor {self.key!r}: "
        for f in ("name", "source"):
            if not isinstance(getattr(self, f), str):
                raise MotorError(f"{p}{f} must be a string, got {getattr(self, f)!r}")
        positive = (
            "rated_power_W",
            "nominal_torque_Nm",
            "torque_constant_Nm_per_A",
            "resistance_ohm",
            "rotor_inertia_kg_m2",
            "mass_kg",
            "max_speed_rad_s",
            "thermal_resistance_winding_housing_K_per_W",
            "thermal_resistance_housing_ambient_K_per_W",
            "thermal_time_constant_winding_s",
            "thermal_time_constant_motor_s",
        )
        for f in positive:
            object.__setattr__(
                self, f, check_range(p + f, getattr(self, f), low=0.0, low_inclusive=False, error=MotorError)
            )
        for f in ("inductance_H", "viscous_friction_Nm_s_per_rad"):
            object.__setattr__(self, f, check_range(p + f, getattr(self, f), low=0.0, error=MotorError))
        object.__setattr__(
            self,
            "resistance_reference_temperature_C",
            check_range(p + "resistance_reference_temperature_C", self.resistance_reference_temperature_C,
                        low=-50.0, high=100.0, error=MotorError),
        )
        object.__setattr__(
            self,
            "max_winding_temperature_C",
            check_range(p + "max_winding_temperature_C", self.max_winding_temperature_C, low=40.0, high=400.0,
                        error=MotorError),
        )
        object.__setattr__(
            self,
            "max_efficiency",
            check_range(p + "max_efficiency", self.max_efficiency, low=0.0, high=1.0, low_inclusive=False,
                        error=MotorError),
        )

    @property
    def thermal_capacitance_winding_J_per_K(self) -> float:
        return self.thermal_time_constant_winding_s / self.thermal_resistance_winding_housing_K_per_W

    @property
    def thermal_capacitance_housing_J_per_K(self) -> float:
        return self.thermal_time_constant_motor_s / self.thermal_resistance_housing_ambient_K_per_W


_FIELDS = {f.name for f in dataclasses.fields(Motor)} - {"key"}
_REQUIRED = {f.name for f in dataclasses.fields(Motor) if f.default is dataclasses.MISSING} - {"key"}


def _table_name(key: str) -> str:
    """``[motors.<key>]`` as the file spells it: a bare key as is, any other quoted with its escapes (a key
    holding a newline or a quote must not break the one-line message)."""
    return f"[motors.{key}]" if re.fullmatch(r"[A-Za-z0-9_-]+", key) else f"[motors.{json.dumps(key)}]"


def _motor_from_table(key: str, table: Mapping[str, Any], source: str) -> Motor:
    name = _table_name(key)
    if not isinstance(table, Mapping):
        raise MotorError(f"{source}: {name} must be a table")
    unknown = set(table) - _FIELDS
    if unknown:
        raise MotorError(f"{source}: {name} has unknown key(s) {sorted(unknown)}")
    missing = _REQUIRED - set(table)
    if missing:
        raise MotorError(f"{source}: {name} is missing field(s) {sorted(missing)}")
    try:
        return Motor(key=key, **dict(table))
    except MotorError as exc:
        raise MotorError(f"{source}: {exc}") from None


def load_catalogue(path: str | Path | None = None) -> dict[str, Motor]:
    """Read a motor TOML file (``[motors.<key>]`` tables); ``None`` reads the built-in catalogue."""
    if path is None:
        text = resources.files("mjleg").joinpath("data/motors.toml").read_text(encoding="utf-8")
        source = "built-in motors.toml"
    else:
        text = read_text_file(path, what="motor file", error=MotorError)
        source = str(Path(path))
    data = parse_toml(text, source=source, error=MotorError)
    tables = data.get("motors")
    if not isinstance(tables, Mapping) or not tables:
        raise MotorError(f"{source}: no [motors.<name>] tables found")
    return {key: _motor_from_table(key, table, source) for key, table in tables.items()}


_BUILTIN: dict[str, Motor] | None = None


def builtin_catalogue() -> dict[str, Motor]:
    global _BUILTIN
    if _BUILTIN is None:
        _BUILTIN = load_catalogue()
    return dict(_BUILTIN)


def extend_catalogue(
    extra: Mapping[str, Motor] | None, *, override: bool = False, source: str = "user motors",
    base: Mapping[str, Motor] | None = None,
) -> dict[str, Motor]:
    """``base`` (default: the built-in catalogue) plus ``extra``.

    Args:
        extra: user motors by key (``None`` or empty: the built-in catalogue alone).
        override: let a user motor replace a built-in motor of the same key (or paper alias); otherwise a
            name clash is refused.
        source: named in the clash message (e.g. the motor file).
        base: the catalogue extended (e.g. :func:`base_catalogue`); ``None``: the built-in one.

    Raises:
        MotorError: a user motor's key clashes with a built-in motor and ``override`` is false.
    """
    cat = builtin_catalogue() if base is None else dict(base)
    for key, motor in (extra or {}).items():
        if not isinstance(motor, Motor):
            raise MotorError(f"{source}: motor {key!r} must be a Motor, got {type(motor).__name__}")
        clash = motor_key(key)
        if clash in cat and cat[clash] != motor and not override:
            raise MotorError(
                f"{source}: motor {key!r} clashes with the built-in motor {clash!r}; rename it, or override "
                "explicitly (--override-motors, [motors] override = true, override=True)"
            )
        cat[clash] = motor
    return cat


def user_catalogue(path: str | Path | None, *, override: bool = False) -> dict[str, Motor]:
    """The built-in catalogue (the datasheets' figures) extended by the motor file ``path`` (``None``: the
    built-in one alone): :func:`run_catalogue` with ``datasheet`` data."""
    return run_catalogue("datasheet", path, override=override)


#: The paper's Table I (rated power [W], nominal torque [N·m], torque constant [N·m/A], resistance [ohm],
#: rotor inertia [kg m^2], mass [kg]) of its three motors, by catalogue key.
TABLE_I: dict[str, dict[str, float]] = {
    "EC30_4p": {"rated_power_W": 200.0, "nominal_torque_Nm": 0.0946, "torque_constant_Nm_per_A": 0.0135,
                "resistance_ohm": 0.102, "rotor_inertia_kg_m2": 3.33e-6, "mass_kg": 0.300},
    "EC22_4p": {"rated_power_W": 120.0, "nominal_torque_Nm": 0.0539, "torque_constant_Nm_per_A": 0.0102,
                "resistance_ohm": 0.209, "rotor_inertia_kg_m2": 8.91e-7, "mass_kg": 0.175},
    "FH3274_BP4": {"rated_power_W": 150.0, "nominal_torque_Nm": 0.1112, "torque_constant_Nm_per_A": 0.0284,
                   "resistance_ohm": 0.250, "rotor_inertia_kg_m2": 4.8e-6, "mass_kg": 0.320},
}
#: Sources of the paper's three motors: ``table1`` (the paper's Table I values, the rest from the datasheets)
#: or ``datasheet`` (the built-in catalogue as transcribed from the manufacturers' datasheets).
MOTOR_DATA: tuple[str, ...] = ("table1", "datasheet")


def table1_catalogue() -> dict[str, Motor]:
    """The paper's three motors with the six figures of its Table I (:data:`TABLE_I`); speed, thermal and
    efficiency figures stay those of the built-in (datasheet) catalogue, which Table I does not give."""
    cat = builtin_catalogue()
    return {key: dataclasses.replace(cat[key], **values,
                                     source=f"paper Table I; other figures: {cat[key].source}")
            for key, values in TABLE_I.items()}


def paper_motors(source: str) -> dict[str, Motor]:
    """The paper's three motors from ``source`` (:data:`MOTOR_DATA`): Table I or the datasheets.

    Raises:
        MotorError: ``source`` is not one of :data:`MOTOR_DATA`.
    """
    if source == "table1":
        return table1_catalogue()
    if source == "datasheet":
        return {key: builtin_catalogue()[key] for key in TABLE_I}
    raise MotorError(f"motor data {source!r}: must be one of {list(MOTOR_DATA)}")


#: The motor data every command uses unless told otherwise (``[motors] data``, ``--motor-data``): the
#: paper's Table I, so that a replay, an optimisation and the study of one design give one number.
DEFAULT_MOTOR_DATA = "table1"


def base_catalogue(data: str = DEFAULT_MOTOR_DATA) -> dict[str, Motor]:
    """The built-in catalogue with the paper's three motors from ``data`` (:data:`MOTOR_DATA`)."""
    return {**builtin_catalogue(), **paper_motors(data)}


def run_catalogue(
    data: str = DEFAULT_MOTOR_DATA, path: str | Path | None = None, *, override: bool = False
) -> dict[str, Motor]:
    """The catalogue a run uses: :func:`base_catalogue` of ``data`` extended by the motor file ``path``
    (``None``: none); ``override`` lets the file replace a motor of the same key."""
    if path is None:
        return base_catalogue(data)
    extra = load_catalogue(path)
    return extend_catalogue(extra, override=override, source=str(path), base=base_catalogue(data))


def paper_name(key: str) -> str:
    """The name the paper gives one of its motors (``FH3274_BP4`` → ``BP3274-4p``), for figure titles; any
    other motor's key as it is."""
    return next((name for name, k in MOTOR_ALIASES.items() if k == key), key)


def get_motor(name: str, catalogue: Mapping[str, Motor] | None = None) -> Motor:
    """Look a motor up by key (or one of the paper's names, e.g. ``EC30-4p``).

    ``catalogue`` *extends* the built-in catalogue (its motors win on a shared key); ``None`` looks in the
    built-in catalogue only.
    """
    cat = builtin_catalogue() if catalogue is None else {**builtin_catalogue(), **catalogue}
    key = motor_key(name)
    if key not in cat:
        raise MotorError(f"unknown motor {name!r}; known motors: {sorted(cat)}")
    return cat[key]


