"""Reference gait: load, validate, scale and interpolate one periodic walking stride.

The embedded default is one normal stride of Winter (2009), Appendix A (``mjleg/data/winter2009_stride.csv``,
provenance in ``mjleg/data/winter2009_README.md``). A user's CSV must use **named columns whose names carry
the unit and the sign convention** (see :data:`COLUMN_SPECS`); it starts at heel contact and ends at the next
one.

Processing, in order:

1. scale to a subject mass (moments × m/m_data) and a stride period (time × T/T_data);
2. close the small end mismatch of every channel smoothly: the channel is moved to the mean of its first and
   last value with smoothstep ramps over ``closure_fraction`` of the stride at each end (hip x first has the
   stride progression removed);
3. optionally (not by default) low-pass filter each channel with a zero-phase, periodic Butterworth response
   (applied in the frequency domain on a uniform resampling, so it wraps around the stride);
4. interpolate with a periodic cubic spline; velocity and acceleration come from a 2nd-order
   centred difference on the query grid (default) or from the spline's derivatives.

The default (periodic cubic spline, centred differences, no filter) is the processing the paper describes
(section IV.C; it names no filter, the data's own smoothing aside); it reproduces the paper's feasibility
findings where the 8 Hz filter does not (docs/model.md, "The gait").

Signs: angles knee-flexion / ankle-dorsiflexion positive [rad]; the gait *torque* is the generalised force the
prosthesis must apply along the positive angle, i.e. minus Winter's extensor/plantarflexor-positive moment.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import re
import warnings
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Literal

import numpy as np
from scipy.interpolate import CubicSpline

from mjleg.errors import GaitError
from mjleg.params import check_range, read_text_file
from mjleg.sim import gait_format
from mjleg.sim.gait_format import GaitOrigin, StrideTable

__all__ = [
    "Gait",
    "GaitEvents",
    "GaitSample",
    "load_gait",
    "default_gait",
    "with_net_work",
    "PAPER_NET_WORK_J",
    "WINTER_MASS_KG",
    "PAPER_MASS_KG",
    "PAPER_PERIOD_S",
    "DEFAULT_CUTOFF_HZ",
    "GroundReaction",
    "read_table",
    "read_table_lines",
    "time_column",
    "DEFAULT_DERIVATIVE",
    "FILTER_CUTOFF_HZ",
    "GaitUnitWarning",
]

#: Subject mass of the Winter (2009) Appendix A trial [kg].
WINTER_MASS_KG = 56.7
#: Subject mass and stride period the paper scales to.
PAPER_MASS_KG = 75.0
PAPER_PERIOD_S = 1.06
#: Default low-pass cut-off [Hz] on the scaled time base: none (the paper describes a spline and centred
#: differences and names no filter; docs/model.md, "The gait").
DEFAULT_CUTOFF_HZ: float | None = None
#: The documented filtering option [Hz] (``--cutoff 8``): smoother motor torques, mjleg's option.
FILTER_CUTOFF_HZ = 8.0
#: Constant value of a channel the file does not have (rad, N·m, m): the absent joint straight and unloaded,
#: the thigh vertical (90° from +x), the hip fixed at the Winter stride's mean height.
STANDINS: dict[str, float] = {"knee_angle": 0.0, "knee_torque": 0.0, "ankle_angle": 0.0, "ankle_torque": 0.0,
                              "thigh_angle": math.pi / 2, "hip_x": 0.0, "hip_y": 0.81}
#: Fewest samples a stride file may have.
MIN_SAMPLES = 20
#: Stride periods a file may span or be scaled to [s].
PERIOD_RANGE_S = (0.4, 3.0)
#: A time step wider than this many median frames is a gap in the data (refused, naming the lines).
MAX_GAP_FRAMES = 3.0

Derivative = Literal["spline", "central"]
#: Default derivative of the gait angles: the paper's 2nd-order centred difference on the query grid.
DEFAULT_DERIVATIVE: Derivative = "central"

#: Accepted columns per channel (names carry unit and sign convention; see :mod:`mjleg.sim.gait_format`).
COLUMN_SPECS = gait_format.COLUMN_SPECS
_TIME_COLUMNS = ("time_s", "percent_stride")
_CONVENTION_HINT = re.compile(r"^(knee|ankle)_.*(angle|moment|torque)", re.IGNORECASE)


@dataclasses.dataclass(frozen=True, kw_only=True)
class GaitEvents:
    """Gait events of the data, as time since heel contact [s] (heel contact is t = 0 by definition)."""

    heel_contact: float
    toe_off: float | None


@dataclasses.dataclass(frozen=True, kw_only=True)
class GroundReaction:
    """The measured ground reaction on the foot, attached to the foot (see :mod:`mjleg.sim.kinematics`).

    Piecewise-linear in time (the force-plate signal is not filtered), zero force outside stance.

    Attributes:
        time: sample times [s] on the gait's time base, ``(n,)`` from 0 to the period.
        force_x, force_y: force on the foot [N], x forward, y up, scaled to the subject mass, ``(n,)``.
        cop_foot: centre of pressure in the foot frame [m] (x forward, z up from the ankle), ``(n, 2)``;
            held at its stance end values in swing, where the force is zero.
        stance_start, stance_end: force-plate heel contact (GRF onset) and toe-off (GRF offset) [s].
    """

    time: np.ndarray
    force_x: np.ndarray
    force_y: np.ndarray
    cop_foot: np.ndarray
    stance_start: float
    stance_end: float

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Force ``(m, 2)`` [N] (x, y) and centre of pressure in the foot frame ``(m, 2)`` [m] at ``t``."""
        tt = np.mod(np.asarray(t, float), self.time[-1])
        force = np.column_stack([np.interp(tt, self.time, self.force_x),
                                 np.interp(tt, self.time, self.force_y)])
        cop = np.column_stack([np.interp(tt, self.time, self.cop_foot[:, k]) for k in range(2)])
        return force, cop


