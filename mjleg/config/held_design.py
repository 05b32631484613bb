"""The design an mjleg file holds: a design file, a configuration, or any result (replay, check-lock,
optimize, a study case, a sweep row, a Pareto design), as :class:`HeldDesign`.

A file that holds several designs is given with a selector after ``#``: ``sweep.csv#row=12`` (the row whose
``index`` column is 12; also ``sweep.parquet``, ``sweep.json`` or the sweep folder), ``pareto.json#row=0``
(the front's first design, 0-based; also the front's CSV), ``study.json#case=ankle/sea/EC30_4p`` (a study
case: joint/configuration/motor, optionally ``/LIMITS``; also the study folder). Without the selector such a
file is refused with the selectors it accepts.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from mjleg.config.sections import SECTIONS
from mjleg.errors import ConfigError, DesignError, MjlegError
from mjleg.params import JointDesign, LegDesign, default_design, design_tables, motor_key, read_text_file
from mjleg.reading import parse_json, parse_toml

__all__ = ["HeldDesign", "read_design", "split_selector", "design_from_builtin", "is_result",
           "SeveralDesignsError"]

_JOINTS = ("knee", "ankle")
_FIELDS = tuple(f.name for f in dataclasses.fields(JointDesign) if f.name != "joint")


class SeveralDesignsError(ConfigError):
    """The file holds several designs and no selector says which one.

    Attributes:
        configuration: the file's run configuration (``{}`` if it has none), for ``--config``.
    """

    def __init__(self, message: str, *, configuration: Mapping[str, Any] | None = None) -> None:
        super().__init__(message)
        self.configuration = dict(configuration or {})


@dataclasses.dataclass(frozen=True, kw_only=True)
class HeldDesign:
    """A design and what the file it came from says about it.

    Attributes:
        design: the leg design.
        kind: what the file is: ``design``, ``configuration``, ``replay``, ``check-lock``, ``optimize``,
            ``study case``, ``sweep row``, ``pareto design`` (or ``result`` for another result JSON).
        source: the file as given (with its selector).
        from_builtin: joints (``"ankle"``) or fields (``"knee.limit_angle"``) the file does not give, taken
            from the built-in design.
        verdicts: the file's feasibility verdict per joint (``{joint: {"feasible", "verdict", "relax"}}``),
            ``None`` if it holds none.
        relax: the limit relaxation the file's verdicts were judged with (``{constraint: factor}``, ``{}``
            none), ``None`` if it says nothing.
        metrics: the file's figures per joint, ``{"joint.name": value}`` (J, W, V, N·m, rad/s, °C), ``{}`` if
            it holds none.
        configuration: the result's run configuration (``{section: {key: value}}``), ``None`` if it has none.
        limits: the limit set the file's verdicts were judged by (``paper``, ``strict``), ``None`` if it says
            nothing.
        inputs: the SHA-256 of the input files the result recorded (``{"gait": hex, "motors": hex}``).
        code: the code digest of the mjleg that made the result (``mjleg --version``), ``None`` if unknown.
    """

    design: LegDesign
    kind: str
    source: str
    from_builtin: tuple[str, ...] = ()
    verdicts: Mapping[str, Mapping[str, Any]] | None = None
    relax: Mapping[str, float] | None = None
    metrics: Mapping[str, float] = dataclasses.field(default_factory=dict)
    configuration: Mapping[str, Any] | None = None
    limits: str | None = None
    inputs: Mapping[str, str] = dataclasses.field(default_factory=dict)
    code: str | None = None


def split_selector(text: str | Path) -> tuple[Path, str | None]:
    """``FILE#row=3`` → ``(FILE, "row=3")``; a name that exists as given (even with a ``#``) has no
    selector."""
    raw = str(text)
    path, sep, selector = raw.rpartition("#")
    if not sep or Path(raw).exists() or not path:
        return Path(raw), None
    return Path(path), selector


def _selector_value(selector: str | None, key: str, source: str, how: str) -> str | None:
    if selector is None:
        return None
    name, sep, value = selector.partition("=")
    if name != key or not sep or not value:
        raise ConfigError(f"{source}: unknown selector #{selector}; this file takes {how}")
    return value


def _row_number(selector: str | None, source: str, how: str) -> int | None:
    value = _selector_value(selector, "row", source, how)
    if value is None:
        return None
    try:
        return int(value)
    except ValueError:
        raise ConfigError(f"{source}: #row={value!r} must be a whole number ({how})") from None


def _acting_fields(joint: str, config: str) -> tuple[str, ...]:
    """The design fields that act on ``joint`` in ``config`` (the knee stop is the knee's; a SEA has no
    parallel spring)."""
    skip = set() if joint == "knee" else {"limit_stiffness", "limit_angle"}
    if config == "sea":
        skip |= {"parallel_stiffness", "engagement_angle"}
    return tuple(f for f in _FIELDS if f not in skip)


def design_from_builtin(data: Mapping[str, Any]) -> tuple[str, ...]:
    """What a ``{knee: {...}, ankle: {...}}`` mapping leaves to the built-in design: a joint it does not give
    at all (``"ankle"``), else each field acting on the joint that its table does not give
    (``"knee.limit_angle"``)."""
    out: list[str] = []
    base = default_design()
    for joint in _JOINTS:
        table = data.get(joint)
        if not isinstance(table, Mapping):
            out.append(joint)
            continue
        config = str(table.get("config", base.joint(joint).config.value))
        out += [f"{joint}.{f}" for f in _acting_fields(joint, config) if f not in table]
    return tuple(out)


def _leg(data: Mapping[str, Any], source: str) -> LegDesign:
    try:
        return LegDesign.from_dict(data, source=source)
    except MjlegError as exc:
        msg = str(exc)
        raise ConfigError(msg if msg.startswith(source) else f"{source}: {msg}") from None


def _design_tables(data: Mapping[str, Any], source: str) -> LegDesign:
    """The ``knee``/``ankle`` tables of ``data``; refused when it has neither."""
    try:
        tables = design_tables(data, source)
    except DesignError as exc:
        raise ConfigError(str(exc)) from None
    return _leg(tables, source)


def _verdicts(feasibility: Any) -> dict[str, dict[str, Any]] | None:  # noqa: ANN401 - parsed JSON
    if not isinstance(feasibility, Mapping):
        return None
    out = {}
    for joint, v in feasibility.items():
        if isinstance(v, Mapping) and "verdict" in v:
            out[str(joint)] = {"feasible": v.get("feasible"), "verdict": v.get("verdict"),
                               "relax": dict(v.get("relax") or {})}
    return out or None


def _relax_of(verdicts: Mapping[str, Mapping[str, Any]] | None, fallback: Any = None) -> dict | None:  # noqa: ANN401
    if verdicts:
        merged: dict[str, float] = {}
        for v in verdicts.values():
            merged.update(v.get("relax") or {})
        return merged
    return dict(fallback) if isinstance(fallback, Mapping) else None


def _number(v: Any) -> float | None:  # noqa: ANN401 - parsed JSON
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else None


def _joint_metrics(joint: str, metrics: Mapping[str, Any], rename: Mapping[str, str] | None = None
                   ) -> dict[str, float]:
    out = {}
    for k, v in metrics.items():
        x = _number(v)
        if x is not None:
            out[f"{joint}.{(rename or {}).get(k, k)}"] = x
    return out


# ---------------------------------------------------------------------------------------------- result kinds
def _optimize(data: Mapping[str, Any], source: str, kind: str = "optimize") -> HeldDesign:
    if not isinstance(data.get("design"), Mapping):
        raise ConfigError(f"{source}: holds no design (its 'design' is {type(data.get('design')).__name__})")
    verdicts = _verdicts(data.get("feasibility"))
    joint = data.get("joint") if data.get("joint") in _JOINTS else None
    metrics = {} if joint is None else _joint_metrics(joint, data.get("metrics") or {})
    metrics.pop(f"{joint}.reduction", None)  # a design field, compared as one
    return HeldDesign(design=_leg(data["design"], source), kind=kind, source=source, verdicts=verdicts,
                      relax=_relax_of(verdicts, data.get("relax")), metrics=metrics,
                      configuration=_configuration(data) or None, from_builtin=_recorded_builtin(data),
                      limits=_limits_name(data), **_recorded(data))


def _recorded_builtin(data: Mapping[str, Any]) -> tuple[str, ...]:
    """The ``design_from_builtin`` a result recorded (its design file left those to the built-in design)."""
    names = data.get("design_from_builtin")
    return tuple(str(n) for n in names) if isinstance(names, list) else ()


def _configuration(data: Mapping[str, Any]) -> dict[str, Any]:
    """A result's ``"configuration"`` (``{}`` if it has none)."""
    config = data.get("configuration")
    return dict(config) if isinstance(config, Mapping) else {}


