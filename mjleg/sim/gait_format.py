"""The gait CSV format: accepted columns, ``# key = value`` header lines, and how each maps to the model.

A column's name carries its unit and, for angles and moments, its sign convention (``knee_flexion_deg``,
``ankle_plantarflexor_moment_Nm_per_kg``). A file whose columns do not say the sign convention may use the
generic names ``knee_angle_deg``, ``ankle_moment_Nm`` … and declare the convention in header lines
(``# knee_moment_positive = extensor``). Moments are absolute (``_Nm``, scaled by subject mass / data mass) or
per kg (``_Nm_per_kg``, scaled by the subject mass); a generic ``knee_moment`` column takes its unit from
``# moment_unit = Nm`` or ``Nm_per_kg``. Angle units are always in the column name (``_deg`` or ``_rad``).

This module has no heavy imports: the CLI builds ``mjleg replay --help`` from :func:`format_help`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from mjleg.errors import GaitError

__all__ = [
    "ColumnSpec",
    "COLUMN_SPECS",
    "HEADER_KEYS",
    "TIME_COLUMNS",
    "JOINT_CHANNELS",
    "OPTIONAL_CHANNELS",
    "pick_column",
    "format_help",
    "StrideTable",
    "GaitOrigin",
]

_DEG = math.pi / 180.0


@dataclasses.dataclass(frozen=True, kw_only=True)
class ColumnSpec:
    """One accepted column.

    Attributes:
        name: the column name.
        factor: multiplies the values into SI and the model's convention (rad, flexion/dorsiflexion positive;
            torque along the positive angle). For a generic column, the magnitude (unit) only: the sign comes
            from the header key ``sign_key``.
        moment: a moment column (scaled with the mass).
        per_kg: a moment per kg of body mass (N·m/kg), else absolute (N·m); ``None``: from ``# moment_unit``.
        sign_key: header key declaring the sign convention of a generic column (``None``: in the name).
    """

    name: str
    factor: float
    moment: bool = False
    per_kg: bool | None = False
    sign_key: str | None = None


@dataclasses.dataclass(frozen=True, kw_only=True)
class GaitOrigin:
    """Where a stride built from a published dataset came from (recorded in the gait and every output).

    Attributes:
        layout: the dataset layout read (``"locohub"`` or ``"camargo"``).
        file: the data file or folder read.
        selection: the selector, ``key=value`` pairs joined by ``&`` (``task=stair_ascent&subject=AB06``).
        subjects: the subjects whose cycles were averaged.
        subject_masses_kg: their body masses [kg] (NaN where the data do not say).
        cycles: the number of gait cycles averaged (1: one cycle).
        period_spread_s: standard deviation of the cycles' durations [s] (NaN: no durations in the data).
        toe_off_source: where the stance phase came from, in words.
        notes: what else the reader did, in words (conversions, assumptions).
    """

    layout: str
    file: str
    selection: str
    subjects: tuple[str, ...]
    subject_masses_kg: tuple[float, ...]
    cycles: int
    period_spread_s: float
    toe_off_source: str
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON form (NaN as ``None``)."""
        def num(v: float) -> float | None:
            return None if not math.isfinite(v) else float(v)

        return {"layout": self.layout, "file": self.file, "selection": self.selection,
                "subjects": list(self.subjects),
                "subject_masses_kg": [num(m) for m in self.subject_masses_kg],
                "cycles": self.cycles, "period_spread_s": num(self.period_spread_s),
                "toe_off_source": self.toe_off_source, "notes": list(self.notes)}


@dataclasses.dataclass(frozen=True, kw_only=True)
class StrideTable:
    """One stride in the gait CSV's own vocabulary, built in memory (a dataset reader's output): what
    :func:`mjleg.sim.gait.load_gait` reads from a CSV file, without the file.

    Attributes:
        source: named in the gait and in every message (the dataset path with its selector).
        header: column names (from :data:`COLUMN_SPECS` and :data:`TIME_COLUMNS`).
        data: values ``(rows, columns)``.
        meta: header-line keys (:data:`HEADER_KEYS`) and their values, as text.
        origin: the dataset, selection, subjects and cycles the stride came from.
        period_note: where ``meta["period_s"]`` came from, in words (the gait's period source).
    """

    source: str
    header: tuple[str, ...]
    data: np.ndarray
    meta: dict[str, str]
    origin: GaitOrigin
    period_note: str = "the data's cycle durations"

    @property
    def lines(self) -> np.ndarray:
        """Row numbers for messages (1-based: the sample's index along the stride)."""
        return np.arange(1, self.data.shape[0] + 1)


