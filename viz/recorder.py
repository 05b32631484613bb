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

Pinned to rerun-sdk 0.41 (``pyproject.toml``): the columnar and blueprint APIs used here changed between
releases. The physics core (:mod:`mjleg`) never imports this module or Rerun.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import uuid
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from mjleg import __version__ as mjleg_version
from mjleg.errors import MjlegError
from mjleg.files import replace_atomically
from mjleg.motors import get_motor
from mjleg.params import LegDesign
from mjleg.sim.gait import Gait
from mjleg.sim.kinematics import leg_geometry
from mjleg.sim.lock import LockState
from mjleg.sim.model import JOINTS, LegGeometry, LegModel, build_model, segment_meshes
from mjleg.sim.trace import StrideTrace

from .annotations import (
    CONTACT_COLORS,
    LOCK_COLORS,
    colour_key_markdown,
    metadata_markdown,
    send_joint_axes,
    send_markers,
)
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
from .poses import LegPoses, leg_poses, quat_wxyz_to_xyzw

__all__ = ["RERUN_VERSION", "RecordingError", "StrideRecorder", "record_stride", "pipeline_arrays"]

log = logging.getLogger(__name__)

#: Version of the Rerun SDK the recording is written with.
RERUN_VERSION: str = rr.__version__

_MJ_MESH, _MJ_BOX, _MJ_CAPSULE = (
    int(mujoco.mjtGeom.mjGEOM_MESH),
    int(mujoco.mjtGeom.mjGEOM_BOX),
    int(mujoco.mjtGeom.mjGEOM_CAPSULE),
)