def _recorded(data: Mapping[str, Any]) -> dict[str, Any]:
    """The input digests and the code digest a result recorded (``inputs`` and ``code`` of
    :class:`HeldDesign`)."""
    inputs = data.get("input_sha256")
    versions = data.get("versions")
    code = versions.get("mjleg_code") if isinstance(versions, Mapping) else None
    return {"inputs": {str(k): str(v) for k, v in inputs.items() if isinstance(v, str)}
            if isinstance(inputs, Mapping) else {},
            "code": code if isinstance(code, str) else None}


def _limits_name(data: Mapping[str, Any]) -> str | None:
    limits = data.get("limits")
    if isinstance(limits, Mapping):
        limits = limits.get("name", limits.get("set"))
    return limits if isinstance(limits, str) else None


def _replay_like(data: Mapping[str, Any], source: str) -> HeldDesign:
    config = data["configuration"]
    kind = "replay" if "joints_simulated" in data else "check-lock" if "criteria" in data else "result"
    verdicts = _verdicts(data.get("feasibility"))
    metrics: dict[str, float] = {}
    electrical = data.get("electrical")
    energy = electrical.get("energy") if isinstance(electrical, Mapping) else None
    for joint in _JOINTS:
        if isinstance(energy, Mapping) and isinstance(energy.get(joint), Mapping):
            # the replay's peak power is the raw one (the optimiser's is after a 10 ms running mean)
            metrics.update(_joint_metrics(joint, energy[joint], {"peak_electrical_power":
                                                                 "peak_electrical_power_raw"}))
    design = _design_tables(config, source) if any(j in config for j in _JOINTS) else default_design()
    return HeldDesign(design=design, kind=kind, source=source, verdicts=verdicts, relax=_relax_of(verdicts),
                      metrics=metrics, configuration=config, from_builtin=_recorded_builtin(data),
                      limits=_limits_name(data), **_recorded(data))


