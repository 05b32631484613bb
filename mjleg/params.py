"""Design parameters of the two joint actuation units, validated at construction.

Sign convention (used everywhere in mjleg, see ``docs/model.md``):

* joint angles are **knee flexion positive** and **ankle dorsiflexion positive** [rad];
* every torque is a generalised force along the positive joint angle [N·m], so the power delivered to a joint
  is ``tau * omega`` [W]; the gait's extensor/plantarflexor-positive moments are negated when loaded.

With that convention the paper's equations read (eq. 2 corrected, eqs. 5 and 10 as printed)::

    tau_ss  = K_s * (theta_mot / N_red - theta_j)                     # series spring, eq. 2
    theta_mot = N_red * (theta_j + tau_ss / K_s)                      # eq. 5
    tau_mot = I_mot * dd(theta_mot) + tau_ss / N_red                  # eq. 10 without efficiency
    tau_ps  = -K_p * (theta_j - theta_anchor - slack)  if positive    # parallel spring, eq. 3

Both parallel springs resist the positive direction (ankle dorsiflexion, knee flexion); the knee
hyperextension limit pushes towards flexion below ``limit_angle``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import tomllib
from collections.abc import Mapping
from enum import StrEnum
from importlib import resources
from pathlib import Path
from typing import Any

from mjleg.errors import DesignError

__all__ = [
    "Config",
    "JointName",
    "JointDesign",
    "LegDesign",
    "default_design",
    "default_design_record",
    "load_design",
    "check_range",
    "read_text_file",
    "BALL_SCREW_REDUCTION",
    "MOTOR_ALIASES",
    "motor_key",
]

#: Ball-screw/lever reduction of the paper's drivetrain (motor gearhead not included).
BALL_SCREW_REDUCTION = 150.0

#: The paper's motor names (and older spellings) → the built-in catalogue's keys. Accepted on input; every
#: design, result and output spells a motor by its catalogue key.
MOTOR_ALIASES = {"EC30-4p": "EC30_4p", "EC22-4p": "EC22_4p", "BP3274-4p": "FH3274_BP4",
                 "BP3274_4p": "FH3274_BP4"}


def motor_key(name: str) -> str:
    """The catalogue key of a motor name: a paper alias (``EC30-4p``) resolved, any other name as given."""
    return MOTOR_ALIASES.get(name, name) if isinstance(name, str) else name


class JointName(StrEnum):
    KNEE = "knee"
    ANKLE = "ankle"


class Config(StrEnum):
    """Actuation configuration of one joint."""

    #: series elastic actuator only (knee: plus the K_p2 hyperextension limit, the paper's SEA+FSS)
    SEA = "sea"
    FSS = "fss"  #: SEA plus a fixed-stiffness parallel spring engaging past theta_r (ankle only)
    LPS = "lps"  #: SEA plus the lockable parallel spring switched by the overcenter lock


ALLOWED_CONFIGS: dict[JointName, tuple[Config, ...]] = {
    JointName.KNEE: (Config.SEA, Config.LPS),
    JointName.ANKLE: (Config.SEA, Config.FSS, Config.LPS),
}


def check_range(
    name: str,
    value: float,
    *,
    low: float | None = None,
    high: float | None = None,
    low_inclusive: bool = True,
    high_inclusive: bool = True,
    error: type[Exception] = DesignError,
) -> float:
    """Return ``float(value)`` or raise ``error`` naming ``name`` and the allowed range."""
    if isinstance(value, bool):
        raise error(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise error(f"{name} must be a number, got {value!r}") from None
    lo_txt = "-inf" if low is None else f"{low:g}"
    hi_txt = "inf" if high is None else f"{high:g}"
    rng = f"{'[' if low_inclusive else '('}{lo_txt}, {hi_txt}{']' if high_inclusive else ')'}"
    if not math.isfinite(v):
        raise error(f"{name} must be finite, got {v!r} (allowed range {rng})")
    if low is not None and (v < low or (v == low and not low_inclusive)):
        raise error(f"{name} = {v:g} is out of range {rng}")
    if high is not None and (v > high or (v == high and not high_inclusive)):
        raise error(f"{name} = {v:g} is out of range {rng}")
    return v


#: Upper bounds of the counts a user gives (flags and configuration keys): far beyond any real run, low enough
#: that a typo (``swarm_size = 1e30``) is refused before any work instead of exhausting memory.
MAX_PARTICLES = 10_000
MAX_STEPS = 100_000
MAX_SEED = 2**32 - 1
MAX_WORKERS = 1024


def check_count(
    name: str, value: object, *, low: int, high: int | None = None, error: type[Exception] = DesignError
) -> int:
    """``value`` if an int (not a bool) in ``[low, high]``, else raise ``error`` naming ``name`` and range."""
    is_int = isinstance(value, int) and not isinstance(value, bool)
    if is_int and value >= low and (high is None or value <= high):
        return value
    allowed = f"≥ {low}" if high is None else f"in [{low}, {high}]"
    raise error(f"{name} must be an int {allowed}, got {value!r}")


def read_text_file(path: str | Path, *, what: str, error: type[Exception] = DesignError) -> str:
    """Read a UTF-8 file (a leading byte-order mark, as some editors write, is dropped), or raise ``error``
    naming the path and ``what`` it should have been."""
    from mjleg.reading import read_text

    return read_text(path, what=what, error=error)


@dataclasses.dataclass(frozen=True, kw_only=True)
class JointDesign:
    """Actuation unit of one joint.

    Attributes:
        joint: which joint this unit drives.
        config: ``sea``, ``fss`` (ankle only) or ``lps``.
        motor: motor catalogue key (see :mod:`mjleg.motors`); a paper alias such as ``EC30-4p`` is stored as
            its key (``EC30_4p``).
        series_stiffness: K_s, series spring stiffness at the joint [N·m/rad], > 0.
        reduction: N_red, total reduction motor shaft → joint (ball screw 150:1 × gearhead) [-], > 1.
        parallel_stiffness: K_p, parallel spring stiffness [N·m/rad], ≥ 0; ignored for ``sea``.
        engagement_angle: theta_r [rad]. FSS: the fixed angle past which the spring loads. LPS: the spring
            loads past max(lock angle, theta_r): theta_r beyond the lock angle is a slack, never a preload.
        limit_stiffness: K_p2, knee hyperextension stop stiffness [N·m/rad], ≥ 0 (knee only; 0 = no stop).
        limit_angle: angle below which the knee stop acts [rad] (knee only).
    """

    joint: JointName
    config: Config
    motor: str = "EC30_4p"
    series_stiffness: float
    reduction: float
    parallel_stiffness: float = 0.0
    engagement_angle: float = 0.0
    limit_stiffness: float = 0.0
    limit_angle: float = 0.0

    def __post_init__(self) -> None:
        try:
            joint = JointName(self.joint)
        except ValueError:
            raise DesignError(
                f"joint must be one of {[j.value for j in JointName]}, got {self.joint!r}"
            ) from None
        object.__setattr__(self, "joint", joint)
        try:
            config = Config(self.config)
        except ValueError:
            raise DesignError(
                f"{joint}.config must be one of {[c.value for c in ALLOWED_CONFIGS[joint]]}, "
                f"got {self.config!r}"
            ) from None
        if config not in ALLOWED_CONFIGS[joint]:
            raise DesignError(
                f"{joint}.config = {config.value!r} is not allowed; choose one of "
                f"{[c.value for c in ALLOWED_CONFIGS[joint]]}"
            )
        object.__setattr__(self, "config", config)
        if not isinstance(self.motor, str) or not self.motor:
            raise DesignError(f"{joint}.motor must be a motor name, got {self.motor!r}")
        object.__setattr__(self, "motor", motor_key(self.motor))
        p = f"{joint}."
        for field, kwargs in (
            ("series_stiffness", dict(low=1.0, high=1e6)),
            ("reduction", dict(low=1.0, high=1e5, low_inclusive=False)),
            ("parallel_stiffness", dict(low=0.0, high=1e6)),
            ("engagement_angle", dict(low=-math.pi / 2, high=math.pi / 2)),
            ("limit_stiffness", dict(low=0.0, high=1e6)),
            ("limit_angle", dict(low=-math.pi / 4, high=math.pi / 4)),
        ):
            object.__setattr__(self, field, check_range(p + field, getattr(self, field), **kwargs))
        if joint is JointName.ANKLE and self.limit_stiffness != 0.0:
            raise DesignError("ankle.limit_stiffness must be 0: the hyperextension stop is a knee feature")
        if config is not Config.SEA and self.parallel_stiffness == 0.0:
            raise DesignError(
                f"{p}parallel_stiffness must be > 0 for config {config.value!r} (range (0, 1e+06])"
            )

    @property
    def has_parallel_spring(self) -> bool:
        return self.config is not Config.SEA

    def replace(self, **changes: Any) -> JointDesign:
        """Return a copy with ``changes`` applied (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Every field by name, the enums as their values (the fields are scalars: no deep copy needed)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["joint"] = self.joint.value
        d["config"] = self.config.value
        return d


@dataclasses.dataclass(frozen=True, kw_only=True)
class LegDesign:
    """Knee and ankle actuation units of one prosthesis."""

    knee: JointDesign
    ankle: JointDesign

    def __post_init__(self) -> None:
        if self.knee.joint is not JointName.KNEE:
            raise DesignError(f"LegDesign.knee must be a knee unit, got joint={self.knee.joint.value!r}")
        if self.ankle.joint is not JointName.ANKLE:
            raise DesignError(f"LegDesign.ankle must be an ankle unit, got joint={self.ankle.joint.value!r}")

    def joint(self, name: JointName | str) -> JointDesign:
        return self.knee if JointName(name) is JointName.KNEE else self.ankle

    def replace_joint(self, unit: JointDesign) -> LegDesign:
        return dataclasses.replace(self, **{unit.joint.value: unit})

    def to_dict(self) -> dict[str, Any]:
        return {"knee": self.knee.to_dict(), "ankle": self.ankle.to_dict()}

    def describe(self) -> str:
        """One line naming every parameter (for error messages), e.g. ``knee: lps EC30_4p
        series_stiffness=1500 ...; ankle: ...``."""
        parts = []
        for unit in (self.knee, self.ankle):
            d = unit.to_dict()
            values = " ".join(f"{k}={v:.6g}" for k, v in d.items() if isinstance(v, float))
            parts.append(f"{unit.joint.value}: {unit.config.value} {unit.motor} {values}")
        return "; ".join(parts)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "design") -> LegDesign:
        """Build from ``{"knee": {...}, "ankle": {...}}``; unknown keys are refused, missing joints default.
        """
        unknown = set(data) - {"knee", "ankle"}
        if unknown:
            raise DesignError(f"{source}: unknown section(s) {sorted(unknown)}; allowed: ['ankle', 'knee']")
        base = default_design()
        units = {}
        fields = {f.name for f in dataclasses.fields(JointDesign)} - {"joint"}
        for name in ("knee", "ankle"):
            section = data.get(name)
            if section is None:
                units[name] = base.joint(name)
                continue
            if not isinstance(section, Mapping):
                raise DesignError(f"{source}: [{name}] must be a table of parameters")
            section = dict(section)
            joint_key = section.pop("joint", name)
            if joint_key != name:
                raise DesignError(f"{source}: [{name}] has joint = {joint_key!r}; it must be {name!r}")
            bad = set(section) - fields
            if bad:
                raise DesignError(
                    f"{source}: [{name}] has unknown key(s) {sorted(bad)}; allowed: {sorted(fields)}"
                )
            defaults = base.joint(name)
            if "config" in section and section["config"] != defaults.config.value:
                # A new configuration starts from neutral spring values, not the default unit's.
                defaults = defaults.replace(
                    config=section["config"], parallel_stiffness=section.get("parallel_stiffness", 1.0)
                )
            units[name] = defaults.replace(**section)
        return cls(knee=units["knee"], ankle=units["ankle"])


