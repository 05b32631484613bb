"""LocoHub's phase-indexed Parquet layout (github.com/jmontp/LocoHub, ``docs/reference/index.md`` and
``docs/reference/biomechanical_standard.md``): one row per phase point, :data:`~mjleg.datasets.strides.POINTS`
points per gait cycle (``phase_ipsi`` 0 to 100 % from ipsilateral heel strike to the next), metadata columns
``subject``, ``task``, ``task_id``, ``task_info`` (``key:value,...``), ``step`` and optionally
``subject_metadata`` (``weight_kg:70,...``) and ``phase_ipsi_dot`` (phase rate [%/s] = 100 / stride duration).

Columns read (ipsilateral side), with LocoHub's signs, which are mjleg's (knee flexion, ankle dorsiflexion
positive; a moment positive when it acts towards the positive angle, i.e. knee flexor, ankle dorsiflexor):

* ``knee_flexion_angle_ipsi_rad``, ``ankle_dorsiflexion_angle_ipsi_rad``;
* moments per kg ``*_moment_ipsi_Nm_kg`` (the current spelling) or absolute ``*_moment_ipsi_Nm`` (the earlier
  one, divided by ``subject_metadata`` ``weight_kg``);
* the vertical ground reaction for the stance phase: ``grf_vertical_ipsi_BW`` / ``vertical_grf_ipsi_BW`` (body
  weights) or ``vertical_grf_ipsi_N`` / ``grf_vertical_ipsi_N`` (newtons, the earlier spelling);
* optionally ``thigh_sagittal_angle_ipsi_rad`` (forward from vertical; mjleg's thigh angle from +x is
  π/2 plus it).

Selector keys: ``task`` (required), ``subject`` (the full name or its part after the dataset code, ``AB06``
for ``GT21_AB06``), ``task_id``, ``step`` (one cycle: the step number; with ``subject`` for a unique one), and
any ``task_info`` key (``speed`` for ``speed_m_s``, ``incline`` for ``incline_deg``, ``step_height`` for
``step_height_m``, or the key itself), compared as numbers where both are numbers.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mjleg.datasets.selection import DatasetSource
from mjleg.datasets.strides import (
    POINTS,
    TOE_OFF_FRACTION,
    Cycles,
    check_values,
    mean_stride,
    toe_off_from_grf,
)
from mjleg.errors import GaitError
from mjleg.reading import regular_file
from mjleg.sim.gait_format import StrideTable

__all__ = ["read_locohub", "KEYS", "ANGLE_COLUMNS", "MOMENT_COLUMNS", "GRF_COLUMNS"]

#: Selector keys with a column of their own; any other key is a ``task_info`` key.
KEYS = ("task", "subject", "task_id", "step")
#: Shorthand selector keys → ``task_info`` keys.
TASK_INFO_ALIASES = {"speed": "speed_m_s", "incline": "incline_deg", "step_height": "step_height_m"}
ANGLE_COLUMNS = {"knee_angle": "knee_flexion_angle_ipsi_rad",
                 "ankle_angle": "ankle_dorsiflexion_angle_ipsi_rad"}
#: Moment channel → (per-kg column, absolute column).
MOMENT_COLUMNS = {"knee_moment": ("knee_flexion_moment_ipsi_Nm_kg", "knee_flexion_moment_ipsi_Nm"),
                  "ankle_moment": ("ankle_dorsiflexion_moment_ipsi_Nm_kg",
                                   "ankle_dorsiflexion_moment_ipsi_Nm")}
#: Vertical ground reaction columns, in order of preference, with their unit.
GRF_COLUMNS = (("grf_vertical_ipsi_BW", "BW"), ("vertical_grf_ipsi_BW", "BW"), ("vertical_grf_ipsi_N", "N"),
               ("grf_vertical_ipsi_N", "N"))
THIGH_COLUMN = "thigh_sagittal_angle_ipsi_rad"
_META = ("subject", "task", "task_id", "task_info", "step", "phase_ipsi")


def _pyarrow() -> tuple[Any, Any]:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise GaitError("reading a LocoHub .parquet file needs pyarrow: pip install 'mjleg[datasets]'"
                        ) from None
    return pa, pq


def _open(source: DatasetSource) -> tuple[Any, list[str]]:
    """The Parquet file's reader and its column names; a missing or unreadable file is refused."""
    path = source.path
    regular_file(path, what="LocoHub .parquet file", error=GaitError)
    _, pq = _pyarrow()
    try:
        reader = pq.ParquetFile(path)
    except Exception as exc:  # noqa: BLE001 - pyarrow raises several types for a bad file
        raise GaitError(f"{path}: not a readable Parquet file ({type(exc).__name__}: {exc})") from None
    return reader, list(reader.schema_arrow.names)