def _study_case(data: Mapping[str, Any], source: str, selector: str | None) -> HeldDesign:
    cases = [c for c in data.get("cases", [])
             if isinstance(c, Mapping) and isinstance(c.get("result"), Mapping)]
    names = [f"{c.get('joint')}/{c.get('config')}/{c.get('motor')}/{c.get('limits')}" for c in cases]
    how = f"#case=JOINT/CONFIG/MOTOR[/LIMITS], one of {names}"
    value = _selector_value(selector, "case", source, how)
    if value is None:
        raise SeveralDesignsError(f"{source}: a study result holds {len(cases)} designs; choose one with "
                                  f"'{source}#case=JOINT/CONFIG/MOTOR', e.g. '{source}#case="
                                  f"{names[0].rpartition('/')[0] if names else 'ankle/sea/EC30_4p'}' "
                                  f"(cases: {names})", configuration=_configuration(data))
    parts = value.split("/")
    if len(parts) in (3, 4):
        parts[2] = motor_key(parts[2])
    main = (data.get("settings") or {}).get("limits")
    wanted = "/".join(parts) if len(parts) == 4 else f"{'/'.join(parts)}/{main}"
    if wanted not in names:
        raise ConfigError(f"{source}: no study case {value!r}; {how}")
    held = _optimize(cases[names.index(wanted)]["result"], f"{source}#case={value}", kind="study case")
    return dataclasses.replace(held, configuration=_configuration(data) or None, **_recorded(data))


def _sweep_rows(path: Path) -> list[dict[str, Any]]:
    """The sweep's rows as dicts (from sweep.csv, else sweep.parquet, next to ``path``)."""
    folder = path if path.is_dir() else path.parent
    parquet = path if path.suffix.lower() == ".parquet" else folder / "sweep.parquet"
    csv_path = path if path.suffix.lower() == ".csv" else folder / "sweep.csv"
    if csv_path.is_file():
        text = read_text_file(csv_path, what="sweep table", error=ConfigError)
        return list(csv.DictReader(text.splitlines()))
    if parquet.is_file():
        try:
            import pyarrow.parquet as pq
        except ImportError:
            raise ConfigError(f"{parquet}: reading Parquet needs pyarrow (pip install 'mjleg[sweep]')"
                              ) from None
        return pq.read_table(parquet).to_pylist()
    raise ConfigError(f"{path}: the sweep's table (sweep.csv or sweep.parquet) is not beside it")