def _angle(joint: str, positive: str, negative: str) -> tuple[ColumnSpec, ...]:
    return (
        ColumnSpec(name=f"{joint}_{positive}_deg", factor=_DEG),
        ColumnSpec(name=f"{joint}_{positive}_rad", factor=1.0),
        ColumnSpec(name=f"{joint}_{negative}_deg", factor=-_DEG),
        ColumnSpec(name=f"{joint}_{negative}_rad", factor=-1.0),
        ColumnSpec(name=f"{joint}_angle_deg", factor=_DEG, sign_key=f"{joint}_angle_positive"),
        ColumnSpec(name=f"{joint}_angle_rad", factor=1.0, sign_key=f"{joint}_angle_positive"),
    )


def _moment(joint: str, along: str, against: str) -> tuple[ColumnSpec, ...]:
    """``along``: the moment name positive along the positive angle (knee flexor, ankle dorsiflexor)."""
    out = []
    for suffix, per_kg in (("Nm", False), ("Nm_per_kg", True)):
        out += [
            ColumnSpec(name=f"{joint}_{against}_moment_{suffix}", factor=-1.0, moment=True, per_kg=per_kg),
            ColumnSpec(name=f"{joint}_{along}_moment_{suffix}", factor=1.0, moment=True, per_kg=per_kg),
            ColumnSpec(
                name=f"{joint}_moment_{suffix}",
                factor=1.0,
                moment=True,
                per_kg=per_kg,
                sign_key=f"{joint}_moment_positive",
            ),
        ]
    out.append(
        ColumnSpec(
            name=f"{joint}_moment", factor=1.0, moment=True, per_kg=None, sign_key=f"{joint}_moment_positive"
        )
    )
    return tuple(out)


#: Channel → accepted columns, in order of preference.
COLUMN_SPECS: dict[str, tuple[ColumnSpec, ...]] = {
    "knee_angle": _angle("knee", "flexion", "extension"),
    "ankle_angle": _angle("ankle", "dorsiflexion", "plantarflexion"),
    "knee_torque": _moment("knee", "flexor", "extensor"),
    "ankle_torque": _moment("ankle", "dorsiflexor", "plantarflexor"),
    "thigh_angle": (
        ColumnSpec(name="thigh_angle_deg", factor=_DEG),
        ColumnSpec(name="thigh_angle_rad", factor=1.0),
    ),
    "hip_x": (ColumnSpec(name="hip_x_m", factor=1.0),),
    "hip_y": (ColumnSpec(name="hip_y_m", factor=1.0),),
}
#: The channels of each joint (a joint is in the gait when both its columns are).
JOINT_CHANNELS: dict[str, tuple[str, str]] = {
    "knee": ("knee_angle", "knee_torque"),
    "ankle": ("ankle_angle", "ankle_torque"),
}
#: Channels a file may leave out (held fixed, see :data:`mjleg.sim.gait.STANDINS`): one joint's columns and
#: the thigh and hip columns.
OPTIONAL_CHANNELS: tuple[str, ...] = (
    "knee_angle", "knee_torque", "ankle_angle", "ankle_torque", "thigh_angle", "hip_x", "hip_y",
)
TIME_COLUMNS: tuple[str, ...] = ("time_s", "percent_stride")

#: Header key → (allowed values, meaning). Values are case-insensitive.
HEADER_KEYS: dict[str, tuple[tuple[str, ...] | None, str]] = {
    "subject_mass_kg": (None, "the data subject's mass [kg] (needed for moments in N·m)"),
    "toe_off_percent": (None, "toe-off [% of the stride] (else from grf_y_N, if present)"),
    "period_s": (None, "the stride period to simulate [s], in [0.4, 3]; time_s is stretched to it (default: "
                       "the time_s span; a percent_stride file without it is taken at 1.06 s)"),
    "moment_unit": (("Nm", "Nm_per_kg"), "unit of the generic knee_moment / ankle_moment columns"),
    "knee_angle_positive": (("flexion", "extension"), "sign of knee_angle_deg / knee_angle_rad"),
    "ankle_angle_positive": (("dorsiflexion", "plantarflexion"), "sign of ankle_angle_deg / _rad"),
    "knee_moment_positive": (("flexor", "extensor"), "sign of the generic knee moment columns"),
    "ankle_moment_positive": (("dorsiflexor", "plantarflexor"), "sign of the generic ankle moment columns"),
}
#: Header value → sign factor into the model's convention.
_SIGN = {
    "flexion": 1.0,
    "extension": -1.0,
    "dorsiflexion": 1.0,
    "plantarflexion": -1.0,
    "flexor": 1.0,
    "extensor": -1.0,
    "dorsiflexor": 1.0,
    "plantarflexor": -1.0,
}