def _text_column(path: Any, table: Any, name: str) -> list[str]:  # noqa: ANN401 - pyarrow objects
    values = table.column(name).to_pylist()
    return ["" if v is None else str(v) for v in values]


def _number_column(path: Any, table: Any, name: str, rows: np.ndarray) -> np.ndarray:  # noqa: ANN401
    pa, _ = _pyarrow()
    column = table.column(name)
    if not (pa.types.is_floating(column.type) or pa.types.is_integer(column.type)):
        raise GaitError(f"{path}: column {name!r} holds {column.type}, not numbers")
    values = column.to_numpy(zero_copy_only=False).astype(float)[rows]
    check_values(str(path), name, values, rows=rows)
    return values


def _key_values(text: str) -> dict[str, str]:
    """``"speed_m_s:1.2,incline_deg:0"`` → ``{"speed_m_s": "1.2", "incline_deg": "0"}``."""
    out = {}
    for item in text.split(","):
        key, sep, value = item.partition(":")
        if sep:
            out[key.strip()] = value.strip()
    return out


def _same(given: str, stored: str) -> bool:
    try:
        return math.isclose(float(given), float(stored), rel_tol=1e-9, abs_tol=1e-9)
    except ValueError:
        return given == stored


def _subject_matches(given: str, stored: str) -> bool:
    return stored == given or stored.rpartition("_")[2] == given


def _select(source: DatasetSource, table: Any) -> np.ndarray:  # noqa: ANN401 - pyarrow table
    """The rows of the selection (file order), refusing an unknown task or an empty selection with what the
    file holds."""
    path = source.path
    task = source.value("task")
    tasks = _text_column(path, table, "task")
    available = sorted(set(tasks))
    if task is None:
        raise GaitError(f"{path}: name a task with #task=... (the file holds {available})")
    keep = np.array([t == task for t in tasks])
    if not keep.any():
        raise GaitError(f"{path}: no task {task!r}; the file holds {available}")
    for key, value in source.selection:
        if key == "task":
            continue
        if key in ("subject", "task_id"):
            stored = _text_column(path, table, key)
            match = np.array([_subject_matches(value, s) if key == "subject" else s == value for s in stored])
        elif key == "step":
            steps = table.column("step").to_numpy(zero_copy_only=False)
            match = np.array([_same(value, str(s)) for s in steps])
        else:
            info_key = TASK_INFO_ALIASES.get(key, key)
            infos = _text_column(path, table, "task_info")
            match = np.array([_same(value, _key_values(s).get(info_key, "\0")) for s in infos])
        if not (keep & match).any():
            column = key if key in KEYS else "task_info"
            values = sorted({str(v) for v, k in zip(_column_values(table, key), keep, strict=True) if k})
            raise GaitError(f"{path}: no rows of task {task!r} with {key}={value} (column {column!r}; "
                            f"the task has {values[:20]}{' ...' if len(values) > 20 else ''})")
        keep &= match
    return np.flatnonzero(keep)


def _column_values(table: Any, key: str) -> list[str]:  # noqa: ANN401 - pyarrow table
    if key in KEYS:
        return [str(v) for v in table.column(key).to_pylist()]
    info_key = TASK_INFO_ALIASES.get(key, key)
    return [_key_values(str(s)).get(info_key, "-") for s in table.column("task_info").to_pylist()]