@dataclasses.dataclass(frozen=True, kw_only=True)
class GaitSample:
    """The gait evaluated on a time grid; every array has the grid's shape.

    Angles [rad], velocities [rad/s], accelerations [rad/s²], torques [N·m] (generalised, along +angle),
    hip position [m] (x forward including the stride progression, y up), thigh angle [rad] counter-clockwise
    from +x seen from the subject's right.
    """

    time: np.ndarray
    knee_angle: np.ndarray
    knee_velocity: np.ndarray
    knee_acceleration: np.ndarray
    knee_torque: np.ndarray
    ankle_angle: np.ndarray
    ankle_velocity: np.ndarray
    ankle_acceleration: np.ndarray
    ankle_torque: np.ndarray
    thigh_angle: np.ndarray
    thigh_velocity: np.ndarray
    hip_x: np.ndarray
    hip_y: np.ndarray

    def angle(self, joint: str) -> np.ndarray:
        return getattr(self, f"{joint}_angle")

    def velocity(self, joint: str) -> np.ndarray:
        return getattr(self, f"{joint}_velocity")

    def acceleration(self, joint: str) -> np.ndarray:
        return getattr(self, f"{joint}_acceleration")

    def torque(self, joint: str) -> np.ndarray:
        return getattr(self, f"{joint}_torque")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Gait:
    """A periodic, scaled stride with spline interpolation. Build it with :func:`load_gait`.

    Attributes:
        period: stride period [s].
        subject_mass_kg: mass the moments are scaled to [kg].
        stride_length: forward hip progression per stride [m].
        events: heel contact / toe-off of the data.
        source: where the data came from (file path or ``"winter2009 (embedded)"``).
        cutoff_hz: low-pass cut-off applied, or ``None``.
        derivative: ``"spline"`` or ``"central"``.
        knots: time of the closed, filtered samples [s], shape ``(n,)`` (first 0, last = period).
        channels: closed, filtered samples per channel name, each ``(n,)`` (hip_x without progression).
        kinematics: ``"tabulated"`` (joint angles as tabulated) or ``"segments"`` (joint angles = differences
            of the segment angles, foot grounded; :mod:`mjleg.sim.kinematics`).
        torques: ``"gait"`` (the data's joint moments) or ``"dynamics"`` (inverse dynamics of the leg model
            itself with the measured ground reaction; :mod:`mjleg.sim.dynamics`).
        ground: the measured ground reaction, if the data have one.
        hip_correction: vertical hip correction added to ``hip_y`` on ``knots`` [m], or ``None``.
        joints: the joints the file has (angle and moment columns); a one-joint gait simulates that joint
            alone, and the other is absent from every output.
        standins: channels the file does not have, held at the constant :data:`STANDINS` value (the absent
            joint straight and unloaded, a fixed vertical thigh, a fixed hip); with any, the foot contact
            comes from the stance phase (heel contact to toe-off) instead of the kinematics.
        period_source: where :attr:`period` came from, in words (the file's time span, its ``# period_s``
            header line, the caller, or assumed for a percent-of-stride file).
        file_span_s: the span of the file's ``time_s`` column [s], ``None`` for a percent-of-stride file.
        force_plate: whether the file has a ground-reaction column (``grf_y_N``).
        origin: the published dataset, selection, subjects and cycles a dataset stride came from (``None``:
            a CSV file or the embedded stride).
        closure_fraction: fraction of the stride each end was blended over to close the loop
            (:func:`close_periodic`; the ``closure_fraction`` of :func:`load_gait`).
    """

    period: float
    subject_mass_kg: float
    stride_length: float
    events: GaitEvents
    source: str
    cutoff_hz: float | None
    derivative: Derivative
    knots: np.ndarray
    channels: dict[str, np.ndarray]
    kinematics: str = "tabulated"
    torques: str = "gait"
    ground: GroundReaction | None = dataclasses.field(default=None, repr=False, compare=False)
    hip_correction: np.ndarray | None = dataclasses.field(default=None, repr=False, compare=False)
    joints: tuple[str, ...] = ("knee", "ankle")
    standins: tuple[str, ...] = ()
    period_source: str = "given"
    file_span_s: float | None = None
    force_plate: bool = False
    origin: GaitOrigin | None = None
    closure_fraction: float = 0.05
    _splines: dict[str, CubicSpline] = dataclasses.field(repr=False, compare=False, default_factory=dict)

    def __post_init__(self) -> None:
        for name, y in self.channels.items():
            self._splines[name] = CubicSpline(self.knots, y, bc_type="periodic")

    def _eval(self, name: str, t: np.ndarray, order: int, dt: float | None) -> np.ndarray:
        tt = np.mod(t, self.period)
        sp = self._splines[name]
        if order == 0 or self.derivative == "spline" or dt is None:
            return sp(tt, order)
        if order == 1:
            return (sp(np.mod(t + dt, self.period)) - sp(np.mod(t - dt, self.period))) / (2.0 * dt)
        return (sp(np.mod(t + dt, self.period)) - 2.0 * sp(tt) + sp(np.mod(t - dt, self.period))) / dt**2

    def sample(self, t: np.ndarray | Sequence[float], *, dt: float | None = None) -> GaitSample:
        """Evaluate the gait at times ``t`` [s] (any real times; the stride repeats with progression).

        Args:
            t: query times [s].
            dt: step for the centred difference when ``derivative == "central"`` [s]; default: the grid step.
        """
        t = np.asarray(t, dtype=float)
        if self.derivative == "central" and dt is None:
            dt = float(np.median(np.diff(t))) if t.size > 1 else self.period / 1000.0
        out = {"time": t}
        for j in ("knee", "ankle"):
            out[f"{j}_angle"] = self._eval(f"{j}_angle", t, 0, dt)
            out[f"{j}_velocity"] = self._eval(f"{j}_angle", t, 1, dt)
            out[f"{j}_acceleration"] = self._eval(f"{j}_angle", t, 2, dt)
            out[f"{j}_torque"] = self._eval(f"{j}_torque", t, 0, dt)
        out["thigh_angle"] = self._eval("thigh_angle", t, 0, dt)
        out["thigh_velocity"] = self._eval("thigh_angle", t, 1, dt)
        out["hip_x"] = self._eval("hip_x", t, 0, dt) + self.stride_length * t / self.period
        out["hip_y"] = self._eval("hip_y", t, 0, dt)
        return GaitSample(**out)

    def channel(self, name: str, t: np.ndarray | Sequence[float], *, order: int = 0,
                dt: float | None = None) -> np.ndarray:
        """Channel ``name`` or its ``order``-th time derivative (0–2) at times ``t`` [SI, per s^order].

        ``hip_x`` includes the stride progression. Derivatives follow :attr:`derivative` as in :meth:`sample`.
        """
        t = np.asarray(t, dtype=float)
        if self.derivative == "central" and dt is None:
            dt = float(np.median(np.diff(t))) if t.size > 1 else self.period / 1000.0
        y = self._eval(name, t, order, dt)
        if name == "hip_x" and order < 2:
            y = y + (self.stride_length * t / self.period if order == 0 else self.stride_length / self.period)
        return y
    @property
    def kinematic_contact(self) -> bool:
        """Whether the foot contact can come from the kinematics (every channel is in the file)."""
        return not self.standins

    def net_work(self, joint: str, *, n: int = 4000) -> float:
        """Net work the gait does on the joint over one stride, ∫ tau dtheta [J] (positive = generation)."""
        if joint not in self.joints:
            raise GaitError(f"{self.source}: the gait has no {joint} (joints: {list(self.joints)})")
        t = np.linspace(0.0, self.period, n, endpoint=False)
        s = self.sample(t)
        return float(np.sum(s.torque(joint) * s.velocity(joint)) * self.period / n)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def close_periodic(t: np.ndarray, y: np.ndarray, *, fraction: float) -> np.ndarray:
    """Move both ends of ``y`` to their mean with smoothstep ramps over ``fraction`` of the stride each."""
    period = t[-1] - t[0]
    target = 0.5 * (y[0] + y[-1])
    w = fraction * period
    head = (target - y[0]) * (1.0 - _smoothstep((t - t[0]) / w))
    tail = (target - y[-1]) * _smoothstep((t - (t[-1] - w)) / w)
    return y + head + tail


