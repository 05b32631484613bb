"""The run configuration: one TOML file holding every option a run depends on.

A configuration is parsed at the edge into frozen dataclasses, one per section (:data:`SECTIONS`); unknown
sections and keys are refused with the allowed ones listed, and every value is validated by its section's
dataclass, naming ``[section] key`` and the file. :meth:`RunConfig.to_dict` gives the fully resolved
configuration that every result JSON embeds under ``"configuration"``; :func:`load_config` reads it back from
a TOML file, a JSON configuration or any result JSON, so a run can be repeated from its output alone.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import math
import platform
import textwrap
from collections.abc import Mapping
from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as distribution_version
from pathlib import Path
from typing import Any

from mjleg import __version__
from mjleg.config.docs import KEY_DOCS, SECTION_DOCS
from mjleg.config.restore import Restored
from mjleg.config.sections import (
    SECTIONS,
    GaitSection,
    LimitsSection,
    MotorsSection,
    OptimiseSection,
    RolloutSection,
)
from mjleg.datasets import source_file
from mjleg.electrical.drivetrain import DrivetrainOptions
from mjleg.electrical.motor import MotorModelOptions
from mjleg.electrical.options import ElectricalOptions
from mjleg.electrical.supply import SupplyOptions
from mjleg.electrical.thermal import ThermalOptions
from mjleg.errors import ConfigError, MjlegError
from mjleg.identity import code_identity
from mjleg.motors import Motor, run_catalogue
from mjleg.params import LegDesign, default_design, read_text_file
from mjleg.reading import parse_json, parse_toml

__all__ = [
    "RunConfig",
    "SECTIONS",
    "COMMANDS",
    "load_config",
    "config_from_mapping",
    "render_toml",
    "template",
    "versions",
    "provenance",
]

#: Commands a configuration can be resolved for.
COMMANDS: tuple[str, ...] = ("replay", "check-lock", "optimize", "study", "study-quick")
#: Keys of a result JSON that hold the configuration and the versions.
CONFIG_KEY, VERSIONS_KEY = "configuration", "versions"

_STUDY_STEPS = ((("rms_torque", 1.2),), (("rms_torque", 1.4),))
_QUICK_STEPS = ((("rms_torque", 1.4),),)
_DEFAULTS: dict[str, dict[str, Any]] = {  # the "command's default" of the None fields
    "replay": {"timestep": 1e-3, "kinematics": "tabulated"},
    "check-lock": {"timestep": 1e-3, "kinematics": "segments"},
    "optimize": {"timestep": 1e-3, "swarm_size": 40, "iterations": 100, "relax_if_infeasible": (),
                 "kinematics": "tabulated"},
    "study": {"timestep": 1e-3, "swarm_size": 40, "iterations": 100, "relax_if_infeasible": _STUDY_STEPS,
              "kinematics": "tabulated"},
    "study-quick": {"timestep": 2e-3, "swarm_size": 6, "iterations": 4, "relax_if_infeasible": _QUICK_STEPS,
                    "kinematics": "tabulated"},
}
_PLAIN = ("gait", "drivetrain", "motor_model", "thermal", "supply", "limits", "rollout", "optimise", "motors")


@dataclasses.dataclass(frozen=True, kw_only=True)
class RunConfig:
    """Every option of a run, one field per section (see ``docs/configuration.md``).

    Attributes:
        gait: ``[gait]``; design: ``[knee]`` and ``[ankle]``; drivetrain, motor_model, thermal, supply: the
        electrical stages' options; limits, rollout, optimise, motors: as their sections.
        source: where the configuration came from (not part of the configuration).
        design_from_builtin: joints or ``joint.field`` names the file did not give, taken from the built-in
            design (not part of the configuration; results record it as ``design_from_builtin``).
        design_refusal: why the file's design cannot be used (a result holding several designs and no
            ``#`` selector: the message says how to choose one), ``None`` if it can.
        restored: the result this configuration was restored from (:mod:`mjleg.config.restore`), ``None``
            for a configuration file or the defaults (not part of the configuration).
    """

    gait: GaitSection = dataclasses.field(default_factory=GaitSection)
    design: LegDesign = dataclasses.field(default_factory=default_design)
    drivetrain: DrivetrainOptions = dataclasses.field(default_factory=DrivetrainOptions)
    motor_model: MotorModelOptions = dataclasses.field(default_factory=MotorModelOptions)
    thermal: ThermalOptions = dataclasses.field(default_factory=ThermalOptions)
    supply: SupplyOptions = dataclasses.field(default_factory=SupplyOptions)
    limits: LimitsSection = dataclasses.field(default_factory=LimitsSection)
    rollout: RolloutSection = dataclasses.field(default_factory=RolloutSection)
    optimise: OptimiseSection = dataclasses.field(default_factory=OptimiseSection)
    motors: MotorsSection = dataclasses.field(default_factory=MotorsSection)
    source: str = dataclasses.field(default="defaults", compare=False)
    design_from_builtin: tuple[str, ...] = dataclasses.field(default=(), compare=False)
    design_refusal: str | None = dataclasses.field(default=None, compare=False)
    restored: Restored | None = dataclasses.field(default=None, compare=False)

    # ------------------------------------------------------------------ derived objects for the lower layers
    def electrical_options(self) -> ElectricalOptions:
        return ElectricalOptions(
            drivetrain=self.drivetrain, motor_model=self.motor_model, thermal=self.thermal, supply=self.supply
        )

    def catalogue(self) -> dict[str, Motor]:
        """The run's motors: the built-in catalogue with the paper's motors from ``[motors] data``, extended
        by the ``[motors] file`` (:func:`mjleg.motors.run_catalogue`)."""
        return run_catalogue(self.motors.data, self.motors.file, override=self.motors.override)

    def rollout_settings(self) -> Any:  # noqa: ANN401 - mjleg.sim.rollout.RolloutSettings
        from mjleg.sim.rollout import RolloutSettings

        r = self.rollout
        return RolloutSettings(
            smoothing_window=r.smoothing_window,
            periodic_tolerance=r.periodic_tolerance,
            max_strides=r.max_strides,
            settle_time=r.settle_time,
        )

    def load_gait(self) -> Any:  # noqa: ANN401 - mjleg.sim.gait.Gait
        from mjleg.datasets import open_gait_source
        from mjleg.sim.kinematics import load_stride

        g = self.gait
        return load_stride(
            open_gait_source(g.file),
            kinematics=g.kinematics or "tabulated",
            torques=g.torques,
            subject_mass_kg=g.subject_mass_kg,
            period_s=g.period_s,
            data_mass_kg=g.data_mass_kg,
            cutoff_hz=g.cutoff_hz,
            derivative=g.derivative,
            closure_fraction=g.closure_fraction,
        )

    def limit_set(self) -> Any:  # noqa: ANN401 - mjleg.electrical.feasibility.LimitSet
        """The validated :class:`~mjleg.electrical.feasibility.LimitSet` of ``[limits]`` at the supply's bus
        voltage."""
        from mjleg.electrical.feasibility import limit_set

        return limit_set(
            self.limits.set, relax=self.limits.relax(), supply_voltage=self.supply.battery_voltage_V
        )

    # ------------------------------------------------------------------------------------------ changing it
    def with_values(self, section: str, **changes: Any) -> RunConfig:
        """A copy with ``changes`` applied to ``section`` (validated again; knee/ankle: design fields)."""
        if section not in SECTIONS:
            raise ConfigError(f"unknown section [{section}]; allowed: {sorted(SECTIONS)}")
        if not changes:
            return self
        if section in ("knee", "ankle"):
            data = _design_dict(self.design)
            data[section] = {**data[section], **changes}
            return dataclasses.replace(self, design=_design(data, self.source))
        current = getattr(self, section)
        _check_keys(section, changes, self.source)
        try:
            return dataclasses.replace(self, **{section: dataclasses.replace(current, **changes)})
        except MjlegError as exc:
            raise ConfigError(_named(section, exc, self.source)) from None

    def with_design(self, design: LegDesign) -> RunConfig:
        return dataclasses.replace(self, design=design)

    def resolved(self, command: str) -> RunConfig:
        """The configuration with the command's defaults filled in (``command`` one of :data:`COMMANDS`)."""
        if command not in _DEFAULTS:
            raise ConfigError(f"unknown command {command!r}; expected one of {list(_DEFAULTS)}")
        d = _DEFAULTS[command]
        out = self
        if self.rollout.timestep is None:
            out = out.with_values("rollout", timestep=d["timestep"])
        if self.gait.kinematics is None:
            out = out.with_values("gait", kinematics=d["kinematics"])
        opt = {
            k: d[k]
            for k in ("swarm_size", "iterations", "relax_if_infeasible")
            if k in d and getattr(self.optimise, k) is None
        }
        return out.with_values("optimise", **opt)

    # ---------------------------------------------------------------------------------------------- output
    def to_dict(self) -> dict[str, Any]:
        """The configuration as ``{section: {key: value}}`` (JSON and TOML compatible; a ``None`` is left out,
        except ``cutoff_hz``, written 0 = no filter)."""
        out: dict[str, Any] = {}
        for name in SECTIONS:
            if name in ("knee", "ankle"):
                out[name] = _design_dict(self.design)[name]
                continue
            section = getattr(self, name)
            table = {}
            for f in dataclasses.fields(section):
                v = getattr(section, f.name)
                if name == "gait" and f.name == "cutoff_hz" and v is None:
                    v = 0.0
                if v is None:
                    continue
                table[f.name] = _plain(name, f.name, v)
            out[name] = table
        return out

    def fingerprint(self) -> str:
        """Short hash of :meth:`to_dict` (same configuration, same hash)."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()[:16]


def _plain(section: str, key: str, v: Any) -> Any:
    if section == "optimise" and key == "bounds":
        return {name: [low, high] for name, low, high in v}
    if section == "optimise" and key == "relax_if_infeasible":
        return [dict(step) for step in v]
    if isinstance(v, tuple):
        return list(v)
    if hasattr(v, "value") and isinstance(v, str):  # StrEnum
        return str(v.value)
    return v


def _design_dict(design: LegDesign) -> dict[str, dict[str, Any]]:
    out = design.to_dict()
    for table in out.values():
        table.pop("joint", None)
    return out


def _design(data: Mapping[str, Any], source: str) -> LegDesign:
    try:
        return LegDesign.from_dict(data, source=source)
    except MjlegError as exc:
        raise ConfigError(str(exc)) from None


def _named(section: str, exc: Exception, source: str) -> str:
    msg = str(exc)
    if not msg.startswith(f"[{section}]"):
        msg = f"[{section}] {msg}"
    return msg if source == "defaults" or msg.startswith(source) else f"{source}: {msg}"


def _check_keys(section: str, table: Mapping[str, Any], source: str) -> None:
    allowed = [f.name for f in dataclasses.fields(SECTIONS[section])]
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise ConfigError(f"{source}: [{section}] has unknown key(s) {unknown}; allowed: {sorted(allowed)}")


def _relative_file(value: Any, base_dir: Path | None, *, gait: bool = False) -> Any:  # noqa: ANN401
    """A relative ``file`` taken from ``base_dir`` (a gait source's selector kept)."""
    if isinstance(value, str) and value and base_dir is not None and not Path(value).is_absolute():
        if gait:
            from mjleg.datasets import resolve_source

            return resolve_source(value, base_dir)
        return str((base_dir / value).resolve())
    return value


def _section_values(section: str, table: Mapping[str, Any], source: str) -> dict[str, Any]:
    """TOML/JSON values → dataclass field values (lists → tuples, bounds and relaxation tables → pairs)."""
    out = dict(table)
    if section == "optimise":
        if "bounds" in out:
            b = out["bounds"]
            if not isinstance(b, Mapping):
                raise ConfigError(
                    f"{source}: [optimise] bounds must be a table name = [low, high], got {b!r}"
                )
            items = []
            for k, v in b.items():
                if not isinstance(v, list | tuple) or len(v) != 2:
                    raise ConfigError(f"{source}: [optimise] bounds.{k} must be [low, high], got {v!r}")
                items.append((k, v[0], v[1]))
            out["bounds"] = tuple(items)
        if "relax_if_infeasible" in out:
            steps = out["relax_if_infeasible"]
            if not isinstance(steps, list | tuple) or not all(isinstance(s, Mapping) for s in steps):
                raise ConfigError(
                    f"{source}: [optimise] relax_if_infeasible must be a list of tables "
                    f"{{constraint = factor}}, got {steps!r}"
                )
            out["relax_if_infeasible"] = tuple(tuple(s.items()) for s in steps)
        if "study_motors" in out and isinstance(out["study_motors"], list):
            out["study_motors"] = tuple(out["study_motors"])
    return out


def config_from_mapping(
    data: Mapping[str, Any], *, source: str = "configuration", base_dir: Path | None = None
) -> RunConfig:
    """Build a :class:`RunConfig` from ``{section: {key: value}}``; missing sections and keys take defaults.

    Args:
        data: the parsed file.
        source: named in every error message (the file path).
        base_dir: directory relative ``file`` paths are taken from (``None``: as given).

    Raises:
        ConfigError: unknown section or key (the allowed ones listed), a section that is not a table, or a
            value of the wrong type or out of range (named ``[section] key``).
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: a configuration is a set of [section] tables")
    unknown = sorted(set(data) - set(SECTIONS))
    if unknown:
        raise ConfigError(f"{source}: unknown section(s) {unknown}; allowed: {sorted(SECTIONS)}")
    for name, table in data.items():
        if not isinstance(table, Mapping):
            raise ConfigError(f"{source}: [{name}] must be a table of keys, got {table!r}")
    kwargs: dict[str, Any] = {"source": source}
    for name in _PLAIN:
        table = dict(data.get(name, {}))
        _check_keys(name, table, source)
        if "file" in table:
            table["file"] = _relative_file(table["file"], base_dir, gait=name == "gait")
        try:
            kwargs[name] = SECTIONS[name](**_section_values(name, table, source))
        except (MjlegError, TypeError, ValueError) as exc:
            raise ConfigError(_named(name, exc, source)) from None
    design = {k: data[k] for k in ("knee", "ankle") if k in data}
    kwargs["design"] = _design(design, source) if design else default_design()
    return RunConfig(**kwargs)


def load_config(path: str | Path) -> RunConfig:
    """Read a configuration: a TOML file, a JSON configuration, or any mjleg result (replay, check-lock,
    optimize, pareto, study, sweep; its ``"configuration"``), which brings the design it holds: an optimize
    result its optimum, a study, sweep or Pareto file the design its ``#`` selector names
    (:mod:`mjleg.config.held_design`). Without the selector such a file's configuration is read and
    :attr:`RunConfig.design_refusal` says how to choose its design.

    Raises:
        ConfigError: unreadable, empty or malformed file, a JSON file that is neither an mjleg result nor a
            configuration, or any error of :func:`config_from_mapping`.
    """
    from mjleg.config.held_design import (
        SeveralDesignsError,
        design_from_builtin,
        is_result,
        read_design,
        split_selector,
    )

    p, selector = split_selector(path)
    suffix = p.suffix.lower()
    source = str(path)
    if selector is None and not p.is_dir() and suffix not in (".json", ".csv", ".parquet"):
        text = read_text_file(p, what="configuration file", error=ConfigError)
        data = parse_toml(text, source=str(p), error=ConfigError)
        if not data:
            raise ConfigError(f"{p}: the file is empty (no [section] table); mjleg config init writes a "
                              "configuration to start from")
        cfg = config_from_mapping(data, source=source, base_dir=p.resolve().parent)
        return dataclasses.replace(cfg, design_from_builtin=design_from_builtin(data))
    if selector is None and suffix == ".json" and p.is_file():
        text = read_text_file(p, what="configuration file", error=ConfigError)
        data = parse_json(text, source=str(p), error=ConfigError)
        if isinstance(data, Mapping) and not is_result(data):  # a JSON configuration
            if not set(data) <= set(SECTIONS):
                raise ConfigError(f"{p}: a JSON file without a {CONFIG_KEY!r} key (not an mjleg result, nor "
                                  "a configuration)")
            cfg = config_from_mapping(data, source=source, base_dir=p.resolve().parent)
            return dataclasses.replace(cfg, design_from_builtin=design_from_builtin(data))
    try:
        held = read_design(path)
    except SeveralDesignsError as exc:
        cfg = config_from_mapping(exc.configuration, source=source, base_dir=p.resolve().parent)
        return dataclasses.replace(cfg, design_refusal=str(exc))
    return config_from_held(held, path)


def config_from_held(held: Any, path: str | Path) -> RunConfig:  # noqa: ANN401 - held_design.HeldDesign
    """The configuration the file ``path`` (with its ``#`` selector) brings, read as ``held``
    (:func:`mjleg.config.held_design.read_design`): its configuration and design, and, for a result, the
    limit set and relaxation its verdicts were judged by, marked :class:`~mjleg.config.restore.Restored`."""
    from mjleg.config.held_design import split_selector

    base_dir = split_selector(path)[0].resolve().parent
    cfg = config_from_mapping(held.configuration or {}, source=str(path), base_dir=base_dir)
    cfg = dataclasses.replace(cfg.with_design(held.design), design_from_builtin=held.from_builtin)
    return _restored(cfg, held)


def _restored(cfg: RunConfig, held: Any) -> RunConfig:  # noqa: ANN401 - held_design.HeldDesign
    """``cfg`` read from a result, with the limit set and relaxation its verdicts were judged by (a study
    case's own relaxation, say) and marked :class:`~mjleg.config.restore.Restored`."""
    if held.kind in ("design", "configuration"):
        return cfg
    if held.limits is not None:
        cfg = cfg.with_values("limits", set=held.limits)
    if held.relax:
        cfg = cfg.with_values("limits", **held.relax)
    restored = Restored(source=held.source, kind=held.kind, configuration=cfg.to_dict(),
                        inputs=dict(held.inputs), code=held.code)
    return dataclasses.replace(cfg, restored=restored)


# ------------------------------------------------------------------------------------------------- writing
def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ConfigError(f"cannot write the non-finite value {v!r} to TOML")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return (
            "{ " + ", ".join(f"{json.dumps(str(k))} = {_toml_value(x)}" for k, x in v.items()) + " }"
            if v
            else "{}"
        )
    raise ConfigError(f"cannot write {v!r} to TOML")


def render_toml(config: RunConfig, *, comments: bool = True) -> str:
    """The configuration as TOML; with ``comments``, every key's unit and range as a comment, and keys whose
    value is "leave out" (``None``) written commented out."""
    data = config.to_dict()
    lines = []
    if comments:
        lines += [
            "# mjleg run configuration (mjleg config init). SI units; angles in rad.",
            "# Use with --config FILE on replay, check-lock, optimize and study; command-line flags",
            "# override it. Reference: docs/configuration.md.",
            "",
        ]
    for name in SECTIONS:
        if comments:
            lines += textwrap.wrap(SECTION_DOCS[name], width=108, initial_indent="# ", subsequent_indent="# ")
        lines.append(f"[{name}]")
        table = data[name]
        keys = [*KEY_DOCS[name], *(k for k in table if k not in KEY_DOCS[name])] if comments else list(table)
        for key in keys:
            if key in table:
                text = f"{key} = {_toml_value(table[key])}"
            else:
                text = f"# {key} = "
            if comments and key in KEY_DOCS[name]:
                lines += textwrap.wrap(
                    f"{key}: {KEY_DOCS[name][key]}", width=108, initial_indent="# ", subsequent_indent="#   "
                )
            lines.append(text)
        lines.append("")
    return "\n".join(lines)


def template() -> str:
    """The commented default configuration (``mjleg config init``)."""
    return render_toml(RunConfig())


def versions() -> dict[str, str]:
    """Versions of mjleg, Python and the libraries results depend on."""
    import mujoco
    import numpy
    import scipy

    out = {
        "mjleg": __version__,
        "mjleg_code": code_identity().digest,
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
    }
    # the distribution's metadata, not ``import pyswarms``: its import configures the root logger and
    # creates ``report.log`` in the user's working directory
    with contextlib.suppress(PackageNotFoundError):  # pragma: no cover - a core dependency
        out["pyswarms"] = distribution_version("pyswarms")
    return out


def provenance(config: RunConfig) -> dict[str, Any]:
    """``{"configuration": ..., "versions": ..., "motor_data": ...}`` for a result JSON (plus the input
    files' SHA-256): ``motor_data`` repeats ``configuration.motors.data`` at the top, where every result kind
    has it."""
    out: dict[str, Any] = {CONFIG_KEY: config.to_dict(), VERSIONS_KEY: versions(),
                           "motor_data": config.motors.data}
    if config.design_from_builtin:
        out["design_from_builtin"] = list(config.design_from_builtin)
    for name in ("gait", "motors"):
        f = getattr(config, name).file
        path = None if f is None else (source_file(f) if name == "gait" else Path(f))
        if path is not None and path.is_file():  # a dataset file without its selector; not a folder
            out.setdefault("input_sha256", {})[name] = hashlib.sha256(path.read_bytes()).hexdigest()
    return out
