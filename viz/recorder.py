"""Write a replayed stride to a Rerun recording (``.rrd``), headless by default.

:func:`record_stride` is the entry point (``mjleg replay --rrd``). It lays the periodic stride end to end
``strides`` times and writes

* 3D: every MuJoCo body's world pose per frame (``Transform3D`` columns) with the segment meshes (the same
  ``trimesh`` geometry the model is built from), rotor marks and carriage arms as static geometry in the body
  frames; the floor; heel/toe contact points coloured by contact; the lockable parallel springs and carriage
  arms coloured by lock state;
* time series on the same timelines: joint angles, gait vs delivered torque, τ_ss / τ_ps / limit torque, motor
  torque and speed, and — when the plugin pipeline ran — current, voltage, electrical and mechanical power,
  winding temperature, capacitor voltage and battery current;
* events (heel contact, toe-off, lock transitions) as a text log and as state timelines;
* a default blueprint and the metadata (design, motors, gait source, versions) as a document and as recording
  properties.

Every per-frame quantity is buffered by :class:`StrideRecorder` and sent with one ``send_columns`` call per
entity. The file is written to a temporary name in the target folder and renamed when complete, so a failed
run never leaves a truncated ``.rrd`` under the requested name.

Written with any rerun-sdk from 0.41 to 0.47 (``pyproject.toml``); the differences between those releases
are in :mod:`viz.compat`. The physics core (:mod:`mjleg`) never imports this module or Rerun.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import uuid
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from mjleg import __version__ as mjleg_version
from mjleg.errors import MjlegError
from mjleg.files import output_target, replace_atomically
from mjleg.motors import Motor, get_motor
from mjleg.params import LegDesign, check_count
from mjleg.sim.gait import Gait
from mjleg.sim.kinematics import leg_geometry
from mjleg.sim.model import JOINTS, LegGeometry, LegModel, build_model
from mjleg.sim.signals import periodic_edges
from mjleg.sim.trace import StrideTrace

from .annotations import (
    colour_key_markdown,
    metadata_markdown,
    send_follow_point,
    send_joint_axes,
    send_markers,
)
from .channels import change_frames
from .compat import RERUN_VERSION
from .events import send_events, send_notes
from .foot import foot_summary, send_floor_gap
from .forces import send_ground_reaction
from .layout import default_blueprint
from .panels import SeriesBook
from .paths import (
    PIPELINE_QUANTITIES,
    TIMELINE_FRAME,
    TIMELINE_PERCENT,
    TIMELINE_TIME,
    EntityPaths,
)
from .poses import leg_poses
from .scene import (
    log_floor,
    log_geometry,
    log_joint_connectors,
    send_bodies,
    send_contacts,
    send_springs,
)

__all__ = [
    "RECORDED_SAMPLE_PERIOD",
    "RERUN_VERSION",
    "RecordingError",
    "StrideRecorder",
    "pipeline_arrays",
    "first_stance",
    "record_stride",
    "recorded_samples",
]

log = logging.getLogger(__name__)

#: Default period of the recorded per-frame data [s] (:func:`recorded_samples`): 4 ms keeps a 2-stride
#: recording small enough for the viewer to load in its first frames; events keep their exact samples.
RECORDED_SAMPLE_PERIOD = 4e-3

class RecordingError(MjlegError, OSError):
    """The recording could not be written (the message names the path)."""


@dataclasses.dataclass(frozen=True)
class _Columns:
    """One buffered ``send_columns`` call: frame indices (rows) and the component columns."""

    path: str
    frames: np.ndarray
    columns: Any


class StrideRecorder:
    """Buffers a recording and writes it on :meth:`close` (context manager).

    Static data (:meth:`log_static`) and per-frame columns (:meth:`send`, :meth:`send_series`) are kept in
    memory; :meth:`close` opens the sinks (a temporary ``.rrd`` next to ``path``, plus an optional live
    viewer), sends the static data, one ``send_columns`` per entity, then the blueprint, and renames the file
    into place. Leaving the ``with`` block through an exception discards the temporary file.

    Args:
        path: the ``.rrd`` file to write.
        time: simulation time of every frame [s], ``(m,)``.
        period: stride period [s] (for the percent-of-stride timeline).
        paths: entity paths; default :class:`~viz.paths.EntityPaths`.
        application_id: Rerun application id (the viewer groups recordings and blueprints by it).
        recording_name: name shown in the viewer.
        spawn: also spawn a local Rerun viewer and stream to it (needs a display).
        connect: also stream to a running viewer at this gRPC URL (``rerun+http://host:port/proxy``).
        kept: the frames per-frame data is recorded at by default (:attr:`kept`, sorted); default every frame.

    Raises:
        RecordingError: ``path`` is a folder, or both ``spawn`` and ``connect`` are given.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        time: np.ndarray,
        period: float,
        paths: EntityPaths | None = None,
        application_id: str = "mjleg",
        recording_name: str | None = None,
        spawn: bool = False,
        connect: str | None = None,
        kept: np.ndarray | None = None,
    ) -> None:
        self.path = Path(path)
        if self.path.is_dir():
            raise RecordingError(f"cannot write the recording to {self.path}: it is a folder")
        if spawn and connect:
            raise RecordingError(f"{self.path}: pass either spawn or connect, not both")
        self.paths = paths or EntityPaths()
        self.time = np.asarray(time, dtype=float)
        self.period = float(period)
        self.kept = (np.arange(self.time.size) if kept is None
                     else np.unique(np.asarray(kept, dtype=np.int64)))
        if self.kept.size and (self.kept[0] < 0 or self.kept[-1] >= self.time.size):
            raise ValueError(f"{self.path}: recorded frames must be in [0, {self.time.size})")
        self.application_id = application_id
        self.recording_name = recording_name
        self.spawn = spawn
        self.connect = connect
        self.blueprint: rrb.Blueprint | None = None
        self.properties: dict[str, dict[str, Any]] = {}
        self._static: list[tuple[str, Any]] = []
        self._columns: list[_Columns] = []
        self._closed = False

    @property
    def frames(self) -> int:
        """Frames (samples × strides) in the recording."""
        return int(self.time.size)

    # -------------------------------------------------------------------------------------------- buffering

    def log_static(self, path: str, *archetypes: Any) -> None:
        """Buffer static data (geometry, styles, documents) for ``path``."""
        self._static.append((path, archetypes))

    def send(self, path: str, columns: Any, frames: np.ndarray | None = None) -> None:
        """Buffer one ``send_columns`` call.

        Args:
            path: entity path.
            columns: a ``ComponentColumnList`` (e.g. ``rr.Transform3D.columns(...)``) with one row per frame
                of ``frames``.
            frames: frame index of each row; ``None`` means the recorded frames (:attr:`kept`) in order.
        """
        idx = self.kept if frames is None else np.asarray(frames, dtype=np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= self.frames):
            raise ValueError(
                f"{path}: frame indices must be in [0, {self.frames}), got [{idx.min()}, {idx.max()}]"
            )
        self._columns.append(_Columns(path, idx, columns))

    def send_series(
        self,
        path: str,
        values: np.ndarray,
        *,
        names: Sequence[str],
        colors: Sequence[tuple[int, int, int, int]] | None = None,
        widths: Sequence[float] | None = None,
        keys: Sequence[str] | None = None,
    ) -> None:
        """Buffer the scalar series of one plot panel as one entity: ``values`` ``(frames, k)`` (or
        ``(frames,)`` for one series), one value per frame and series, of which the recorded frames
        (:attr:`kept`) are sent, one instance per series.

        The line style (``names``, ``colors``, ``widths`` [UI points]) and the series ``keys`` (``AnyValues``
        ``series_keys``, to find a series by name when reading the file back) are one static chunk: one
        entity per panel instead of one per series keeps the recording to a few chunks.
        """
        values = np.asarray(values, dtype=float)
        if values.ndim == 1:
            values = values[:, None]
        if values.shape != (self.frames, len(names)):
            raise ValueError(f"{path}: expected {(self.frames, len(names))} values, got {values.shape}")
        style: dict[str, Any] = {"names": list(names)}
        if colors is not None:
            style["colors"] = np.asarray(colors, np.uint8)
        if widths is not None:
            style["widths"] = np.asarray(widths, np.float32)
        static: list[Any] = [rr.SeriesLines(**style)]
        if keys is not None:
            static.append(rr.AnyValues(series_keys=list(keys)))
        self.log_static(path, *static)
        self.send(path, rr.Scalars.columns(scalars=values[self.kept]))

    def property(self, name: str, **values: Any) -> None:
        """Add a recording property (shown in the viewer's recording info; JSON-able scalars or strings)."""
        self.properties.setdefault(name, {}).update(values)

    # -------------------------------------------------------------------------------------------- writing

    def _indexes(self, frames: np.ndarray) -> list[rr.TimeColumn]:
        t = self.time[frames]
        nanos = np.round(t * 1e9).astype(np.int64).astype("timedelta64[ns]")  # exact, not truncated
        percent_x100 = np.round(t / self.period * 1e4).astype(np.int64)
        return [
            rr.TimeColumn(TIMELINE_TIME, duration=nanos),
            rr.TimeColumn(TIMELINE_FRAME, sequence=frames),
            rr.TimeColumn(TIMELINE_PERCENT, sequence=percent_x100),
        ]

    def _temp_path(self) -> Path:
        target = output_target(self.path)  # a symbolic link: written through to its target
        tmp = target.parent / f".{target.name}.{uuid.uuid4().hex[:12]}.tmp"
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            with open(tmp, "xb"):  # created with the umask's permissions (mkstemp would give 0600)
                pass
        except OSError as exc:
            raise RecordingError(
                f"cannot write the recording to {self.path}: {exc.strerror or exc}"
            ) from None
        return tmp

    def close(self) -> Path:
        """Write everything to ``path`` (atomically) and to the live viewer if one was requested.

        Returns:
            The path written.

        Raises:
            RecordingError: the file cannot be written or renamed.
        """
        if self._closed:
            return self.path
        self._closed = True
        tmp = self._temp_path()
        try:
            rec = rr.RecordingStream(self.application_id, recording_id=uuid.uuid4().hex, send_properties=True)
            sinks: list[Any] = [rr.FileSink(str(tmp))]
            if self.spawn:
                rr.spawn(connect=False, recording=rec)  # starts the viewer process only
                sinks.append(rr.GrpcSink())
            elif self.connect:
                sinks.append(rr.GrpcSink(self.connect))
            rec.set_sinks(*sinks)
            if self.recording_name:
                rec.send_recording_name(self.recording_name)
            for name, values in self.properties.items():
                rec.send_property(name, rr.AnyValues(**values))
            for path, archetypes in self._static:
                rec.log(path, *archetypes, static=True, strict=True)
            for c in self._columns:
                rec.send_columns(c.path, indexes=self._indexes(c.frames), columns=c.columns, strict=True)
            if self.blueprint is not None:
                # After the data, as the active and default blueprint ("Reset blueprint" returns to it).
                rec.send_blueprint(self.blueprint, make_active=True, make_default=True)
            rec.flush()
            rec.disconnect()
            replace_atomically(tmp, self.path)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise RecordingError(f"cannot write the recording to {self.path}: {exc}") from None
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        finally:
            self._static.clear()
            self._columns.clear()
        return self.path

    def __enter__(self) -> StrideRecorder:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self._closed = True
            self._static.clear()
            self._columns.clear()