def periodic_lowpass(y: np.ndarray, *, sample_rate_hz: float, cutoff_hz: float, order: int = 2) -> np.ndarray:
    """Zero-phase periodic Butterworth low-pass of uniformly sampled periodic ``y`` (no repeated end sample).

    The response |H(f)|² = 1 / (1 + (f/fc)^(2·order)) is that of a forward-backward (filtfilt) Butterworth
    filter of the given order, applied on the circle, so the stride's start and end join without transients.
    """
    n = y.size
    f = np.fft.rfftfreq(n, d=1.0 / sample_rate_hz)
    gain = 1.0 / (1.0 + (f / cutoff_hz) ** (2 * order))
    return np.fft.irfft(np.fft.rfft(y) * gain, n=n)


_DELIMITERS = {";": "semicolon", "\t": "tab", "|": "vertical bar"}


def _read_csv(path: Path, text: str) -> tuple[list[str], np.ndarray, dict[str, str], np.ndarray]:
    """Header, data, ``#`` metadata and the file line number of each data row (1-based, as editors count)."""
    meta: dict[str, str] = {}
    rows: list[list[str]] = []
    lines: list[int] = []
    header: list[str] | None = None
    reader = csv.reader(text.splitlines())
    try:
        for row in reader:
            lineno = reader.line_num
            if not row or (len(row) == 1 and not row[0].strip()):
                continue
            if row[0].lstrip().startswith("#"):
                m = re.match(r"#\s*([A-Za-z_][\w]*)\s*[=:]\s*(.+)", ",".join(row).strip())
                if m:
                    meta[m.group(1)] = m.group(2).strip()
                continue
            if header is None:
                header = [h.strip() for h in row]
                if len(header) == 1:
                    for sep, name in _DELIMITERS.items():
                        if sep in header[0]:
                            raise GaitError(
                                f"{path}: line {lineno}: the header is separated by {name}s ({sep!r}); mjleg "
                                "reads comma-separated files: save it as CSV with ',' between fields"
                            )
                continue
            if len(row) != len(header):
                raise GaitError(f"{path}: row {lineno} has {len(row)} fields, the header has {len(header)}")
            rows.append(row)
            lines.append(lineno)
    except csv.Error as exc:
        raise GaitError(f"{path}: line {reader.line_num}: not readable as CSV ({exc})") from None
    if header is None:
        raise GaitError(f"{path}: no header row found")
    dup = {h for h in header if header.count(h) > 1}
    if dup:
        raise GaitError(f"{path}: duplicate column(s) {sorted(dup)}")
    data = np.full((len(rows), len(header)), np.nan)
    for i, row in enumerate(rows):
        for k, cell in enumerate(row):
            cell = cell.strip()
            if cell:
                try:
                    data[i, k] = float(cell)
                except ValueError:
                    raise GaitError(
                        f"{path}: row {lines[i]}, column {header[k]!r}: {cell!r} is not a number"
                    ) from None
    return header, data, meta, np.asarray(lines, dtype=int)