def _sweep_meta(path: Path) -> Mapping[str, Any] | None:
    folder = path if path.is_dir() else path.parent
    if path.suffix.lower() == ".parquet" and path.is_file():
        try:
            import pyarrow.parquet as pq

            raw = (pq.read_schema(path).metadata or {}).get(b"mjleg.sweep")
            if raw is not None:
                return json.loads(raw)
        except (ImportError, OSError, ValueError):
            pass
    meta_path = path if path.suffix.lower() == ".json" else folder / "sweep.json"
    if not meta_path.is_file():
        return None
    meta = parse_json(read_text_file(meta_path, what="sweep metadata", error=ConfigError),
                      source=str(meta_path), error=ConfigError)
    return meta if isinstance(meta, Mapping) and "fixed" in meta and "bounds" in meta else None


def _sweep_row(path: Path, meta: Mapping[str, Any], source: str, selector: str | None) -> HeldDesign:
    rows = _sweep_rows(path)
    span = f"N: the row's index column, 0 to {len(rows) - 1}"
    how = f"#row=N ({span})"
    n = _row_number(selector, source, how)
    if n is None:
        raise SeveralDesignsError(f"{source}: a sweep holds {len(rows)} designs; choose one with "
                                  f"'{source}#row=N' ({span})")
    row = next((r for r in rows if str(r.get("index")) == str(n)), None)
    if row is None:
        raise ConfigError(f"{source}: no row {n}; {how}")
    joint = str(meta["fixed"].get("joint", meta.get("joint")))
    values = {k: _cell(row, k, f"{source}#row={n}") for k in meta["bounds"]}
    try:
        unit = JointDesign(**{**meta["fixed"], **values})
    except MjlegError as exc:
        raise ConfigError(f"{source}#row={n}: {exc}") from None
    other = "ankle" if joint == "knee" else "knee"
    feasible = str(row.get("feasible")).lower() in ("true", "1")
    relax = dict(meta.get("relax") or {})
    verdict = {joint: {"feasible": feasible, "verdict": "FEASIBLE" if feasible else "INFEASIBLE",
                       "relax": relax}}
    metrics = {f"{joint}.{k}": float(v) for k, v in row.items()
               if k not in meta["bounds"] and k != "index" and _is_float(v)}
    metrics.pop(f"{joint}.reduction", None)
    return HeldDesign(design=default_design().replace_joint(unit), kind="sweep row",
                      source=f"{source}#row={n}", from_builtin=(other,), verdicts=verdict, relax=relax,
                      metrics=metrics, configuration=_configuration(meta) or None, limits=_limits_name(meta),
                      **_recorded(meta))


def _cell(row: Mapping[str, Any], column: str, where: str) -> float:
    """The finite number in ``row``'s ``column`` (a design parameter), or a :class:`ConfigError` naming the
    file, row and column."""
    if column not in row:
        raise ConfigError(f"{where}: column {column!r} is missing; the file is not the table mjleg wrote")
    v = row[column]
    if not _is_float(v) or not math.isfinite(float(v)):
        raise ConfigError(f"{where}: column {column!r} holds {v!r}, not a finite number")
    return float(v)


def _is_float(v: Any) -> bool:  # noqa: ANN401 - a CSV cell or a Parquet value
    if isinstance(v, bool):
        return False
    try:
        float(v)
    except (TypeError, ValueError):
        return False
    return True


def _pareto_row(data: Mapping[str, Any], source: str, selector: str | None) -> HeldDesign:
    front = [r for r in data.get("front", []) if isinstance(r, Mapping)]
    span = f"N: the front's row counted from 0, 0 to {len(front) - 1}"
    how = f"#row=N ({span})"
    n = _row_number(selector, source, how)
    if not front:
        raise ConfigError(f"{source}: the Pareto front is empty: it holds no design")
    config = _configuration(data)
    if n is None:
        raise SeveralDesignsError(f"{source}: a Pareto front holds {len(front)} designs; choose one with "
                                  f"'{source}#row=N' ({span})", configuration=config)
    if not 0 <= n < len(front):
        raise ConfigError(f"{source}: no row {n}; {how}")
    joint = str(data.get("joint"))
    params = {k: _cell(front[n], k, f"{source}#row={n}") for k in front[n] if k in _FIELDS}
    try:
        from mjleg.optimise.space import search_unit

        unit = search_unit(joint, str(data.get("config")), str(data.get("motor")), params)
    except (MjlegError, ValueError) as exc:
        raise ConfigError(f"{source}#row={n}: {exc}") from None
    relax = dict(data.get("relax") or {})
    metrics = {f"{joint}.{k}": float(v) for k, v in front[n].items() if k not in _FIELDS and _is_float(v)}
    verdict = {joint: {"feasible": True, "verdict": "FEASIBLE (on the Pareto front)", "relax": relax}}
    other = "ankle" if joint == "knee" else "knee"
    return HeldDesign(design=default_design().replace_joint(unit), kind="pareto design",
                      source=f"{source}#row={n}", from_builtin=(other,), verdicts=verdict, relax=relax,
                      metrics=metrics, configuration=config or None, limits=_limits_name(data),
                      **_recorded(data))


