"""Kinematic modes of the gait and the foot on the floor.

Two ways to pose the leg from a stride (``--kinematics``):

* ``"tabulated"`` (paper parity): the thigh from the hip marker and thigh angle, the knee and ankle from the
  data's tabulated *relative* joint angles. Those are not the angles between the segments the leg is built
  from (Winter's knee uses the fibula-head→malleolus line, his ankle a heel→5th-metatarsal foot line), so the
  chain's foot floats and the contact needs a 15 mm margin (:class:`mjleg.sim.model.LegGeometry` defaults).
* ``"segments"``: the same thigh, and joint angles that are differences of the *absolute segment* angles:
  knee = thigh − leg, ankle = foot − leg − c, with c the mean offset of the data's tabulated ankle angle (so
  the ankle's zero stays the data's neutral on average). Pose, joint angles and the torques computed from them
  are one consistent set. The foot has heel, forefoot (5th metatarsal) and toe contact spheres placed from the
  markers (:data:`GROUNDED_FOOT`) with a 2 mm contact margin, and a smooth vertical hip correction
  (:func:`hip_correction`) keeps its lowest point on the floor between the force plate's heel contact and
  toe-off.

:func:`load_stride` is the front door: :func:`mjleg.sim.gait.load_gait` plus the kinematic mode, the torque
source tag (``"gait"`` or ``"dynamics"``, see :mod:`mjleg.sim.dynamics`) and the measured ground reaction.

Frames: data x forward, y up (the MuJoCo z); segment angles counter-clockwise from +x seen from the subject's
right, pointing from the distal to the proximal marker. The foot frame's z axis points at ``φ = foot − c``,
its x axis at ``φ − 90°``; at zero joint angles and a vertical thigh it is the world frame.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from mjleg.errors import GaitError
from mjleg.params import check_range
from mjleg.sim.gait import (
    WINTER_MASS_KG,
    Gait,
    GroundReaction,
    close_periodic,
    load_gait,
    periodic_lowpass,
    read_table_lines,
    time_column,
)
from mjleg.sim.gait_format import StrideTable
from mjleg.sim.model import LegGeometry

__all__ = [
    "KINEMATICS",
    "TORQUES",
    "GROUNDED_FOOT",
    "FootShape",
    "load_stride",
    "leg_geometry",
    "foot_shapes",
    "foot_heights",
    "hip_correction",
    "condition_channel",
    "marker_foot_geometry",
    "ankle_offset",
]

#: Kinematic modes and torque sources (command-line ``--kinematics`` and ``--torques``).
KINEMATICS: tuple[str, ...] = ("tabulated", "segments")
TORQUES: tuple[str, ...] = ("gait", "dynamics")

_DEG = math.pi / 180.0
_SEGMENT_COLUMNS = {
    "leg_angle": (("leg_angle_deg", _DEG), ("leg_angle_rad", 1.0), ("shank_angle_deg", _DEG)),
    "foot_angle": (("foot_angle_deg", _DEG), ("foot_angle_rad", 1.0)),
}
#: Contact margin of the grounded foot [m].
GROUNDED_MARGIN = 0.002
#: Low-pass cut-off of the vertical hip correction [Hz] (periodic, zero phase; see :func:`hip_correction`).
CORRECTION_CUTOFF_HZ = 10.0

#: Foot contact spheres placed from the Winter (2009) heel, 5th-metatarsal and toe markers in the segment foot
#: frame (:func:`marker_foot_geometry` re-derives them from the CSV): centre = the marker's mean position in
#: the foot frame over stance, radius = the marker's lowest height above the floor in stance.
GROUNDED_FOOT = LegGeometry(
    heel_point=(-0.0507, -0.0545),
    heel_radius=0.0357,
    forefoot_point=(0.1039, -0.0557),
    forefoot_radius=0.0319,
    toe_point=(0.1692, -0.0355),
    toe_radius=0.0225,
    contact_margin=GROUNDED_MARGIN,
)


@dataclasses.dataclass(frozen=True, kw_only=True)
class FootShape:
    """One contact sphere of the foot: centre in the foot frame (x forward, z up) [m] and radius [m]."""

    name: str
    point: tuple[float, float]
    radius: float


def foot_shapes(geometry: LegGeometry) -> tuple[FootShape, ...]:
    """The contact spheres of ``geometry`` (heel, forefoot if any, toe)."""
    shapes = [FootShape(name="heel", point=geometry.heel_point, radius=geometry.heel_radius)]
    if geometry.forefoot_point is not None:
        shapes.append(
            FootShape(name="forefoot", point=geometry.forefoot_point, radius=geometry.forefoot_radius)
        )
    shapes.append(FootShape(name="toe", point=geometry.toe_point, radius=geometry.toe_radius))
    return tuple(shapes)


def leg_geometry(gait: Gait) -> LegGeometry:
    """The leg geometry a gait's kinematic mode is posed with (segments: the grounded foot)."""
    return GROUNDED_FOOT if gait.kinematics == "segments" else LegGeometry()