class GaitUnitWarning(UserWarning):
    """A gait column's values look like another unit than its name declares."""


#: A "_deg" angle column whose whole range is under this [deg] probably holds radians.
_MIN_DEG_RANGE = 3.0


def _check_angle_unit(path: Path, col: str, y: np.ndarray, lines: np.ndarray, *, limit: float) -> None:
    """Refuse degrees in a radian column (beyond ±``limit``); warn about radians in a degree column (values as
    in the file)."""
    stem = col.rsplit("_", 1)[0]
    if col.endswith("_rad"):
        bad = np.flatnonzero(np.abs(y) > limit)
        if bad.size:
            raise GaitError(
                f"{path}: column {col!r} is declared in radians but row {lines[bad[0]]} holds {y[bad[0]]:g} "
                f"(values span {np.min(y):g} to {np.max(y):g}, beyond ±{limit:.4g}): these look like "
                f"degrees; name the column {stem}_deg"
            )
    elif col.endswith("_deg"):
        span = float(np.max(y) - np.min(y))
        if span < _MIN_DEG_RANGE:
            warnings.warn(
                f"{path}: column {col!r} is declared in degrees but its whole range is {span:.3g}° "
                f"({np.min(y):.3g} to {np.max(y):.3g}): it looks like radians; if so, name it {stem}_rad",
                GaitUnitWarning,
                stacklevel=3,
            )


def _pick(
    path: Path, header: list[str], meta: dict[str, str], channel: str
) -> tuple[int, float, bool, bool, str]:
    found = gait_format.pick_column(str(path), header, meta, channel)
    if found is None:
        names = [c.name for c in COLUMN_SPECS[channel]]
        raise GaitError(f"{path}: missing column for {channel.replace('_', ' ')}; expected one of {names}")
    return found


def _check_column(path: Path, col: str, y: np.ndarray, lines: np.ndarray) -> None:
    bad = np.flatnonzero(~np.isfinite(y))
    if bad.size:
        raise GaitError(
            f"{path}: column {col!r} has a missing or non-finite value at row {lines[bad[0]]}"
        )