# ------------------------------------------------------------------------------------------------ content


def pipeline_arrays(electrical: Any) -> dict[str, np.ndarray]:
    """Named arrays of a plugin-pipeline result, found defensively.

    Accepts ``None`` (no arrays), a mapping ``{name: array}``, or any object with an ``arrays()`` method (the
    :class:`mjleg.electrical.pipeline.PipelineResult` gives ``"<stage>/<joint or mode>/<quantity>"``) or an
    ``arrays``
    mapping attribute. Anything else gives no arrays (logged at WARNING level).
    """
    if electrical is None:
        return {}
    source: Any = electrical
    if not isinstance(source, Mapping):
        attr = getattr(electrical, "arrays", None)
        if callable(attr):
            source = attr()
        elif isinstance(attr, Mapping):
            source = attr
        else:
            log.warning(
                "electrical result %s has no arrays; recording without electrical series",
                type(electrical).__name__,
            )
            return {}
    out = {}
    for key, value in dict(source).items():
        try:
            arr = np.asarray(value)
        except Exception as exc:  # noqa: BLE001 - foreign plugin data; skip what is not an array
            log.debug("electrical entry %r is not an array (%s); not recorded", key, exc)
            continue
        if arr.ndim == 1 and np.issubdtype(arr.dtype, np.number):
            out[str(key)] = arr.astype(float)
    return out