def header_value(source: str, meta: dict[str, str], key: str) -> str | None:
    """The header value of ``key`` checked against its allowed values (``None`` if absent)."""
    if key not in meta:
        return None
    allowed = HEADER_KEYS[key][0]
    value = meta[key].strip().strip("\"'")
    if allowed is not None:
        match = [a for a in allowed if a.lower() == value.lower()]
        if not match:
            raise GaitError(f"{source}: header '# {key} = {meta[key]}' is not one of {list(allowed)}")
        value = match[0]
    return value


def pick_column(
    source: str, header: list[str], meta: dict[str, str], channel: str
) -> tuple[int, float, bool, bool, str] | None:
    """The column of ``channel``: ``(index, factor, is_moment, per_kg, name)``, or ``None`` if the file has
    none of the accepted names. The factor includes the sign (from the name or the header line).

    Raises:
        GaitError: two accepted columns for one channel, or a generic column whose sign convention (or
            moment unit) is not declared in the header.
    """
    found = [s for s in COLUMN_SPECS[channel] if s.name in header]
    if not found:
        return None
    if len(found) > 1:
        raise GaitError(
            f"{source}: columns {[s.name for s in found]} all give the {channel.replace('_', ' ')}; keep one"
        )
    spec = found[0]
    factor = spec.factor
    if spec.sign_key is not None:
        sign = header_value(source, meta, spec.sign_key)
        if sign is None:
            choices = HEADER_KEYS[spec.sign_key][0] or ()
            raise GaitError(
                f"{source}: column {spec.name!r} does not say its sign convention; add the header "
                f"line '# {spec.sign_key} = {choices[0]}' (one of {list(choices)}) or use a named "
                f"column ({COLUMN_SPECS[channel][0].name}, ...)"
            )
        factor *= _SIGN[sign]
    per_kg = spec.per_kg
    if spec.moment and per_kg is None:
        unit = header_value(source, meta, "moment_unit")
        if unit is None:
            raise GaitError(
                f"{source}: column {spec.name!r} has no unit; add '# moment_unit = Nm' or "
                f"'# moment_unit = Nm_per_kg', or name it {spec.name}_Nm / {spec.name}_Nm_per_kg"
            )
        per_kg = unit == "Nm_per_kg"
    return header.index(spec.name), factor, spec.moment, bool(per_kg), spec.name


def known_columns() -> set[str]:
    return {s.name for specs in COLUMN_SPECS.values() for s in specs}


def format_help() -> str:
    """The accepted columns and header keys, for ``mjleg replay --help`` and ``mjleg gait check --help``."""
    lines = [
        "gait CSV format (one stride from heel contact to the next; '#' lines are comments):",
        f"  time: {' or '.join(TIME_COLUMNS)} (starting at 0; one stride, no gap over 3 frames; the time_s "
        "span is the stride period unless --period or '# period_s' says otherwise)",
    ]
    for channel, specs in COLUMN_SPECS.items():
        opt = " (optional)" if channel in OPTIONAL_CHANNELS else ""
        lines.append(f"  {channel.replace('_', ' ')}{opt}: " + ", ".join(s.name for s in specs))
    lines += [
        "  one joint's columns may be left out: that joint is simulated alone (the other is absent from the",
        "    outputs); without thigh/hip (or one joint) the foot contact is the stance phase: give",
        "    '# toe_off_percent = ...' (or grf_y_N)",
        "  moments: _Nm (absolute, scaled by subject/data mass) or _Nm_per_kg (scaled by subject mass)",
        "header lines '# key = value':",
    ]
    for key, (allowed, meaning) in HEADER_KEYS.items():
        lines.append(f"  {key}: {meaning}" + (f" [{' | '.join(allowed)}]" if allowed else ""))
    return "\n".join(lines)