#: Largest plausible magnitude of each channel in SI units after scaling (a bound on absurd input, far above
#: any gait: ±π rad, 5 kN·m, 100 m).
_PLAUSIBLE = {"angle": (math.pi, "rad"), "thigh_angle": (2 * math.pi, "rad"), "torque": (5000.0, "N·m"),
              "hip_x": (100.0, "m"), "hip_y": (100.0, "m")}


def _check_plausible(
    path: Path, channel: str, col: str, y: np.ndarray, raw: np.ndarray, lines: np.ndarray
) -> None:
    """Refuse a channel whose scaled value is beyond any gait (an overflow would crash the spline later)."""
    limit, unit = _PLAUSIBLE.get(channel, _PLAUSIBLE.get(channel.rsplit("_", 1)[-1], (math.inf, "")))
    bad = np.flatnonzero(~(np.abs(y) <= limit))
    if bad.size:
        k = bad[0]
        raise GaitError(f"{path}: row {lines[k]}, column {col!r}: {raw[k]:g} is beyond any gait (|{channel}| "
                        f"= {abs(y[k]):.3g} {unit} after scaling; at most {limit:g} {unit})")


def _meta_number(path: Path, meta: dict[str, str], key: str) -> float:
    try:
        return float(meta[key])
    except ValueError:
        raise GaitError(f"{path}: metadata {key} = {meta[key]!r} is not a number") from None


#: Net joint work per stride the paper states for its gait [J] (section II.A, 75 kg: ankle stance "+16 J",
#: knee "globally dissipative (12J)"); its "theoretical minimum is 4J" is their sum.
PAPER_NET_WORK_J: dict[str, float] = {"ankle": 16.0, "knee": -12.0}


def with_net_work(gait: Gait, work: Mapping[str, float]) -> Gait:
    """``gait`` with each joint's moment scaled so that its net work per stride is ``work[joint]`` [J]
    (e.g. :data:`PAPER_NET_WORK_J`); angles, timing and the other channels are unchanged, and the source says
    the scaling.

    Raises:
        GaitError: a joint the gait does not have, a gait whose net work is 0, or a target of the other sign.
    """
    channels = dict(gait.channels)
    notes = []
    for joint, target in work.items():
        net = gait.net_work(joint)
        if net == 0.0 or np.sign(net) != np.sign(target):
            raise GaitError(f"{gait.source}: {joint} net work {net:+.3g} J cannot be scaled to "
                            f"{target:+.3g} J (zero, or of the other sign)")
        factor = target / net
        channels[f"{joint}_torque"] = channels[f"{joint}_torque"] * factor
        notes.append(f"{joint} moment x{factor:.3f} to {target:+g} J")
    return dataclasses.replace(gait, channels=channels, _splines={},
                               source=f"{gait.source} ({', '.join(notes)})")


