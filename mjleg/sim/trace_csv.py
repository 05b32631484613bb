"""A stride trace as a CSV table: one row per sample, every column named with its unit.

Angles are written in degrees (``_deg`` columns) for reading by eye; every other column is SI. Signs as in
:mod:`mjleg.sim.trace` (knee flexion / ankle dorsiflexion positive, torques along the positive joint angle).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping

import numpy as np

from mjleg.sim.trace import StrideTrace

__all__ = ["TRACE_COLUMNS", "trace_csv", "trace_table"]

#: Per-joint columns: (JointTrace attribute, column suffix with unit, scale to the written unit).
TRACE_COLUMNS: tuple[tuple[str, str, float], ...] = (
    ("angle", "angle_deg", math.degrees(1.0)),
    ("reference_angle", "reference_angle_deg", math.degrees(1.0)),
    ("velocity", "velocity_rad_s", 1.0),
    ("gait_torque", "gait_torque_Nm", 1.0),
    ("delivered_torque", "delivered_torque_Nm", 1.0),
    ("series_torque", "series_spring_torque_Nm", 1.0),
    ("parallel_torque", "parallel_spring_torque_Nm", 1.0),
    ("limit_torque", "end_stop_torque_Nm", 1.0),
    ("motor_torque", "motor_torque_Nm", 1.0),
    ("motor_speed", "motor_speed_rad_s", 1.0),
    ("lock_state", "lock_state_code", 1.0),
)


def trace_table(trace: StrideTrace) -> tuple[list[str], np.ndarray]:
    """Header and ``(samples, columns)`` values of ``trace``.

    Columns: ``time_s``, ``percent_stride``, ``<joint>_<quantity>_<unit>`` for both joints (see
    :data:`TRACE_COLUMNS`; ``lock_state_code``: 0 free, 1 armed, 2 locked, 3 fixed), ``heel_contact`` and
    ``toe_contact`` (0/1).
    """
    header = ["time_s", "percent_stride"]
    cols = [np.asarray(trace.time, float), np.asarray(trace.percent_stride, float)]
    for joint in ("knee", "ankle"):
        jt = trace.joint(joint)
        for attr, suffix, scale in TRACE_COLUMNS:
            header.append(f"{joint}_{suffix}")
            cols.append(np.asarray(getattr(jt, attr), float) * scale)
    header += ["heel_contact", "toe_contact"]
    cols += [np.asarray(trace.heel_contact, float), np.asarray(trace.toe_contact, float)]
    return header, np.column_stack(cols)


def trace_csv(trace: StrideTrace, extra: Mapping[str, np.ndarray] | None = None) -> str:
    """The CSV text of :func:`trace_table` and the ``extra`` columns (name with its unit → one value per
    sample, e.g. the electrical series of :func:`mjleg.electrical.energy.csv_series`); state codes and
    contacts as integers, the rest ``%.9g`` (a negative zero written ``0``)."""
    header, values = trace_table(trace)
    if extra:
        header = [*header, *extra]
        values = np.column_stack([values, *(np.asarray(v, float) for v in extra.values())])
    values = values + 0.0  # -0.0 + 0.0 is 0.0: no "-0" cells
    integer = {i for i, h in enumerate(header) if h.endswith(("_code", "_contact"))}
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in values:
        w.writerow([str(int(v)) if i in integer else format(float(v), ".9g") for i, v in enumerate(row)])
    return buf.getvalue()