def _step(trace: StrideTrace, sample_period: float) -> int:
    return max(1, int(round(sample_period / trace.timestep))) if sample_period > 0 else 1


def recorded_samples(trace: StrideTrace, sample_period: float = RECORDED_SAMPLE_PERIOD) -> np.ndarray:
    """Sample indices of one stride that per-frame data is recorded at: every k-th sample,
    k = max(1, round(sample_period / trace.timestep)) (every sample for ``sample_period`` = 0), and every
    sample where a joint's lock state or the heel or toe contact changes, so the 3D scene changes colour at
    the exact sample. Sorted, unique, starting at 0."""
    n = trace.time.size
    step = _step(trace, sample_period)
    changes = [change_frames(c) for c in (
        *(trace.joint(j).lock_state for j in JOINTS), trace.heel_contact, trace.toe_contact)]
    return np.unique(np.concatenate([np.arange(0, n, step), *changes]).astype(np.int64))


def first_stance(trace: StrideTrace) -> tuple[float, float]:
    """(start, end) of the first recorded stance phase on ``sim_time`` [s]: from the first sample (the heel
    contact the stride starts at) to the first toe-off (falling edge of the toe contact); the whole stride
    when the toe never leaves the floor."""
    _, toe_off = periodic_edges(trace.toe_contact)
    end = float(trace.time[int(toe_off[0])]) if toe_off.size else float(trace.time[-1])
    return float(trace.time[0]), end