def load_gait(
    path: str | Path | StrideTable | None = None,
    *,
    subject_mass_kg: float = PAPER_MASS_KG,
    period_s: float | None = None,
    data_mass_kg: float | None = None,
    cutoff_hz: float | None = DEFAULT_CUTOFF_HZ,
    derivative: Derivative = DEFAULT_DERIVATIVE,
    closure_fraction: float = 0.05,
) -> Gait:
    """Load a stride CSV (``None``: the embedded Winter 2009 stride) and return a periodic :class:`Gait`.

    Args:
        path: CSV file with named columns (see :data:`COLUMN_SPECS` and :mod:`mjleg.sim.gait_format`); ``#``
            lines may carry metadata such as ``# subject_mass_kg = 56.7``, ``# toe_off_percent = 60.9`` and
            the sign convention and unit of generic columns (``# knee_moment_positive = extensor``,
            ``# moment_unit = Nm_per_kg``; :data:`mjleg.sim.gait_format.HEADER_KEYS`), or a
            :class:`~mjleg.sim.gait_format.StrideTable` (a dataset's stride, :mod:`mjleg.datasets`).
        subject_mass_kg: mass to scale the moments to [kg], in (20, 250).
        period_s: stride period to scale time to [s], in [0.4, 3]; ``None`` (default): the file's
            ``# period_s`` header line, else the span of its ``time_s`` column (which must then lie in
            [0.4, 3] s), else, for a ``percent_stride`` file, :data:`PAPER_PERIOD_S` (said in
            :attr:`Gait.period_source`).
        data_mass_kg: the data subject's mass [kg], if not in the file (needed for moments in N·m).
        cutoff_hz: zero-phase periodic low-pass cut-off on the scaled time base [Hz], or ``None`` for no
            filter (default: the paper names none; :data:`FILTER_CUTOFF_HZ` = 8 Hz is the documented option).
        derivative: ``"central"`` (2nd-order centred difference on the query grid, default, the paper's) or
            ``"spline"`` (analytic spline derivatives).
        closure_fraction: fraction of the stride over which each end is blended to close the loop, in
            (0, 0.25].

    Raises:
        GaitError: the file is unreadable, a column is missing or has no sign convention in its name, time is
            not increasing, has a gap or spans no stride period, the file holds more than one stride, a value
            is NaN, or there are fewer than 20 samples. The message names file, column and row.
    """
    subject_mass_kg = check_range("subject_mass_kg", subject_mass_kg, low=20.0, high=250.0, error=GaitError)
    if period_s is not None:
        period_s = check_range("period_s", period_s, low=PERIOD_RANGE_S[0], high=PERIOD_RANGE_S[1],
                               error=GaitError)
    closure_fraction = check_range("closure_fraction", closure_fraction, low=0.0, high=0.25,
                                   low_inclusive=False, error=GaitError)
    if cutoff_hz is not None:
        cutoff_hz = check_range("cutoff_hz", cutoff_hz, low=0.5, high=100.0, error=GaitError)
    if derivative not in ("spline", "central"):
        raise GaitError(f"derivative must be 'spline' or 'central', got {derivative!r}")

    src, header, data, meta, lines = read_table_lines(path)
    if path is None and data_mass_kg is None:
        data_mass_kg = WINTER_MASS_KG
    if data.shape[0] < MIN_SAMPLES:
        raise GaitError(f"{src}: {data.shape[0]} samples; a stride needs at least {MIN_SAMPLES}")
    known_columns = gait_format.known_columns()
    for col in header:
        known = col in known_columns
        if _CONVENTION_HINT.match(col) and not known and not col.endswith(("_vel_rad_s", "_acc_rad_s2")):
            raise GaitError(
                f"{src}: column {col!r} has no known sign convention; name it e.g. knee_flexion_deg, "
                "ankle_dorsiflexion_deg, knee_extensor_moment_Nm or ankle_plantarflexor_moment_Nm"
            )

    tcol, t_raw = time_column(src, header, data, lines)
    seconds = data[:, header.index("time_s")] if "time_s" in header else None
    period_s, period_source, span = _stride_period(src, seconds, meta, period_s)
    if isinstance(path, StrideTable):
        period_source = period_source.replace("the file's '# period_s' header line", path.period_note)
    t = (t_raw - t_raw[0]) / (t_raw[-1] - t_raw[0]) * period_s

    if data_mass_kg is None and "subject_mass_kg" in meta:
        data_mass_kg = _meta_number(src, meta, "subject_mass_kg")

    present = {c: gait_format.pick_column(str(src), header, meta, c) for c in COLUMN_SPECS}
    joints = tuple(j for j, chans in gait_format.JOINT_CHANNELS.items() if all(present[c] for c in chans))
    for j, chans in gait_format.JOINT_CHANNELS.items():
        if j not in joints and any(present[c] for c in chans):
            have, need = (chans[0], chans[1]) if present[chans[0]] else (chans[1], chans[0])
            raise GaitError(f"{src}: missing column for {need.replace('_', ' ')} (the file has the "
                            f"{have.replace('_', ' ')}); expected one of "
                            f"{[c.name for c in COLUMN_SPECS[need]]}")
    if not joints:
        _pick(src, header, meta, "ankle_angle")  # raises: names the expected columns
    standins = tuple(c for c in COLUMN_SPECS if present[c] is None)
    channels: dict[str, np.ndarray] = {}
    for channel in COLUMN_SPECS:
        if present[channel] is None:  # held fixed (see STANDINS); the rollout gives the joint no unit
            channels[channel] = np.full(t.size, STANDINS[channel])
            continue
        k, factor, mass_scaled, per_kg, col = present[channel]
        y = data[:, k].copy()
        _check_column(src, col, y, lines)
        if channel.endswith("_angle"):
            _check_angle_unit(src, col, y, lines, limit=2 * math.pi if channel == "thigh_angle" else math.pi)
        y *= factor
        if mass_scaled:
            if per_kg:
                y *= subject_mass_kg
            else:
                if data_mass_kg is None:
                    raise GaitError(
                        f"{src}: moments are in N·m but the data subject's mass is unknown; pass "
                        "data_mass_kg or add '# subject_mass_kg = <kg>' to the file"
                    )
                check_range("data_mass_kg", data_mass_kg, low=20.0, high=250.0, error=GaitError)
                y *= subject_mass_kg / data_mass_kg
        _check_plausible(src, channel, col, y, data[:, k], lines)
        channels[channel] = y
    _check_single_stride(src, t, {j: channels[f"{j}_angle"] for j in joints})
    stride_length = float(channels["hip_x"][-1] - channels["hip_x"][0])
    channels["hip_x"] = channels["hip_x"] - stride_length * t / period_s

    closed = {name: close_periodic(t, y, fraction=closure_fraction) for name, y in channels.items()}
    knots = t
    if cutoff_hz is not None:
        n = t.size - 1
        knots = np.linspace(0.0, period_s, n + 1)
        filtered = {}
        for name, y in closed.items():
            uniform = CubicSpline(t, y, bc_type="periodic")(knots[:-1])
            yf = periodic_lowpass(uniform, sample_rate_hz=n / period_s, cutoff_hz=cutoff_hz)
            filtered[name] = np.append(yf, yf[0])
        closed = filtered

    toe_off: float | None = None
    if standins and "toe_off_percent" not in meta and "grf_y_N" not in header:
        raise GaitError(
            f"{src}: without the {', '.join(c.replace('_', ' ') for c in standins)} column(s) the foot "
            "contact "
            "cannot come from the kinematics; give the stance phase with a '# toe_off_percent = <percent>' "
            "header line (or a grf_y_N column)")
    if "toe_off_percent" in meta:
        pct = check_range(f"{src}: header toe_off_percent", meta["toe_off_percent"], low=0.0, high=100.0,
                          low_inclusive=False, high_inclusive=False, error=GaitError)
        toe_off = pct / 100.0 * period_s
    elif "grf_y_N" in header:
        grf = np.nan_to_num(data[:, header.index("grf_y_N")])
        swing = np.flatnonzero(grf <= 0.0)
        if swing.size:
            toe_off = float(t[swing[0]])
    return Gait(
        period=period_s,
        subject_mass_kg=subject_mass_kg,
        stride_length=stride_length,
        events=GaitEvents(heel_contact=0.0, toe_off=toe_off),
        source=str(src),
        cutoff_hz=cutoff_hz,
        derivative=derivative,
        knots=knots,
        channels=closed,
        joints=joints,
        standins=standins,
        period_source=period_source,
        file_span_s=span,
        force_plate="grf_y_N" in header,
        origin=path.origin if isinstance(path, StrideTable) else None,
        closure_fraction=closure_fraction,
    )