def _cycle_blocks(path: Any, table: Any, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN401
    """The selected rows as ``(cycles, POINTS)`` blocks and their phase fractions, checked: a whole number of
    cycles, each from 0 to 100 % strictly increasing within one subject and step."""
    if rows.size % POINTS:
        raise GaitError(f"{path}: the selection has {rows.size} rows, not a whole number of {POINTS}-point "
                        f"cycles (LocoHub's phase-indexed layout has {POINTS} rows per cycle)")
    blocks = rows.reshape(-1, POINTS)
    split = np.flatnonzero(np.any(np.diff(blocks, axis=1) != 1, axis=1))
    if split.size:
        raise GaitError(f"{path}: a {POINTS}-point cycle of the selection is not in consecutive rows "
                        f"(row {int(blocks[split[0], 0])})")
    phase = _number_column(path, table, "phase_ipsi", rows).reshape(blocks.shape) / 100.0
    subjects = np.array(_text_column(path, table, "subject"))[blocks]
    for i, (p, s) in enumerate(zip(phase, subjects, strict=True)):
        if abs(p[0]) > 1e-6 or abs(p[-1] - 1.0) > 1e-6 or np.any(np.diff(p) <= 0) or len(set(s)) != 1:
            raise GaitError(f"{path}: rows {int(blocks[i, 0])}-{int(blocks[i, -1])}: column 'phase_ipsi' "
                            f"does not run from 0 to 100 % increasing within one subject (got {100 * p[0]:g} "
                            f"to {100 * p[-1]:g}); not a {POINTS}-point cycle")
    return blocks, phase


def _masses(path: Any, table: Any, blocks: np.ndarray, names: list[str]) -> np.ndarray:  # noqa: ANN401
    """Each cycle's body mass [kg] from ``subject_metadata`` ``weight_kg`` (NaN where not given)."""
    if "subject_metadata" not in names:
        return np.full(blocks.shape[0], math.nan)
    meta = _text_column(path, table, "subject_metadata")
    out = []
    for b in blocks:
        text = _key_values(meta[int(b[0])]).get("weight_kg")
        try:
            value = float(text) if text is not None else math.nan
        except ValueError:
            raise GaitError(f"{path}: row {int(b[0])}, column 'subject_metadata': weight_kg:{text} is not a "
                            "number") from None
        if not math.isnan(value) and not 20.0 <= value <= 250.0:
            raise GaitError(f"{path}: row {int(b[0])}, column 'subject_metadata': weight_kg:{value:g} is out "
                            "of [20, 250] kg")
        out.append(value)
    return np.asarray(out)


def _resample(phase: np.ndarray, values: np.ndarray) -> np.ndarray:
    grid = np.linspace(0.0, 1.0, POINTS)
    return np.vstack([np.interp(grid, p, v) for p, v in zip(phase, values, strict=True)])


def read_locohub(source: DatasetSource) -> StrideTable:
    """The mean stride of the LocoHub cycles ``source`` selects (see the module docstring).

    Raises:
        GaitError: the file is missing or not Parquet, a column it needs is missing or not numeric, the task
            is unknown (the message lists the file's tasks), the selection is empty or not whole cycles, a
            value is missing, or absolute moments come without the subject's mass.
    """
    source.check_keys(KEYS, open_ended=True)
    path = source.path
    reader, names = _open(source)
    missing = [c for c in ("subject", "task", "phase_ipsi") if c not in names]
    if missing:
        raise GaitError(f"{path}: missing column(s) {missing}; LocoHub's phase-indexed layout has "
                        f"{list(_META)}")
    joints = [j for j in ("knee", "ankle") if ANGLE_COLUMNS[f"{j}_angle"] in names]
    if not joints:
        raise GaitError(f"{path}: missing column {ANGLE_COLUMNS['ankle_angle']!r} (and "
                        f"{ANGLE_COLUMNS['knee_angle']!r}): no joint angle to simulate")
    moment_cols = {}
    for j in joints:
        per_kg, absolute = MOMENT_COLUMNS[f"{j}_moment"]
        found = [c for c in (per_kg, absolute) if c in names]
        if not found:
            raise GaitError(f"{path}: missing column {per_kg!r} (or {absolute!r}) for the {j} moment")
        moment_cols[j] = found[0]
    grf = next(((c, u) for c, u in GRF_COLUMNS if c in names), None)
    if grf is None:
        others = [c for c, _ in GRF_COLUMNS[1:]]
        raise GaitError(f"{path}: missing column {GRF_COLUMNS[0][0]!r} (or {others}): the stance phase "
                        "comes from the vertical ground reaction")
    wanted = [c for c in (*_META, "subject_metadata", "phase_ipsi_dot", THIGH_COLUMN) if c in names]
    wanted += [ANGLE_COLUMNS[f"{j}_angle"] for j in joints] + list(moment_cols.values()) + [grf[0]]
    try:
        table = reader.read(columns=wanted)
    except Exception as exc:  # noqa: BLE001 - pyarrow raises several types for a damaged file
        raise GaitError(f"{path}: cannot read the Parquet data ({type(exc).__name__}: {exc})") from None
    for key, _ in source.selection:
        column = key if key in KEYS else "task_info"
        if column not in names:
            raise GaitError(f"{path}: missing column {column!r} for the selector {key}=")
    rows = _select(source, table)
    blocks, phase = _cycle_blocks(path, table, rows)
    masses = _masses(path, table, blocks, names)
    notes = []
    channels: dict[str, np.ndarray] = {}
    used = {}
    for j in joints:
        col = ANGLE_COLUMNS[f"{j}_angle"]
        angle = _number_column(path, table, col, rows).reshape(blocks.shape)
        channels[f"{j}_angle"] = _resample(phase, angle)
        used[f"{j}_angle"] = col
        col = moment_cols[j]
        moment = _number_column(path, table, col, rows).reshape(blocks.shape)
        if not col.endswith("_Nm_kg"):
            if np.any(np.isnan(masses)):
                who = _text_column(path, table, "subject")[int(blocks[np.isnan(masses)][0, 0])]
                raise GaitError(f"{path}: column {col!r} holds absolute moments [N·m], but column "
                                f"'subject_metadata' gives no weight_kg for subject {who!r}; mjleg needs it "
                                "to average moments per kg")
            moment = moment / masses[:, None]
            notes.append(f"{col} divided by the subject's weight_kg")
        channels[f"{j}_moment"] = _resample(phase, moment)
        used[f"{j}_moment"] = col
    if THIGH_COLUMN in names:
        thigh = _number_column(path, table, THIGH_COLUMN, rows).reshape(blocks.shape)
        channels["thigh_angle"] = _resample(phase, thigh + math.pi / 2)
        used["thigh_angle"] = THIGH_COLUMN
    vertical = _resample(phase, _number_column(path, table, grf[0], rows).reshape(blocks.shape))
    durations = None
    if "phase_ipsi_dot" in names:
        rate = _number_column(path, table, "phase_ipsi_dot", rows).reshape(blocks.shape)[:, 0]
        if np.any(rate <= 0):
            raise GaitError(f"{path}: column 'phase_ipsi_dot' is not positive (row {int(rows[0])})")
        durations = 100.0 / rate
        used["duration"] = "phase_ipsi_dot"
    else:
        notes.append("no phase_ipsi_dot column: the stride period is not in the data")
    subjects = tuple(_text_column(path, table, "subject")[int(b[0])] for b in blocks)
    cycles = Cycles(channels=channels, durations_s=durations,
                    toe_off=toe_off_from_grf(str(path), grf[0], vertical), subjects=subjects,
                    masses_kg=tuple(float(m) for m in masses),
                    toe_off_source=f"{grf[0]} below {100 * TOE_OFF_FRACTION:g} % of its cycle peak",
                    notes=tuple(dict.fromkeys(notes)))
    return mean_stride(cycles, source=source.text(), layout="locohub", file=str(path),
                       selection=source.selector(), columns=used)