def _knee_first(item: tuple[str, np.ndarray]) -> tuple[int, str]:
    """Sort key of a pipeline array: the knee's before the ankle's (as in every panel), then by name."""
    parts = item[0].split("/")
    return (0 if "knee" in parts else 1 if "ankle" in parts else 2), item[0]


def record_stride(
    path: str | os.PathLike[str],
    trace: StrideTrace,
    *,
    design: LegDesign,
    gait: Gait,
    electrical: Any = None,
    strides: int = 1,
    spawn: bool = False,
    connect: str | None = None,
    leg_model: LegModel | None = None,
    geometry: LegGeometry | None = None,
    paths: EntityPaths | None = None,
    notes: Sequence[Any] = (),
    markers: Sequence[Any] = (),
    title: str = "mjleg stride replay",
    check_markdown: str | None = None,
    sample_period: float = RECORDED_SAMPLE_PERIOD,
    catalogue: Mapping[str, Motor] | None = None,
    active_tab: str = "Mechanics",
) -> Path:
    """Write a Rerun recording of ``trace`` repeated ``strides`` times to ``path`` (no viewer needed).

    Args:
        path: ``.rrd`` file to write (parent folders are created); written atomically.
        trace: one periodic stride from :func:`mjleg.sim.rollout.simulate_design`.
        design: the design the trace was simulated with (model, metadata).
        gait: the gait it was simulated on (thigh pose, hip progression, source).
        electrical: plugin-pipeline result (e.g. :func:`mjleg.electrical.energy.run_electrical`), a mapping
        of arrays, or
            ``None``; its per-joint arrays are recorded when present (see :func:`pipeline_arrays`).
        strides: strides laid end to end (>= 1); the 3D leg advances ``gait.stride_length`` per stride.
        spawn: also spawn a local viewer and stream to it (needs a display).
        connect: also stream to the viewer at this gRPC URL, e.g. ``rerun+http://127.0.0.1:9876/proxy``.
        leg_model: a one-leg model of ``design`` (built with the trace's timestep if omitted).
        geometry: segment geometry the model was built with; default: the gait's
            (:func:`mjleg.sim.kinematics.leg_geometry`).
        paths: entity paths; default :class:`~viz.paths.EntityPaths`.
        notes: extra time-stamped text events, each with ``time`` (since the start of the stride [s]),
            ``path`` (entity path), ``text`` and ``level`` attributes, e.g.
            :func:`mjleg.checks.lock_timing.rerun_entries`; logged as ``TextLog`` rows in every recorded
            stride. Notes under ``events/foot`` replace the recorder's own heel-contact/toe-off rows, notes
            under
            ``events/lock`` its lock-transition rows, so each event is logged once.
        markers: time markers of another source, each with ``time`` (since the start of the stride [s]) and
            ``label`` attributes, e.g. the gait data's own heel contact and toe-off
            (:func:`mjleg.checks.lock_timing.rerun_markers`): a state timeline, an event row and a point on
            each joint-angle panel per stride.
        title: title of the metadata document and of the recording.
        check_markdown: a check's verdict and criteria (markdown), shown in its own tab, opened first.
        sample_period: period of the recorded per-frame data [s] (3D poses, time series): every k-th sample
            of the trace, k = round(sample_period / timestep) >= 1, plus every sample where a lock or contact
            state changes (:func:`recorded_samples`); 0 records every sample. Events, notes and state
            timelines are always at their exact samples.
        catalogue: user motors extending the built-in catalogue (the design's motors are looked up there,
            for the model and the recording's motor metadata).
        active_tab: the time-series tab the recording opens on (``Mechanics``, ``Motor``, ``Energy``,
            ``Supply``).

    Returns:
        The path written.

    Raises:
        RecordingError: the file cannot be written (the message names the path), or spawn and connect are
            both set.
        ValueError: ``strides`` < 1, ``sample_period`` < 0, or the electrical arrays do not match the trace.
    """
    check_count("strides", strides, low=1, error=ValueError)
    if not sample_period >= 0.0:
        raise ValueError(f"sample_period must be >= 0 s, got {sample_period!r}")
    geometry = geometry or leg_geometry(gait)
    if leg_model is None:
        leg_model = build_model(design, timestep=min(max(trace.timestep, 1e-4), 5e-3), geometry=geometry,
                                catalogue=catalogue)
    if leg_model.n_legs != 1:
        raise ValueError(f"record_stride needs a one-leg model, got {leg_model.n_legs} legs")
    p = paths or EntityPaths()
    n = trace.time.size
    time = np.tile(trace.time, strides) + np.repeat(np.arange(strides) * trace.period, n)
    rep = lambda a: np.tile(np.asarray(a), strides)  # noqa: E731 - periodic series over the strides

    motors = {j: dataclasses.asdict(get_motor(design.joint(j).motor, catalogue)) for j in JOINTS}
    versions = {
        "mjleg": mjleg_version,
        "rerun-sdk": RERUN_VERSION,
        **{k: str(v) for k, v in trace.meta.get("versions", {}).items() if k != "mjleg"},
    }
    name = (
        f"{title}: knee {design.knee.config.value}/{design.knee.motor}, "
        f"ankle {design.ankle.config.value}/{design.ankle.motor}, {strides} stride(s)"
    )
    samples = recorded_samples(trace, sample_period)
    recorder = StrideRecorder(
        path, time=time, period=trace.period, paths=p, recording_name=name, spawn=spawn, connect=connect,
        kept=(np.arange(strides)[:, None] * n + samples[None, :]).ravel(),
    )
    with recorder:
        # ---- 3D scene
        poses = leg_poses(leg_model, trace, gait, strides=strides)
        recorder.log_static(p.world, rr.ViewCoordinates.RIGHT_HAND_Z_UP)
        xs = poses.position[..., 0]
        log_floor(recorder, (float(xs.min()) - 0.5, float(xs.max()) + 0.6))
        log_geometry(recorder, leg_model, geometry)
        log_joint_connectors(recorder, geometry)
        send_follow_point(recorder, poses.hip, period=trace.period, stride_length=gait.stride_length)
        send_bodies(recorder, poses)
        send_contacts(recorder, trace, poses, leg_model, strides)
        send_ground_reaction(recorder, trace, gait, poses, strides)
        foot = foot_summary(trace, gait)
        stance = np.ones(n, bool) if foot.stance is None else foot.stance  # the foot panel: stance only
        send_floor_gap(recorder, foot, poses, leg_model, strides)
        send_springs(recorder, trace, poses, strides)
        send_notes(recorder, trace, notes, strides)
        send_joint_axes(recorder, leg_model)

        # ---- time series: one entity per panel, its series the instances
        book = SeriesBook(p)
        if markers:
            book.reserve_legend(p.group("angle"), len(JOINTS))  # send_markers: a cross per joint

        def scalars(group: str, owner: str, sname: str, values: np.ndarray, label: str, *,
                    reference: bool = False) -> None:
            # None: already recorded, e.g. the copper loss of the motor and of the thermal stage
            if book.add(group, owner, sname, values, label, reference=reference) is None:
                log.debug("%s %s/%s already recorded; %s not recorded twice", group, owner, sname, label)

        for j in JOINTS:
            jt = trace.joint(j)
            scalars("angle", j, "reference", np.degrees(jt.reference_angle), f"{j} gait (wide)",
                    reference=True)
            scalars("angle", j, "angle", np.degrees(jt.angle), f"{j} MuJoCo (thin)")
            scalars("torque", j, "gait", jt.gait_torque, f"{j} gait (wide)", reference=True)
            scalars("torque", j, "delivered", jt.delivered_torque, f"{j} delivered (thin)")
            scalars("spring", j, "series", jt.series_torque, f"{j} τ_ss series spring")
            scalars("spring", j, "parallel", jt.parallel_torque, f"{j} τ_ps parallel spring")
            if j == "knee" or np.any(jt.limit_torque):
                scalars("spring", j, "limit", jt.limit_torque, f"{j} end stop (K_p2)")
            scalars("motor_torque", j, "torque", jt.motor_torque, f"{j} τ_mot (MuJoCo)")
            scalars("motor_speed", j, "speed", jt.motor_speed, f"{j} ω_mot")
            scalars("state_code", j, "lock", jt.lock_state,
                    f"{j} lock (0 free, 1 armed, 2 locked, 3 fixed)")
        for point, height in foot.heights.items():
            scalars("foot", "foot", point, 1e3 * np.where(stance, height, np.nan), f"{point} sphere")
        scalars("state_code", "foot", "heel", trace.heel_contact.astype(float), "heel contact (0 off, 1 on)")
        scalars("state_code", "foot", "toe", trace.toe_contact.astype(float), "toe contact (0 off, 1 on)")

        extra = pipeline_arrays(electrical)
        other: dict[str, np.ndarray] = {}
        for key, arr in sorted(extra.items(), key=_knee_first):
            if arr.shape != (n,):
                raise ValueError(f"electrical array {key!r} has shape {arr.shape}, the trace {n} samples")
            parts = key.split("/")
            quantity = parts[-1]
            owner = parts[-2] if len(parts) >= 3 else parts[0]
            if not np.any(np.isfinite(arr)):
                log.debug("electrical array %r has no finite value; not recorded", key)
                continue
            if quantity in PIPELINE_QUANTITIES:
                group, sname = PIPELINE_QUANTITIES[quantity]
                scalars(group, owner, sname, arr,
                        f"{owner.replace('_', ' ')} {quantity.replace('_', ' ')} ({parts[0]})")
            else:
                other[f"{p.pipeline}/{key}"] = arr

        series: list[str] = []
        for origin, members in book.by_panel().items():
            recorder.send_series(
                origin,
                np.column_stack([rep(s.values) for s in members]),
                names=[s.label for s in members],
                colors=[s.color for s in members],
                widths=[s.width for s in members],
                keys=[s.key for s in members],
            )
            series += [f"{origin}: {s.key}" for s in members]
        for ep, arr in other.items():
            recorder.send_series(ep, rep(arr), names=[ep.removeprefix(f"{p.pipeline}/")])
            series.append(ep)

        # ---- events, state timelines, markers and the colour key
        own_contacts = not any(str(note.path).startswith(f"{p.events}/foot") for note in notes)
        own_locks = not any(str(note.path).startswith(f"{p.events}/lock") for note in notes)
        send_events(recorder, trace, strides, gait, contacts=own_contacts, locks=own_locks)
        send_markers(recorder, trace, markers, strides)
        recorder.log_static(p.legend, rr.TextDocument(colour_key_markdown(), media_type="text/markdown"))
        if check_markdown is not None:
            recorder.log_static(p.check, rr.TextDocument(check_markdown, media_type="text/markdown"))

        # ---- metadata and layout
        recorder.log_static(
            p.meta,
            rr.TextDocument(
                metadata_markdown(trace, design, gait, motors, strides, versions, series, title=title,
                                  sample_step=_step(trace, sample_period), foot=foot.caption()),
                media_type="text/markdown",
            ),
        )
        recorder.property(
            "mjleg",
            design_json=json.dumps(design.to_dict()),
            knee_motor=design.knee.motor,
            ankle_motor=design.ankle.motor,
            gait_source=gait.source,
            kinematics=gait.kinematics,
            torques=gait.torques,
            strides=strides,
            samples_per_stride=n,
            period_s=trace.period,
            **{f"version_{k}": v for k, v in versions.items()},
        )
        recorder.blueprint = default_blueprint(
            p,
            book.panels(strides=strides),
            hip_start=tuple(poses.hip[0]),
            other_arrays=bool(other),
            check_document=check_markdown is not None,
            stance=first_stance(trace),
            scene_caption=foot.caption(),
            active_tab=active_tab,
        )
    return recorder.path