def time_column(src: Path, header: list[str], data: np.ndarray, lines: np.ndarray) -> tuple[str, np.ndarray]:
    """The time column's name and its values as a fraction of the stride (``percent_stride``) or in seconds
    (``time_s``), checked: finite, from 0, strictly increasing, no gap wider than :data:`MAX_GAP_FRAMES`."""
    if "percent_stride" in header:
        tcol = "percent_stride"
        t_raw = data[:, header.index(tcol)] / 100.0
    elif "time_s" in header:
        tcol = "time_s"
        t_raw = data[:, header.index(tcol)]
    else:
        raise GaitError(f"{src}: missing time column; expected one of {list(_TIME_COLUMNS)}")
    _check_column(src, tcol, t_raw, lines)
    steps = np.diff(t_raw)
    if np.any(steps <= 0):
        row = int(lines[np.flatnonzero(steps <= 0)[0] + 1])
        raise GaitError(f"{src}: column {tcol!r} is not strictly increasing at row {row}")
    if abs(t_raw[0]) > 1e-9:
        raise GaitError(f"{src}: column {tcol!r} must start at 0 (heel contact), got {t_raw[0]:g}")
    median = float(np.median(steps))
    wide = np.flatnonzero(steps > MAX_GAP_FRAMES * median)
    if wide.size:
        k = int(wide[0])
        unit = "%" if tcol == "percent_stride" else " s"
        scale = 100.0 if tcol == "percent_stride" else 1.0
        raise GaitError(
            f"{src}: column {tcol!r} jumps from {scale * t_raw[k]:g}{unit} (row {lines[k]}) to "
            f"{scale * t_raw[k + 1]:g}{unit} (row {lines[k + 1]}), {steps[k] / median:.1f} times the median "
            f"step: a gap of missing frames (at most {MAX_GAP_FRAMES:g} frames are bridged); fill in or "
            "resample the missing rows")
    if tcol == "percent_stride" and t_raw[-1] > 1.0 + 1e-9:
        raise GaitError(
            f"{src}: column 'percent_stride' reaches {100 * t_raw[-1]:g} % (row {lines[-1]}): the file holds "
            "more than one stride; cut it to one stride, 0 % (heel contact) to 100 % (the next heel contact)")
    return tcol, t_raw


def _stride_period(
    src: Path, seconds: np.ndarray | None, meta: dict[str, str], period_s: float | None
) -> tuple[float, str, float | None]:
    """The stride period [s], where it came from (words), and the file's own ``time_s`` span [s] or ``None``.

    Precedence: the caller's ``period_s``, the file's ``# period_s`` header line, the ``time_s`` span, and for
    a ``percent_stride`` file :data:`PAPER_PERIOD_S` (assumed, and said so).
    """
    low, high = PERIOD_RANGE_S
    span = float(seconds[-1] - seconds[0]) if seconds is not None else None
    if span is not None and not math.isfinite(span):
        raise GaitError(f"{src}: column 'time_s' has a missing value in its first or last row")
    of_file = "" if span is None else f"; the file's time_s spans {span:.3f} s"
    if period_s is not None:
        return period_s, f"given (--period / [gait] period_s){of_file}", span
    if "period_s" in meta:
        value = check_range(f"{src}: header period_s", _meta_number(src, meta, "period_s"), low=low,
                            high=high, error=GaitError)
        return value, f"the file's '# period_s' header line{of_file}", span
    if span is not None:
        if not low <= span <= high:
            raise GaitError(
                f"{src}: column 'time_s' spans {span:g} s, but a stride lasts {low:g} to {high:g} s: give "
                "the "
                "stride's period with --period S (or [gait] period_s, or a '# period_s = S' header line) "
                "if the column is in another unit, or cut the file to one stride")
        return span, "the file's time_s span", span
    return PAPER_PERIOD_S, (f"assumed: a percent_stride file has no time base, so mjleg takes the paper's "
                            f"{PAPER_PERIOD_S:g} s; give --period S or a '# period_s = S' header line"), None