#: Package-data file of the default design (an optimised design with its provenance, see ``docs/model.md``).
DEFAULT_DESIGN_FILE = "data/default_design.toml"


@functools.cache
def default_design_record() -> dict[str, Any]:
    """The parsed default-design file: ``design`` (knee/ankle tables), ``provenance`` (command, seed, mjleg
    version, objective, limits, date) and ``replay`` (the energies per stride its replay gave)."""
    text = resources.files("mjleg").joinpath(DEFAULT_DESIGN_FILE).read_text(encoding="utf-8")
    return tomllib.loads(text)


@functools.cache
def default_design() -> LegDesign:
    """The default replay design: an optimised LPS+SEA design at both joints with the EC30-4p motor.

    Loaded from the package's ``mjleg/data/default_design.toml``, which records how it was found
    (the optimiser command, seed, mjleg version, objective and date) and the electrical energy per stride
    its replay gives; it is feasible under the paper's limits on the embedded gait
    (``tests/test_default_design.py``). The earlier hand-tuned design is kept as an example in
    ``examples/hand-tuned-lps.toml``.
    """
    tables = default_design_record()["design"]
    units = {}
    for name in ("knee", "ankle"):
        section = dict(tables[name])
        section.pop("joint", None)
        units[name] = JointDesign(joint=JointName(name), **section)
    return LegDesign(knee=units["knee"], ankle=units["ankle"])