# --------------------------------------------------------------------------------------------- planar chain


def _unit(angle: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def foot_frame(
    *,
    hip: np.ndarray,
    thigh_angle: np.ndarray,
    knee_angle: np.ndarray,
    ankle_angle: np.ndarray,
    geometry: LegGeometry,
) -> tuple[np.ndarray, np.ndarray]:
    """Ankle position ``(n, 2)`` [m] and foot-frame z-axis angle ``(n,)`` [rad] of the rigid chain.

    The chain is the MJCF leg's: thigh from the hip along the thigh angle, knee flexion rotating the shank
    back, ankle dorsiflexion rotating the foot forward (``leg.xml``).
    """
    knee = hip - geometry.thigh_length * _unit(thigh_angle)
    ankle = knee - geometry.shank_length * _unit(thigh_angle - knee_angle)
    return ankle, thigh_angle - knee_angle + ankle_angle


def to_world(ankle: np.ndarray, phi: np.ndarray, point: Sequence[float]) -> np.ndarray:
    """World position ``(n, 2)`` of a foot-frame point ``(x, z)`` for ankles ``(n, 2)`` and foot angles."""
    return ankle + point[0] * _unit(phi - 0.5 * math.pi) + point[1] * _unit(phi)


def to_foot(ankle: np.ndarray, phi: np.ndarray, world: np.ndarray) -> np.ndarray:
    """Foot-frame coordinates ``(n, 2)`` (x, z) of world points ``(n, 2)``."""
    r = world - ankle
    return np.column_stack([np.sum(r * _unit(phi - 0.5 * math.pi), axis=1), np.sum(r * _unit(phi), axis=1)])


def foot_heights(gait: Gait, t: np.ndarray, *, geometry: LegGeometry | None = None) -> dict[str, np.ndarray]:
    """Height of each contact sphere's lowest point above the floor at times ``t`` [m] (negative: below)."""
    geometry = geometry or leg_geometry(gait)
    s = gait.sample(t)
    ankle, phi = foot_frame(
        hip=np.column_stack([s.hip_x, s.hip_y]),
        thigh_angle=s.thigh_angle,
        knee_angle=s.knee_angle,
        ankle_angle=s.ankle_angle,
        geometry=geometry,
    )
    return {f.name: to_world(ankle, phi, f.point)[:, 1] - f.radius for f in foot_shapes(geometry)}


# --------------------------------------------------------------------------------------------- the data


def _optional(header: list[str], data: np.ndarray, specs: Sequence[tuple[str, float]]) -> np.ndarray | None:
    for name, factor in specs:
        if name in header:
            return data[:, header.index(name)] * factor
    return None


def _required(src: Path, header: list[str], data: np.ndarray, channel: str, lines: np.ndarray) -> np.ndarray:
    """The segment angle ``channel`` [rad]; a missing value is named by its file line (``lines``)."""
    y = _optional(header, data, _SEGMENT_COLUMNS[channel])
    if y is None:
        names = [n for n, _ in _SEGMENT_COLUMNS[channel]]
        raise GaitError(
            f"{src}: --kinematics segments needs the {channel.replace('_', ' ')}; expected one of {names}"
        )
    bad = np.flatnonzero(~np.isfinite(y))
    if bad.size:
        raise GaitError(f"{src}: the {channel.replace('_', ' ')} has a missing value at row {lines[bad[0]]}")
    return y


def condition_channel(t: np.ndarray, y: np.ndarray, *, gait: Gait, closure_fraction: float) -> np.ndarray:
    """Condition one raw channel as :func:`mjleg.sim.gait.load_gait` conditions its own, onto ``gait.knots``.

    The same steps in the same order: periodic end closure, then (if the gait is filtered) periodic spline
    resampling and the zero-phase periodic low-pass. ``tests/test_kinematics.py`` checks that conditioning a
    loader channel this way reproduces the loader's samples exactly.
    """
    closed = close_periodic(t, y, fraction=closure_fraction)
    if gait.cutoff_hz is None:
        return closed
    n = gait.knots.size - 1
    uniform = CubicSpline(t, closed, bc_type="periodic")(gait.knots[:-1])
    filtered = periodic_lowpass(uniform, sample_rate_hz=n / gait.period, cutoff_hz=gait.cutoff_hz)
    return np.append(filtered, filtered[0])


def ankle_offset(*, leg_angle: np.ndarray, foot_angle: np.ndarray, ankle_angle: np.ndarray) -> float:
    """c = mean(foot − leg − tabulated ankle dorsiflexion) [rad]: the segment ankle's zero on the data's."""
    return float(np.mean(foot_angle - leg_angle - ankle_angle))


def _ground_reaction(
    src: Path,
    header: list[str],
    data: np.ndarray,
    *,
    lines: np.ndarray,
    t: np.ndarray,
    mass_ratio: float,
    offset: float,
    stance_end: float | None,
) -> GroundReaction | None:
    """The force-plate ground reaction attached to the foot, or ``None`` if the file has none."""
    names = ("grf_x_N", "grf_y_N", "cop_x_m", "ankle_x_m", "ankle_y_m")
    if any(n not in header for n in names):
        return None
    leg = _optional(header, data, _SEGMENT_COLUMNS["leg_angle"])
    foot = _optional(header, data, _SEGMENT_COLUMNS["foot_angle"])
    if leg is None or foot is None:
        return None
    fx, fy, cop_x, ax, ay = (np.nan_to_num(data[:, header.index(n)]) for n in names)
    stance = fy > 0.0
    if not stance.any():
        return None
    for name in names[2:]:
        raw = data[:, header.index(name)]
        bad = np.flatnonzero(stance & ~np.isfinite(raw))
        if bad.size:
            raise GaitError(
                f"{src}: column {name!r} is missing at row {lines[bad[0]]}, in stance (grf_y_N > 0)")
    phi = foot - offset
    ankle = np.column_stack([ax, ay])
    cop = to_foot(ankle, phi, np.column_stack([cop_x, np.zeros_like(cop_x)]))
    idx = np.flatnonzero(stance)
    # Hold the centre of pressure at its stance values in swing (the force is zero there).
    held = np.column_stack([np.interp(np.arange(t.size), idx, cop[idx, k]) for k in range(2)])
    return GroundReaction(
        time=t.copy(),
        force_x=np.where(stance, fx, 0.0) * mass_ratio,
        force_y=np.where(stance, fy, 0.0) * mass_ratio,
        cop_foot=held,
        stance_start=0.0,
        stance_end=float(t[-1] if stance_end is None else stance_end),
    )


# --------------------------------------------------------------------------------------------- hip correction


def hip_correction(
    gait: Gait, *, geometry: LegGeometry, stance_end: float, cutoff_hz: float = CORRECTION_CUTOFF_HZ
) -> np.ndarray:
    """Vertical hip correction on ``gait.knots`` [m] that puts the foot's lowest point on the floor in stance.

    In stance (0 to ``stance_end``) the raw correction is minus the lowest contact sphere's height; across
    swing it is blended linearly from its toe-off value to its heel-contact value; then it is smoothed with a
    zero-phase periodic low-pass at ``cutoff_hz`` (an unsmoothed min(heel, toe) correction has kinks where the
    supporting sphere changes, which put acceleration spikes into the hip and through it into the knee).
    """
    knots = gait.knots
    heights = foot_heights(gait, knots, geometry=geometry)
    lowest = np.min(np.vstack(list(heights.values())), axis=0)
    stance = knots <= stance_end
    raw = -lowest
    swing = ~stance
    swing[-1] = False  # the last knot is the next heel contact
    if swing.any():
        i0, i1 = np.flatnonzero(stance)[-1], knots.size - 1
        frac = (knots[swing] - knots[i0]) / (knots[i1] - knots[i0])
        raw[swing] = raw[i0] + frac * (raw[i1] - raw[i0])
    raw[-1] = raw[0] = 0.5 * (raw[0] + raw[-1])
    n = knots.size - 1
    uniform = (
        raw[:-1]
        if gait.cutoff_hz is not None
        else CubicSpline(knots, raw, bc_type="periodic")(np.linspace(0.0, gait.period, n, endpoint=False))
    )
    smooth = periodic_lowpass(uniform, sample_rate_hz=n / gait.period, cutoff_hz=cutoff_hz)
    if gait.cutoff_hz is not None:
        return np.append(smooth, smooth[0])
    grid = np.linspace(0.0, gait.period, n + 1)
    return CubicSpline(grid, np.append(smooth, smooth[0]), bc_type="periodic")(knots)


# --------------------------------------------------------------------------------------------- front door


def load_stride(
    path: str | Path | StrideTable | None = None,
    *,
    kinematics: str = "tabulated",
    torques: str = "gait",
    closure_fraction: float = 0.05,
    correction_cutoff_hz: float = CORRECTION_CUTOFF_HZ,
    **load_kwargs: object,
) -> Gait:
    """Load a stride (as :func:`mjleg.sim.gait.load_gait`) in a kinematic mode with a torque source.

    Args:
        path: stride CSV, a :class:`~mjleg.sim.gait_format.StrideTable` (a dataset's stride), ``None`` for the
            embedded Winter (2009) stride.
        kinematics: ``"tabulated"`` (the data's joint angles, paper parity) or ``"segments"`` (joint angles
            from the segment angles, foot grounded by a smoothed vertical hip correction).
        torques: ``"gait"`` (the data's joint moments) or ``"dynamics"`` (inverse dynamics of the leg model
            with the measured ground reaction at the centre of pressure; needs GRF, CoP, ankle marker and
            segment angle columns).
        closure_fraction: end-closure fraction, as in :func:`~mjleg.sim.gait.load_gait`.
        correction_cutoff_hz: low-pass cut-off of the hip correction [Hz], in [1, 20].
        **load_kwargs: subject_mass_kg, period_s, data_mass_kg, cutoff_hz, derivative (see ``load_gait``).

    Raises:
        GaitError: an unknown mode or source, or a column the mode needs is missing (the message names it).
    """
    if kinematics not in KINEMATICS:
        raise GaitError(f"kinematics must be one of {list(KINEMATICS)}, got {kinematics!r}")
    if torques not in TORQUES:
        raise GaitError(f"torques must be one of {list(TORQUES)}, got {torques!r}")
    correction_cutoff_hz = check_range(
        "correction_cutoff_hz", correction_cutoff_hz, low=1.0, high=20.0, error=GaitError
    )
    gait = load_gait(path, closure_fraction=closure_fraction, **load_kwargs)  # type: ignore[arg-type]
    src, header, data, meta, lines = read_table_lines(path)
    _, t_raw = time_column(src, header, data, lines)  # the time base load_gait scaled to gait.period
    t = (t_raw - t_raw[0]) / (t_raw[-1] - t_raw[0]) * gait.period
    data_mass = load_kwargs.get("data_mass_kg")
    if data_mass is None:
        data_mass = (
            float(meta["subject_mass_kg"])
            if "subject_mass_kg" in meta
            else (WINTER_MASS_KG if path is None else None)
        )
    thigh = gait.channels["thigh_angle"]
    leg = _optional(header, data, _SEGMENT_COLUMNS["leg_angle"])
    foot = _optional(header, data, _SEGMENT_COLUMNS["foot_angle"])
    ankle_tab = _optional(
        header,
        data,
        (
            ("ankle_dorsiflexion_deg", _DEG),
            ("ankle_dorsiflexion_rad", 1.0),
            ("ankle_plantarflexion_deg", -_DEG),
            ("ankle_plantarflexion_rad", -1.0),
        ),
    )
    offset = 0.0
    if leg is not None and foot is not None and ankle_tab is not None:
        offset = ankle_offset(leg_angle=leg, foot_angle=foot, ankle_angle=ankle_tab)
    ground = None
    if data_mass is not None:
        ground = _ground_reaction(
            src,
            header,
            data,
            lines=lines,
            t=t,
            mass_ratio=gait.subject_mass_kg / float(data_mass),
            offset=offset,
            stance_end=gait.events.toe_off,
        )
    if torques == "dynamics" and ground is None:
        raise GaitError(
            f"{src}: --torques dynamics needs the ground reaction: columns grf_x_N, grf_y_N, cop_x_m, "
            "ankle_x_m, ankle_y_m, a leg and a foot angle, and the data subject's mass"
        )
    gait = dataclasses.replace(gait, torques=torques, ground=ground, _splines={})
    if kinematics == "tabulated":
        return gait
    if isinstance(path, StrideTable):
        raise GaitError(f"{src}: a dataset stride has joint angles, not the segment angles --kinematics "
                        "segments poses the leg from; give --kinematics tabulated (check-lock's default is "
                        "segments)")

    leg = _required(src, header, data, "leg_angle", lines)
    foot = _required(src, header, data, "foot_angle", lines)
    channels = dict(gait.channels)
    leg_c = condition_channel(t, leg, gait=gait, closure_fraction=closure_fraction)
    foot_c = condition_channel(t, foot, gait=gait, closure_fraction=closure_fraction)
    channels["knee_angle"] = thigh - leg_c
    channels["ankle_angle"] = foot_c - leg_c - offset
    segments = dataclasses.replace(gait, channels=channels, kinematics="segments", _splines={})
    stance_end = gait.events.toe_off if gait.events.toe_off is not None else gait.period
    correction = hip_correction(
        segments, geometry=GROUNDED_FOOT, stance_end=stance_end, cutoff_hz=correction_cutoff_hz
    )
    channels["hip_y"] = channels["hip_y"] + correction
    return dataclasses.replace(segments, channels=channels, hip_correction=correction, _splines={})


# --------------------------------------------------------------------------------------------- marker foot


def marker_foot_geometry(path: str | Path | None = None) -> dict[str, FootShape]:
    """Contact spheres placed from the heel, 5th-metatarsal and toe markers of a stride CSV (raw frames).

    Each marker is expressed in the segment foot frame (ankle marker, foot angle − c); the sphere's centre is
    its mean position over stance (GRF > 0) and its radius its lowest height above the floor in stance.
    """
    src, header, data, _, lines = read_table_lines(path)

    def col(name: str) -> np.ndarray:
        if name not in header:
            raise GaitError(f"{src}: missing column {name!r}")
        return data[:, header.index(name)]

    leg = _required(src, header, data, "leg_angle", lines)
    foot = _required(src, header, data, "foot_angle", lines)
    offset = ankle_offset(leg_angle=leg, foot_angle=foot, ankle_angle=col("ankle_dorsiflexion_deg") * _DEG)
    phi = foot - offset
    ankle = np.column_stack([col("ankle_x_m"), col("ankle_y_m")])
    stance = np.nan_to_num(col("grf_y_N")) > 0.0
    markers = {
        "heel": ("heel_x_m", "heel_y_m"),
        "forefoot": ("mt5_x_m_raw", "mt5_y_m_raw"),
        "toe": ("toe_x_m_raw", "toe_y_m_raw"),
    }
    out = {}
    for name, (cx, cy) in markers.items():
        local = to_foot(ankle, phi, np.column_stack([col(cx), col(cy)]))
        point = local[stance].mean(axis=0)
        height = to_world(ankle, phi, point)[stance, 1]
        out[name] = FootShape(name=name, point=(float(point[0]), float(point[1])), radius=float(height.min()))
    return out
