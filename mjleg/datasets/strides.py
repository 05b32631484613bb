"""Gait cycles of a selection → one mean stride in the gait CSV's vocabulary (a
:class:`~mjleg.sim.gait_format.StrideTable`).

Both readers resample every cycle onto :data:`POINTS` phase points (heel contact 0 to the next heel contact
1) in mjleg's conventions and hand them over as :class:`Cycles`; :func:`mean_stride` averages them point by
point, takes the stride period as the mean cycle duration and the toe-off as the mean of the cycles'
toe-offs, and records where everything came from.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from mjleg.errors import GaitError
from mjleg.sim.gait_format import GaitOrigin, StrideTable

__all__ = ["POINTS", "TOE_OFF_FRACTION", "Cycles", "mean_stride", "toe_off_from_grf", "check_values"]

#: Phase points per cycle (LocoHub's phase-indexed layout: 150 points from 0 to 100 %).
POINTS = 150
#: Stance ends where the vertical ground reaction falls below this fraction of the cycle's peak (a fraction
#: of the peak is unit-free: body weights and newtons give the same toe-off).
TOE_OFF_FRACTION = 0.05
#: The channels of a stride table: channel → (column written, of the gait CSV vocabulary).
_COLUMNS = {"knee_angle": "knee_flexion_rad", "knee_moment": "knee_flexor_moment_Nm_per_kg",
            "ankle_angle": "ankle_dorsiflexion_rad", "ankle_moment": "ankle_dorsiflexor_moment_Nm_per_kg",
            "thigh_angle": "thigh_angle_rad"}
#: Largest plausible magnitude per channel (rad, N·m/kg): beyond it the data are in another unit.
_LIMITS = {"knee_angle": (math.pi, "rad"), "ankle_angle": (math.pi, "rad"),
           "thigh_angle": (2 * math.pi, "rad"),
           "knee_moment": (10.0, "N·m/kg"), "ankle_moment": (10.0, "N·m/kg")}


@dataclasses.dataclass(frozen=True, kw_only=True)
class Cycles:
    """Gait cycles on the common phase grid ``np.linspace(0, 1, POINTS)``, in mjleg's conventions.

    Attributes:
        channels: ``knee_angle``, ``ankle_angle`` [rad, flexion / dorsiflexion positive], ``knee_moment``,
            ``ankle_moment`` [N·m/kg along the positive angle], optionally ``thigh_angle`` [rad from +x, as
            the gait CSV's thigh_angle]: each ``(cycles, POINTS)``. A joint may be absent (both its channels).
        durations_s: each cycle's duration [s], ``(cycles,)``; ``None``: the data have none.
        toe_off: each cycle's toe-off as a fraction of the cycle, ``(cycles,)``.
        subjects: the subject of each cycle; masses_kg: their body masses [kg] (NaN: unknown).
        toe_off_source: where the toe-offs came from, in words; notes: conversions the reader made, in words.
    """

    channels: dict[str, np.ndarray]
    durations_s: np.ndarray | None
    toe_off: np.ndarray
    subjects: tuple[str, ...]
    masses_kg: tuple[float, ...]
    toe_off_source: str
    notes: tuple[str, ...] = ()


def check_values(where: str, column: str, values: np.ndarray, *, rows: np.ndarray | None = None) -> None:
    """Refuse a missing or non-finite value, naming ``where`` (the file), the column and the row."""
    bad = np.flatnonzero(~np.isfinite(np.asarray(values, dtype=float)))
    if bad.size:
        row = int(bad[0]) if rows is None else int(rows[bad[0]])
        raise GaitError(f"{where}: column {column!r} has a missing or non-finite value at row {row} "
                        f"({bad.size} in the selection); mjleg averages complete cycles only")


def toe_off_from_grf(where: str, column: str, grf: np.ndarray) -> np.ndarray:
    """Each cycle's toe-off [fraction of the cycle]: where the vertical ground reaction ``grf`` ``(cycles,
    POINTS)`` first falls below :data:`TOE_OFF_FRACTION` of the cycle's peak after it, interpolated linearly
    between the points.

    Raises:
        GaitError: a cycle whose reaction never rises above or never falls below the threshold (no stance or
            no swing: not a walking cycle), naming the column and the cycle.
    """
    phase = np.linspace(0.0, 1.0, grf.shape[1])
    out = np.empty(grf.shape[0])
    for i, y in enumerate(grf):
        peak = int(np.argmax(y))
        level = TOE_OFF_FRACTION * float(y[peak])
        below = np.flatnonzero(y[peak:] < level)
        if y[peak] <= 0.0 or not below.size:
            raise GaitError(f"{where}: column {column!r}: cycle {i + 1} has no stance ending in swing (the "
                            f"vertical reaction never falls below {100 * TOE_OFF_FRACTION:g} % of its peak); "
                            "mjleg simulates walking cycles")
        k = peak + int(below[0])
        y0, y1 = float(y[k - 1]), float(y[k])
        out[i] = phase[k - 1] + (y0 - level) / (y0 - y1) * (phase[k] - phase[k - 1])
    return out


def _check_limits(where: str, name: str, values: np.ndarray, column: str) -> None:
    limit, unit = _LIMITS[name]
    worst = float(np.max(np.abs(values)))
    if worst > limit:
        raise GaitError(f"{where}: column {column!r} reaches {worst:.4g} {unit}, beyond any gait (at most "
                        f"{limit:g} {unit}): is it in another unit?")


def mean_stride(cycles: Cycles, *, source: str, layout: str, file: str, selection: str,
                columns: dict[str, str]) -> StrideTable:
    """The mean stride of ``cycles`` as a stride table.

    Args:
        cycles: the selected cycles (at least one).
        source: the gait source text (path and selector), the gait's name in every output.
        layout, file, selection: recorded in the origin.
        columns: the dataset column each channel came from (named in a refusal).

    Raises:
        GaitError: no cycles, a value beyond any gait (named by its dataset column), or cycle durations out
            of the stride range.
    """
    n = cycles.toe_off.size
    if n == 0:
        raise GaitError(f"{source}: the selection holds no complete gait cycle")
    phase = np.linspace(0.0, 1.0, POINTS)
    header = ["percent_stride"]
    data = [100.0 * phase]
    for name, column in _COLUMNS.items():
        if name not in cycles.channels:
            continue
        values = np.asarray(cycles.channels[name], dtype=float)
        if values.shape != (n, POINTS):
            raise GaitError(f"{source}: {name} has shape {values.shape}, expected ({n}, {POINTS})")
        _check_limits(source, name, values, columns.get(name, name))
        header.append(column)
        data.append(np.mean(values, axis=0))
    meta = {"toe_off_percent": repr(100.0 * float(np.mean(cycles.toe_off)))}
    spread = math.nan
    if cycles.durations_s is not None:
        durations = np.asarray(cycles.durations_s, dtype=float)
        check_values(source, columns.get("duration", "cycle duration"), durations)
        period = float(np.mean(durations))
        if not 0.4 <= period <= 3.0:
            raise GaitError(f"{source}: the cycles last {period:.3g} s on average "
                            f"({columns.get('duration')}); a stride lasts 0.4 to 3 s")
        meta["period_s"] = repr(period)
        spread = float(np.std(durations)) if n > 1 else 0.0
    subjects = tuple(dict.fromkeys(cycles.subjects))
    masses = {s: m for s, m in zip(cycles.subjects, cycles.masses_kg, strict=True)}
    origin = GaitOrigin(layout=layout, file=file, selection=selection, subjects=subjects,
                        subject_masses_kg=tuple(masses[s] for s in subjects), cycles=n,
                        period_spread_s=spread, toe_off_source=cycles.toe_off_source, notes=cycles.notes)
    note = (f"the mean duration of the {n} cycle(s) ({columns.get('duration', 'the data')}, spread "
            f"{spread:.3f} s)")
    return StrideTable(source=source, header=tuple(header), data=np.column_stack(data), meta=meta,
                       origin=origin, period_note=note)