_CONTACT_COLORS = CONTACT_COLORS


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

    Static data (:meth:`log_static`) and per-frame columns (:meth:`send`, :meth:`send_scalars`) are kept in
    memory; :meth:`close` opens the sinks (a temporary ``.rrd`` next to ``path``, plus an optional live
    viewer), sends the blueprint, the static data, one ``send_columns`` per entity, and renames the file
    into place.
    Leaving the ``with`` block through an exception discards the temporary file.

    Args:
        path: the ``.rrd`` file to write.
        time: simulation time of every frame [s], ``(m,)``.
        period: stride period [s] (for the percent-of-stride timeline).
        paths: entity paths; default :class:`~viz.paths.EntityPaths`.
        application_id: Rerun application id (the viewer groups recordings and blueprints by it).
        recording_name: name shown in the viewer.
        spawn: also spawn a local Rerun viewer and stream to it (needs a display).
        connect: also stream to a running viewer at this gRPC URL (``rerun+http://host:port/proxy``).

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
    ) -> None:
        self.path = Path(path)
        if self.path.is_dir():
            raise RecordingError(f"cannot write the recording to {self.path}: it is a folder")
        if spawn and connect:
            raise RecordingError(f"{self.path}: pass either spawn or connect, not both")
        self.paths = paths or EntityPaths()
        self.time = np.asarray(time, dtype=float)
        self.period = float(period)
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
            columns: a ``ComponentColumnList`` (e.g. ``rr.Transform3D.columns(...)``) with one row per frame.
            frames: frame index of each row; ``None`` means every frame in order.
        """
        idx = np.arange(self.frames) if frames is None else np.asarray(frames, dtype=np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= self.frames):
            raise ValueError(
                f"{path}: frame indices must be in [0, {self.frames}), got [{idx.min()}, {idx.max()}]"
            )
        self._columns.append(_Columns(path, idx, columns))

    def send_scalars(
        self, path: str, values: np.ndarray, *, name: str, color: tuple[int, int, int, int] | None = None
    ) -> None:
        """Buffer a scalar series with one value per frame and its line style.

        The style is sent in the same columns as the values (one chunk per series instead of a static chunk
        plus a temporal one: fewer chunks load faster in the viewer).
        """
        values = np.asarray(values, dtype=float)
        if values.shape != (self.frames,):
            raise ValueError(f"{path}: expected {self.frames} values, got shape {values.shape}")
        style: dict[str, Any] = {"names": [name] * self.frames}
        if color is not None:
            style["colors"] = np.tile(np.asarray(color, np.uint8), (self.frames, 1))
        self.send(path, [*rr.Scalars.columns(scalars=values), *rr.SeriesLines.columns(**style)])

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
        tmp = self.path.parent / f".{self.path.name}.{uuid.uuid4().hex[:12]}.tmp"
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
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
            rec.set_sinks(*sinks, default_blueprint=self.blueprint)
            if self.recording_name:
                rec.send_recording_name(self.recording_name)
            for name, values in self.properties.items():
                rec.send_property(name, rr.AnyValues(**values))
            for path, archetypes in self._static:
                rec.log(path, *archetypes, static=True, strict=True)
            for c in self._columns:
                rec.send_columns(c.path, indexes=self._indexes(c.frames), columns=c.columns, strict=True)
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


def _geom_user_transform(model: Any, g: int) -> tuple[np.ndarray, np.ndarray]:
    """Position and (w,x,y,z) quaternion of mesh geom ``g`` as written in the MJCF (compiled pose without
    MuJoCo's re-centring of the mesh on its inertial frame), so the original trimesh vertices can be used."""
    gq = np.asarray(model.geom_quat[g], float)
    gp = np.asarray(model.geom_pos[g], float)
    mid = int(model.geom_dataid[g])
    mq = np.asarray(model.mesh_quat[mid], float)
    mp = np.asarray(model.mesh_pos[mid], float)
    q_inv = np.zeros(4)
    mujoco.mju_negQuat(q_inv, mq)
    q = np.zeros(4)
    mujoco.mju_mulQuat(q, gq, q_inv)
    r = np.zeros(9)
    mujoco.mju_quat2Mat(r, q)
    return gp - r.reshape(3, 3) @ mp, q


def _rgba(model: Any, g: int) -> tuple[int, int, int, int]:
    return tuple(int(round(255 * c)) for c in model.geom_rgba[g])  # type: ignore[return-value]


def _log_geometry(recorder: StrideRecorder, leg_model: LegModel, geometry: LegGeometry) -> None:
    """Static geometry of every visual geom (group 1) in its body frame."""
    m = leg_model.model
    p = recorder.paths
    prefix = leg_model.prefix[0]
    meshes = segment_meshes(geometry)
    for g in range(m.ngeom):
        body = int(m.geom_bodyid[g])
        if body == 0 or int(m.geom_group[g]) != 1:
            continue
        bname = m.body(body).name.removeprefix(prefix)
        gname = m.geom(g).name.removeprefix(prefix)
        path = p.geom(bname, gname)
        gtype = int(m.geom_type[g])
        rgba = _rgba(m, g)
        if gtype == _MJ_MESH:
            mesh_name = m.mesh(int(m.geom_dataid[g])).name.removeprefix(prefix)
            tm = meshes[mesh_name]
            pos, quat = _geom_user_transform(m, g)
            recorder.log_static(
                path,
                rr.Transform3D(translation=pos, quaternion=quat_wxyz_to_xyzw(quat)),
                rr.Mesh3D(
                    vertex_positions=np.asarray(tm.vertices, np.float32),
                    triangle_indices=np.asarray(tm.faces, np.uint32),
                    vertex_normals=np.asarray(tm.vertex_normals, np.float32),
                    albedo_factor=rgba,
                ),
            )
        elif gtype == _MJ_BOX:
            recorder.log_static(
                path,
                rr.Transform3D(translation=m.geom_pos[g], quaternion=quat_wxyz_to_xyzw(m.geom_quat[g])),
                rr.Boxes3D(half_sizes=[m.geom_size[g]], colors=[rgba], fill_mode="solid"),
            )
        elif gtype == _MJ_CAPSULE:
            radius, half = float(m.geom_size[g][0]), float(m.geom_size[g][1])
            # MuJoCo capsules are centred on the geom frame along its z axis; Rerun's start at the origin.
            recorder.log_static(
                path,
                rr.Transform3D(translation=m.geom_pos[g], quaternion=quat_wxyz_to_xyzw(m.geom_quat[g])),
                rr.Capsules3D(lengths=[2 * half], radii=[radius], translations=[[0, 0, -half]]),
            )
        else:
            log.debug("geom %s of type %s not drawn", gname, mujoco.mjtGeom(gtype).name)


def _change_frames(codes: np.ndarray) -> np.ndarray:
    """Frames where ``codes`` differs from the previous frame (frame 0 always included)."""
    codes = np.asarray(codes)
    if codes.size == 0:
        return np.zeros(0, np.int64)
    return np.flatnonzero(np.r_[True, codes[1:] != codes[:-1]])


def _edges(flag: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rising and falling edges of a periodic boolean series (indices where the new value starts)."""
    f = np.asarray(flag, bool)
    prev = np.roll(f, 1)
    return np.flatnonzero(f & ~prev), np.flatnonzero(~f & prev)


def _zigzag(ends: np.ndarray, *, coils: int = 6, width: float = 0.012) -> np.ndarray:
    """Zig-zag spring polylines between ``ends[:, 0]`` and ``ends[:, 1]`` (``(m, 2, 3)``), shape
    ``(m, 2 coils + 3, 3)``, wiggling in the sagittal (x–z) plane."""
    a, b = ends[:, 0], ends[:, 1]
    axis = b - a
    length = np.linalg.norm(axis, axis=1, keepdims=True)
    e = axis / np.maximum(length, 1e-9)
    normal = np.cross(e, np.array([0.0, 1.0, 0.0]))
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-9)
    k = 2 * coils + 3
    s = np.linspace(0.0, 1.0, k)
    wiggle = np.zeros(k)
    wiggle[2:-2] = np.where(np.arange(k - 4) % 2 == 0, 1.0, -1.0)
    return a[:, None] + s[None, :, None] * axis[:, None] + width * wiggle[None, :, None] * normal[:, None]


def _floor(
    recorder: StrideRecorder, x_range: tuple[float, float], *, half_width: float = 0.4, spacing: float = 0.25
) -> None:
    x0, x1 = x_range
    y0, y1 = -half_width, half_width
    verts = np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]], np.float32)
    recorder.log_static(
        recorder.paths.floor,
        rr.Mesh3D(
            vertex_positions=verts,
            triangle_indices=[[0, 1, 2], [0, 2, 3]],
            vertex_normals=np.tile([0.0, 0.0, 1.0], (4, 1)),
            albedo_factor=(205, 205, 210, 255),
        ),
    )
    xs = np.arange(math.floor(x0 / spacing) * spacing, x1 + 1e-9, spacing)
    ys = np.arange(math.ceil(y0 / spacing) * spacing, y1 + 1e-9, spacing)
    lines = [[[x, y0, 1e-4], [x, y1, 1e-4]] for x in xs if x0 <= x <= x1]
    lines += [[[x0, y, 1e-4], [x1, y, 1e-4]] for y in ys]
    recorder.log_static(
        f"{recorder.paths.floor}/grid", rr.LineStrips3D(lines, colors=[(165, 165, 172, 255)], radii=[0.0015])
    )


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
            stride.
            Notes under ``events/foot`` replace the recorder's own heel-contact/toe-off rows, notes under
            ``events/lock`` its lock-transition rows, so each event is logged once.
        markers: time markers of another source, each with ``time`` (since the start of the stride [s]) and
            ``label`` attributes, e.g. the gait data's own heel contact and toe-off
            (:func:`mjleg.checks.lock_timing.rerun_markers`): a state timeline, an event row and a point on
            each joint-angle panel per stride.
        title: title of the metadata document and of the recording.
        check_markdown: a check's verdict and criteria (markdown), shown in its own tab, opened first.

    Returns:
        The path written.

    Raises:
        RecordingError: the file cannot be written (the message names the path), or spawn and connect are
            both set.
        ValueError: ``strides`` < 1 or the electrical arrays do not match the trace.
    """
    if not isinstance(strides, int) or strides < 1:
        raise ValueError(f"strides must be an integer >= 1, got {strides!r}")
    geometry = geometry or leg_geometry(gait)
    if leg_model is None:
        leg_model = build_model(design, timestep=min(max(trace.timestep, 1e-4), 5e-3), geometry=geometry)
    if leg_model.n_legs != 1:
        raise ValueError(f"record_stride needs a one-leg model, got {leg_model.n_legs} legs")
    p = paths or EntityPaths()
    n = trace.time.size
    time = np.tile(trace.time, strides) + np.repeat(np.arange(strides) * trace.period, n)
    rep = lambda a: np.tile(np.asarray(a), strides)  # noqa: E731 - periodic series over the strides

    motors = {j: dataclasses.asdict(get_motor(design.joint(j).motor)) for j in JOINTS}
    versions = {
        "mjleg": mjleg_version,
        "rerun-sdk": RERUN_VERSION,
        **{k: str(v) for k, v in trace.meta.get("versions", {}).items() if k != "mjleg"},
    }
    name = (
        f"{title}: knee {design.knee.config.value}/{design.knee.motor}, "
        f"ankle {design.ankle.config.value}/{design.ankle.motor}, {strides} stride(s)"
    )
    recorder = StrideRecorder(
        path, time=time, period=trace.period, paths=p, recording_name=name, spawn=spawn, connect=connect
    )
    with recorder:
        # ---- 3D scene
        poses = leg_poses(leg_model, trace, gait, strides=strides)
        recorder.log_static(p.world, rr.ViewCoordinates.RIGHT_HAND_Z_UP)
        xs = poses.position[..., 0]
        _floor(recorder, (float(xs.min()) - 0.5, float(xs.max()) + 0.6))
        _log_geometry(recorder, leg_model, geometry)
        _send_bodies(recorder, poses)
        _send_contacts(recorder, trace, poses, leg_model, strides)
        send_ground_reaction(recorder, trace, gait, poses, strides)
        _send_springs(recorder, trace, poses, strides)
        _send_notes(recorder, trace, notes, strides)
        send_joint_axes(recorder, leg_model)

        # ---- time series
        book = SeriesBook(p)
        series: list[str] = []

        def scalars(group: str, owner: str, sname: str, values: np.ndarray, label: str) -> None:
            added = book.add(group, owner, sname, values, label)
            if added is None:  # the same quantity from a second stage (e.g. copper loss in motor and thermal)
                log.debug("%s/%s/%s already recorded; %s not recorded twice", group, owner, sname, label)
                return
            recorder.send_scalars(added.path, rep(values), name=label, color=added.color)
            series.append(added.path)

        for j in JOINTS:
            jt = trace.joint(j)
            scalars("angle", j, "angle", np.degrees(jt.angle), f"{j} angle (MuJoCo)")
            scalars("angle", j, "reference", np.degrees(jt.reference_angle), f"{j} gait reference")
            scalars("torque", j, "gait", jt.gait_torque, f"{j} gait moment")
            scalars("torque", j, "delivered", jt.delivered_torque, f"{j} delivered")
            scalars("spring", j, "series", jt.series_torque, f"{j} τ_ss series spring")
            scalars("spring", j, "parallel", jt.parallel_torque, f"{j} τ_ps parallel spring")
            if j == "knee" or np.any(jt.limit_torque):
                scalars("spring", j, "limit", jt.limit_torque, f"{j} end stop (K_p2)")
            scalars("motor_torque", j, "torque", jt.motor_torque, f"{j} τ_mot (MuJoCo)")
            scalars("motor_speed", j, "speed", jt.motor_speed, f"{j} ω_mot")
            scalars("state_code", j, "lock", jt.lock_state,
                    f"{j} lock (0 free, 1 armed, 2 locked, 3 fixed)")
        scalars("state_code", "foot", "heel", trace.heel_contact.astype(float), "heel contact (0 off, 1 on)")
        scalars("state_code", "foot", "toe", trace.toe_contact.astype(float), "toe contact (0 off, 1 on)")

        extra = pipeline_arrays(electrical)
        other_arrays = False
        for key, arr in sorted(extra.items()):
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
                ep = f"{p.pipeline}/{key}"
                recorder.send_scalars(ep, rep(arr), name=key)
                series.append(ep)
                other_arrays = True

        # ---- events, state timelines, markers and the colour key
        own_contacts = not any(str(note.path).startswith(f"{p.events}/foot") for note in notes)
        own_locks = not any(str(note.path).startswith(f"{p.events}/lock") for note in notes)
        _send_events(recorder, trace, strides, gait, contacts=own_contacts, locks=own_locks)
        send_markers(recorder, trace, markers, strides)
        recorder.log_static(p.legend, rr.TextDocument(colour_key_markdown(), media_type="text/markdown"))
        if check_markdown is not None:
            recorder.log_static(p.check, rr.TextDocument(check_markdown, media_type="text/markdown"))

        # ---- metadata and layout
        recorder.log_static(
            p.meta,
            rr.TextDocument(
                metadata_markdown(trace, design, gait, motors, strides, versions, series, title=title),
                media_type="text/markdown",
            ),
        )
        recorder.property(
            "mjleg",
            design_json=json.dumps(design.to_dict()),
            knee_motor=design.knee.motor,
            ankle_motor=design.ankle.motor,
            gait_source=gait.source,
            strides=strides,
            samples_per_stride=n,
            period_s=trace.period,
            **{f"version_{k}": v for k, v in versions.items()},
        )
        recorder.blueprint = default_blueprint(
            p,
            book.panels(),
            hip_start=tuple(poses.hip[0]),
            other_arrays=other_arrays,
            check_document=check_markdown is not None,
        )
    return recorder.path


def _send_bodies(recorder: StrideRecorder, poses: LegPoses) -> None:
    for i, body in enumerate(poses.bodies):
        recorder.send(
            recorder.paths.body(body),
            rr.Transform3D.columns(translation=poses.position[:, i], quaternion=poses.quaternion_xyzw[:, i]),
        )


def _send_contacts(
    recorder: StrideRecorder, trace: StrideTrace, poses: LegPoses, leg_model: LegModel, strides: int
) -> None:
    m = leg_model.model
    prefix = leg_model.prefix[0]
    radii = [float(m.geom_size[m.geom(prefix + g).id][0]) for g in ("heel", "toe")]
    heel = np.tile(trace.heel_contact, strides).astype(bool)
    toe = np.tile(trace.toe_contact, strides).astype(bool)
    frames = recorder.frames
    positions = np.stack([poses.heel, poses.toe], axis=1).reshape(-1, 3)
    on = np.stack([heel, toe], axis=1).reshape(-1)
    colors = np.array([_CONTACT_COLORS[bool(c)] for c in (True, False)], np.uint8)[np.where(on, 0, 1)]
    path = recorder.paths.contacts
    recorder.log_static(path, rr.Points3D.from_fields(radii=radii, labels=["heel", "toe"], show_labels=False))
    recorder.send(path, rr.Points3D.columns(positions=positions, colors=colors).partition(np.full(frames, 2)))


def _send_springs(recorder: StrideRecorder, trace: StrideTrace, poses: LegPoses, strides: int) -> None:
    for j in JOINTS:
        jt = trace.joint(j)
        code = np.tile(jt.lock_state, strides).astype(int)
        colors = np.array([LOCK_COLORS.get(int(c), (0, 0, 0, 255)) for c in range(4)], np.uint8)[
            np.clip(code, 0, 3)
        ]
        load = np.abs(np.tile(jt.parallel_torque, strides))
        peak = float(load.max()) or 1.0
        radii = (0.002 + 0.004 * load / peak).astype(np.float32)
        path = recorder.paths.spring(j)
        names = [s.name.lower() for s in LockState]
        labels = [f"{j} spring: {names[int(c)]}" for c in np.clip(code, 0, 3)]
        recorder.log_static(path, rr.LineStrips3D.from_fields(show_labels=True))
        recorder.send(
            path,
            rr.LineStrips3D.columns(
                strips=_zigzag(poses.spring[j]), colors=colors, radii=radii, labels=labels
            ),
        )
        # The carriage arm takes the lock colour too (only where the state changes: latest-at holds it).
        changes = _change_frames(code)
        recorder.send(
            recorder.paths.geom(f"{j}_carriage", f"{j}_carriage_arm"),
            rr.Capsules3D.columns(colors=colors[changes]),
            frames=changes,
        )


def _send_notes(recorder: StrideRecorder, trace: StrideTrace, notes: Sequence[Any], strides: int) -> None:
    """Log each note at its sample in every stride, one ``TextLog`` column per entity path."""
    n = trace.time.size
    by_path: dict[str, list[tuple[int, str, str]]] = {}
    for note in notes:
        k = min(max(int(round(float(note.time) / trace.period * n)), 0), n - 1)
        rows = by_path.setdefault(str(note.path), [])
        rows += [(s * n + k, str(note.text), str(note.level)) for s in range(strides)]
    for path, rows in by_path.items():
        rows.sort(key=lambda r: r[0])
        recorder.send(
            path,
            rr.TextLog.columns(text=[r[1] for r in rows], level=[r[2] for r in rows]),
            frames=np.array([r[0] for r in rows]),
        )


def _send_events(
    recorder: StrideRecorder,
    trace: StrideTrace,
    strides: int,
    gait: Gait | None = None,
    *,
    contacts: bool = True,
    locks: bool = True,
) -> None:
    """Event log rows (heel contact, toe-off when ``contacts``; the gait data's force-plate events when
    ``gait`` is given; lock transitions when ``locks``) and the state timelines of the lock states and the
    foot contacts."""
    p = recorder.paths
    n = trace.time.size
    dt = trace.period / n
    rows: list[tuple[int, str, str, tuple[int, int, int, int]]] = []
    heel_on, _ = _edges(trace.heel_contact)
    _, toe_off = _edges(trace.toe_contact)
    plate = [] if gait is None else [
        ("heel contact", gait.events.heel_contact), ("toe-off", gait.events.toe_off)
    ]
    for s in range(strides):
        base = s * n
        if contacts:
            rows += [
                (base + int(k), f"heel contact (stride {s + 1}, {100 * k / n:.1f} %)", "INFO",
                 (30, 170, 60, 255))
                for k in heel_on
            ]
            rows += [
                (base + int(k), f"toe-off (stride {s + 1}, {100 * k / n:.1f} %)", "INFO", (30, 120, 200, 255))
                for k in toe_off
            ]
        rows += [
            (base + min(int(round(te / dt)), n - 1), f"force plate {name} (stride {s + 1}, "
             f"{100 * te / trace.period:.1f} %)", "INFO", (120, 120, 120, 255))
            for name, te in plate if te is not None
        ]
        for e in trace.events if locks else ():
            k = min(int(round(e.time / dt)), n - 1)
            verb = {"armed": "armed", "locked": "locked", "free": "unlocked", "fixed": "fixed"}.get(
                e.target, e.target
            )
            text = (
                f"{e.joint} lock {verb} ({e.source} → {e.target}: {e.cause}) "
                f"at {math.degrees(e.angle):.1f}°, "
                f"load {e.load:.2f} N·m (stride {s + 1}, {100 * e.time / trace.period:.1f} %)"
            )
            color = LOCK_COLORS.get(int(LockState[e.target.upper()]), (0, 0, 0, 255))
            rows.append((base + k, text, "INFO", color))
    rows.sort(key=lambda r: r[0])
    if rows:
        recorder.send(
            p.events,
            rr.TextLog.columns(
                text=[r[1] for r in rows],
                level=[r[2] for r in rows],
                color=np.array([r[3] for r in rows], np.uint8),
            ),
            frames=np.array([r[0] for r in rows]),
        )

    names = [s.name.lower() for s in LockState]
    lock_cfg = rr.StateConfiguration(
        values=names, labels=[s.capitalize() for s in names], colors=[LOCK_COLORS[int(s)] for s in LockState]
    )
    for j in JOINTS:
        code = np.tile(trace.joint(j).lock_state, strides).astype(int)
        changes = _change_frames(code)
        recorder.log_static(p.lock_state(j), lock_cfg)
        recorder.send(
            p.lock_state(j),
            rr.StateChange.columns(state=[names[int(c)] for c in code[changes]]),
            frames=changes,
        )
    contact_cfg = rr.StateConfiguration(
        values=["on", "off"],
        labels=["contact", "no contact"],
        colors=[_CONTACT_COLORS[True], (200, 200, 200, 255)],
    )
    flags = [("heel", trace.heel_contact), ("toe", trace.toe_contact)]
    if gait is not None and gait.events.toe_off is not None:  # the force plate's stance, for comparison
        flags.append(("force_plate", trace.time < gait.events.toe_off))
    for point, flag in flags:
        f = np.tile(np.asarray(flag, bool), strides)
        changes = _change_frames(f)
        recorder.log_static(p.contact_state(point), contact_cfg)
        recorder.send(
            p.contact_state(point),
            rr.StateChange.columns(state=["on" if v else "off" for v in f[changes]]),
            frames=changes,
        )