# -------------------------------------------------------------------------------------------------- reading
def _parse(path: Path, what: str) -> Any:  # noqa: ANN401 - parsed JSON or TOML
    text = read_text_file(path, what=what, error=ConfigError)
    if not text.strip():
        raise ConfigError(f"{path}: the file is empty; a design needs at least a [knee] or [ankle] table")
    parse = parse_json if path.suffix.lower() == ".json" else parse_toml
    return parse(text, source=str(path), error=ConfigError)


def _result_kind(data: Mapping[str, Any]) -> str | None:
    """``study``, ``pareto``, ``sweep``, ``optimize`` or ``result`` (another result with a configuration) for
    a parsed mjleg result, ``None`` for anything else (a design or a configuration)."""
    if "cases" in data and "settings" in data:
        return "study"
    if "front" in data and "objectives" in data:
        return "pareto"
    if "fixed" in data and "bounds" in data and "points" in data:
        return "sweep"
    if isinstance(data.get("design"), Mapping) or "pso" in data:  # an optimize result, its design checked
        return "optimize"
    return "result" if isinstance(data.get("configuration"), Mapping) else None


def is_result(data: Mapping[str, Any]) -> bool:
    """Whether a parsed JSON file is an mjleg result (not a design or a configuration)."""
    return _result_kind(data) is not None


def _from_mapping(data: Any, path: Path, source: str, selector: str | None) -> HeldDesign:  # noqa: ANN401
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: expected an object with 'knee' and 'ankle' tables, got "
                          f"{type(data).__name__}")
    kind = _result_kind(data)
    if kind == "study":
        return _study_case(data, source, selector)
    if kind == "pareto":
        return _pareto_row(data, source, selector)
    if kind == "sweep":
        return _sweep_row(path, data, source, selector)
    if selector is not None:
        raise ConfigError(f"{source}: holds one design; #{selector} is for a sweep, a Pareto front or a "
                          "study")
    if kind == "optimize":
        return _optimize(data, source)
    if kind == "result":
        return _replay_like(data, source)
    if set(data) <= set(SECTIONS) and set(data) - set(_JOINTS):  # a run configuration
        return HeldDesign(design=_design_tables(data, source), kind="configuration", source=source,
                          from_builtin=design_from_builtin(data), configuration=dict(data))
    return HeldDesign(design=_design_tables(data, source), kind="design", source=source,
                      from_builtin=design_from_builtin(data))


def read_design(text: str | Path) -> HeldDesign:
    """The design the file ``text`` (with an optional ``#`` selector, see the module docstring) holds.

    Raises:
        SeveralDesignsError: the file holds several designs and no selector says which.
        ConfigError: unreadable, empty or malformed file, a file without a design, an unknown selector, row
            or case, or an invalid design (the message names the file).
    """
    try:
        return _read_design(text)
    except MjlegError:
        raise
    except (KeyError, TypeError, ValueError, AttributeError, IndexError) as exc:
        # a hand-edited result: whatever field it broke, the file is refused, naming it
        raise ConfigError(f"{text}: not a well-formed mjleg file ({type(exc).__name__}: {exc})") from None


def _read_design(text: str | Path) -> HeldDesign:
    path, selector = split_selector(text)
    source = str(text) if selector is None else str(path)
    if path.is_dir():
        for name in ("study.json", "sweep.json"):
            if (path / name).is_file():
                return _from_mapping(_parse(path / name, "result file"), path / name, source, selector)
        raise ConfigError(f"{path}: a folder, and neither a study nor a sweep output (no study.json or "
                          "sweep.json in it)")
    suffix = path.suffix.lower()
    if suffix in (".csv", ".parquet"):
        meta = _sweep_meta(path)
        if meta is not None:
            return _sweep_row(path, meta, source, selector)
        sibling = path.with_suffix(".json")
        if sibling.is_file():  # a Pareto front's CSV: its JSON holds the designs
            return _from_mapping(_parse(sibling, "result file"), sibling, source, selector)
        raise ConfigError(f"{path}: a table without its sweep.json or Pareto JSON beside it; a design is a "
                          "TOML/JSON file with [knee]/[ankle] tables or an mjleg result")
    return _from_mapping(_parse(path, "design file"), path, source, selector)