def design_tables(data: Mapping[str, Any], source: str) -> dict[str, Any]:
    """The ``knee`` and ``ankle`` tables of ``data`` (a design file, or a configuration or result holding
    one).

    Raises:
        DesignError: ``data`` has neither table (naming ``source``).
    """
    tables = {j: data[j] for j in ("knee", "ankle") if j in data}
    if not tables:
        raise DesignError(f"{source}: holds no design (no [knee] or [ankle] table); give at least one joint "
                          "(examples/design.toml lists every field)")
    return tables


def load_design(path: str | Path) -> LegDesign:
    """Load a design from a TOML or JSON file with ``[knee]`` and/or ``[ankle]`` tables (SI units, radians;
    a joint or field the file does not give is the built-in design's). A file with neither table is refused.
    The command line reads any mjleg result as a design (:mod:`mjleg.config.held_design`)."""

    p = Path(path)
    text = read_text_file(p, what="design file")
    from mjleg.reading import parse_json, parse_toml

    data = (parse_json if p.suffix.lower() == ".json" else parse_toml)(text, source=str(p), error=DesignError)
    if not isinstance(data, Mapping):
        raise DesignError(
            f"{p}: expected an object with 'knee' and 'ankle' tables, got {type(data).__name__}")
    if "design" in data and isinstance(data["design"], Mapping):  # an optimiser result file
        data = data["design"]
    design_tables(data, str(p))
    try:
        return LegDesign.from_dict(data, source=str(p))
    except DesignError as exc:
        msg = str(exc)
        raise DesignError(msg if msg.startswith(str(p)) else f"{p}: {msg}") from None