#: Uniform samples of an angle for the repetition test, and the similarity that counts as a repeat.
_REPEAT_SAMPLES = 240
_REPEAT_CORRELATION = 0.95
_REPEAT_RMS_FRACTION = 0.15


#: Lags (fractions of the file) searched for a repeat: a repeat after 20 % to 75 % of the file (at least a
#: quarter of the file overlapping itself) means more than one stride, whole (2, 3, 4) or not (1.5).
_REPEAT_LAGS = (0.2, 0.75)


def _repeat_lag(t: np.ndarray, y: np.ndarray) -> float | None:
    """The fraction of the file after which ``y(t)`` repeats itself (the lag of best match among those
    that match, :data:`_REPEAT_LAGS`), or ``None`` (no repeat: one stride)."""
    grid = np.linspace(t[0], t[-1], _REPEAT_SAMPLES, endpoint=False)
    u = np.interp(grid, t, y)
    span = float(np.ptp(u))
    if span <= 0.0:
        return None
    best: tuple[float, float] | None = None
    low, high = (int(round(f * _REPEAT_SAMPLES)) for f in _REPEAT_LAGS)
    for lag in range(low, high + 1):
        a, b = u[:-lag], u[lag:]
        if np.std(a) <= 0.0 or np.std(b) <= 0.0:
            continue
        corr = float(np.corrcoef(a, b)[0, 1])
        rms = float(np.sqrt(np.mean((a - b) ** 2)))
        matches = corr > _REPEAT_CORRELATION and rms < _REPEAT_RMS_FRACTION * span
        if matches and (best is None or rms < best[0]):
            best = (rms, lag / _REPEAT_SAMPLES)
    return None if best is None else best[1]


def _check_single_stride(src: Path, t: np.ndarray, angles: dict[str, np.ndarray]) -> None:
    """Refuse a file whose joint angles all repeat within it at one lag (several strides, or one and a half,
    squeezed into one period)."""
    lags = {j: _repeat_lag(t, y) for j, y in angles.items()}
    found = [lag for lag in lags.values() if lag is not None]
    if lags and len(found) == len(lags) and max(found) - min(found) <= 0.05:
        lag = min(found)
        joints = " and ".join(f"{j} angle" for j in lags)
        raise GaitError(
            f"{src}: the {joints} repeat after {100 * lag:.0f} % of the file: it seems to hold "
            f"{1 / lag:.1f} strides; cut it to one stride (heel contact to the next heel contact), or mjleg "
            "would squeeze them into one period")


def default_gait(**kwargs: object) -> Gait:
    """The embedded Winter (2009) stride, scaled to the paper's 75 kg and 1.06 s (keywords as
    :func:`load_gait`)."""
    return load_gait(None, **kwargs)  # type: ignore[arg-type]


def read_table(path: str | Path | StrideTable | None) -> tuple[Path, list[str], np.ndarray, dict[str, str]]:
    """The raw columns of a stride CSV (``None``: the embedded Winter 2009 stride), unscaled.

    Returns:
        ``(source, header, data, metadata)``: data ``(rows, columns)`` with NaN for empty cells.
    """
    src, header, data, meta, _ = read_table_lines(path)
    return src, header, data, meta


def read_table_lines(
    path: str | Path | StrideTable | None,
) -> tuple[Path, list[str], np.ndarray, dict[str, str], np.ndarray]:
    """As :func:`read_table`, plus the file line number of each data row (1-based, as an editor counts,
    ``#`` and blank lines included): what a message about data row ``i`` must call it (``lines[i]``)."""
    if isinstance(path, StrideTable):
        return Path(path.source), list(path.header), path.data, dict(path.meta), path.lines
    if path is None:
        text = resources.files("mjleg").joinpath("data/winter2009_stride.csv").read_text(encoding="utf-8")
        src = Path("winter2009 (embedded)")
    else:
        src = Path(path)
        text = read_text_file(src, what="gait file", error=GaitError)
    header, data, meta, lines = _read_csv(src, text)
    return src, header, data, meta, lines
