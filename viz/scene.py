"""The 3D scene of a recording: static geometry of every visual geom, body poses, heel/toe contacts, the
schematic parallel springs (colour = lock state) and the floor."""

from __future__ import annotations

import logging
import math
from typing import Any

import mujoco
import numpy as np
import rerun as rr
import trimesh

from mjleg.sim.lock import LockState
from mjleg.sim.model import JOINTS, LegGeometry, LegModel, segment_meshes
from mjleg.sim.trace import StrideTrace

from .channels import CONTACT_COLORS, LOCK_COLORS, LOCK_LABEL_COLORS, Channels, change_frames, mesh3d
from .poses import LegPoses, quat_wxyz_to_xyzw

__all__ = [
    "joint_connectors",
    "log_floor",
    "log_geometry",
    "log_joint_connectors",
    "send_bodies",
    "send_contacts",
    "send_springs",
]

log = logging.getLogger(__name__)

_MJ_MESH, _MJ_BOX, _MJ_CAPSULE = (
    int(mujoco.mjtGeom.mjGEOM_MESH),
    int(mujoco.mjtGeom.mjGEOM_BOX),
    int(mujoco.mjtGeom.mjGEOM_CAPSULE),
)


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


def log_geometry(recorder: Channels, leg_model: LegModel, geometry: LegGeometry) -> None:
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
                mesh3d(tm, rgba),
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


def log_floor(
    recorder: Channels, x_range: tuple[float, float], *, half_width: float = 0.4, spacing: float = 0.25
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


def send_bodies(recorder: Channels, poses: LegPoses) -> None:
    """World pose of every body at the recorded frames (one ``Transform3D`` column per body)."""
    k = recorder.kept
    for i, body in enumerate(poses.bodies):
        recorder.send(
            recorder.paths.body(body),
            rr.Transform3D.columns(translation=poses.position[k, i], quaternion=poses.quaternion_xyzw[k, i]),
        )


def send_contacts(
    recorder: Channels, trace: StrideTrace, poses: LegPoses, leg_model: LegModel, strides: int
) -> None:
    m = leg_model.model
    prefix = leg_model.prefix[0]
    radii = [float(m.geom_size[m.geom(prefix + g).id][0]) for g in ("heel", "toe")]
    k = recorder.kept
    heel = np.tile(trace.heel_contact, strides).astype(bool)[k]
    toe = np.tile(trace.toe_contact, strides).astype(bool)[k]
    frames = k.size
    positions = np.stack([poses.heel[k], poses.toe[k]], axis=1).reshape(-1, 3)
    on = np.stack([heel, toe], axis=1).reshape(-1)
    colors = np.array([CONTACT_COLORS[bool(c)] for c in (True, False)], np.uint8)[np.where(on, 0, 1)]
    path = recorder.paths.contacts
    recorder.log_static(path, rr.Points3D.from_fields(radii=radii, labels=["heel", "toe"], show_labels=False))
    recorder.send(path, rr.Points3D.columns(positions=positions, colors=colors).partition(np.full(frames, 2)))


#: Where a spring's label sits relative to the spring's middle, in the world [m]: behind the leg (−x), clear
#: of the thigh (knee) and of the heel (ankle).
LABEL_OFFSET: dict[str, tuple[float, float, float]] = {"knee": (-0.2, 0.0, 0.02), "ankle": (-0.2, 0.0, 0.1)}


def send_springs(recorder: Channels, trace: StrideTrace, poses: LegPoses, strides: int) -> None:
    """The schematic parallel springs: the zig-zag at every recorded frame (thickness ∝ |τ_ps|), colour and
    label ("knee spring: locked") only where the lock state changes (latest-at holds them), the carriage
    arm in the same colour; the label is drawn behind the leg (:data:`LABEL_OFFSET`) with a leader line."""
    k = recorder.kept
    palette = np.array([LOCK_COLORS.get(int(c), (0, 0, 0, 255)) for c in range(4)], np.uint8)
    label_palette = np.array([LOCK_LABEL_COLORS[int(c)] for c in range(4)], np.uint8)
    names = [s.name.lower() for s in LockState]
    for j in JOINTS:
        jt = trace.joint(j)
        code = np.tile(jt.lock_state, strides).astype(int)
        colors = palette[np.clip(code, 0, 3)]
        load = np.abs(np.tile(jt.parallel_torque, strides))
        peak = float(load.max()) or 1.0
        radii = (0.002 + 0.004 * load[k] / peak).astype(np.float32)
        path = recorder.paths.spring(j)
        changes = change_frames(code)
        labels = [f"{j} spring: {names[int(c)]}" for c in np.clip(code[changes], 0, 3)]
        recorder.log_static(path, rr.LineStrips3D.from_fields(show_labels=False))
        recorder.send(path, rr.LineStrips3D.columns(strips=_zigzag(poses.spring[j][k]), radii=radii))
        recorder.send(path, rr.LineStrips3D.columns(colors=colors[changes], labels=labels), frames=changes)
        # The label beside the leg, not over it: a point behind the spring's middle, led to by a thin line.
        middle = poses.spring[j][k].mean(axis=1)
        anchor = middle + np.asarray(LABEL_OFFSET[j])
        label_path = f"{path}/label"
        recorder.log_static(label_path, rr.Points3D.from_fields(radii=[0.004], show_labels=True))
        recorder.send(label_path, rr.Points3D.columns(positions=anchor))
        label_colors = label_palette[np.clip(code, 0, 3)]
        recorder.send(label_path, rr.Points3D.columns(colors=label_colors[changes], labels=labels),
                      frames=changes)
        recorder.log_static(f"{path}/leader", rr.LineStrips3D.from_fields(radii=[0.0008],
                                                                           colors=[(90, 90, 90, 255)]))
        recorder.send(f"{path}/leader", rr.LineStrips3D.columns(strips=np.stack([middle, anchor], axis=1)))
        recorder.send(
            recorder.paths.geom(f"{j}_carriage", f"{j}_carriage_arm"),
            rr.Capsules3D.columns(colors=colors[changes]),
            frames=changes,
        )


#: Colour of the joint hubs and adapters drawn in the recording only (the housings' grey).
_HUB_COLOR = (77, 77, 89, 255)


def _cylinder_y(radius: float, length: float) -> trimesh.Trimesh:
    """A cylinder along the body's y axis (the joint axes), centred on the origin."""
    c = trimesh.creation.cylinder(radius=radius, height=length, sections=32)
    c.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1.0, 0.0, 0.0]))
    return c


def joint_connectors(geometry: LegGeometry) -> dict[tuple[str, str], trimesh.Trimesh]:
    """Visual parts that join the segment meshes at the joints, ``{(body, name): mesh}`` in the body frames
    [m]: a hub along each joint axis, the socket's knee adapter (socket bottom → knee hub) and the shank's
    ankle adapter (ankle housing → ankle hub). Drawn in the recording only, massless: the model's masses and
    inertias come from :func:`mjleg.sim.model.segment_meshes`, whose housings end short of the joints."""
    meshes = segment_meshes(geometry)
    knee_z = -geometry.thigh_length  # the knee in the thigh frame (the shank's origin)
    socket_bottom = float(meshes["socket"].bounds[0, 2])
    housing_bottom = float(meshes["ankle_housing"].bounds[0, 2])  # shank frame
    knee_adapter = trimesh.creation.cylinder(radius=0.032, height=socket_bottom - knee_z, sections=32)
    knee_adapter.apply_translation([0.0, 0.0, (socket_bottom + knee_z) / 2])
    ankle_z = -geometry.shank_length
    ankle_adapter = trimesh.creation.box(extents=[0.045, 0.045, housing_bottom - ankle_z + 0.005])
    ankle_adapter.apply_translation([0.0, 0.0, (housing_bottom + ankle_z) / 2])
    ankle_hub = _cylinder_y(0.03, 0.066)
    ankle_hub.apply_translation([0.0, 0.0, ankle_z])
    return {
        ("thigh", "knee_adapter"): knee_adapter,
        ("shank", "knee_hub"): _cylinder_y(0.036, 0.075),
        ("shank", "ankle_adapter"): ankle_adapter,
        ("shank", "ankle_hub"): ankle_hub,
    }


def log_joint_connectors(recorder: Channels, geometry: LegGeometry) -> None:
    """Static meshes of :func:`joint_connectors` under their bodies, so the 3D leg reads as one leg."""
    for (body, name), mesh in joint_connectors(geometry).items():
        recorder.log_static(
            recorder.paths.geom(body, name),
            mesh3d(mesh, _HUB_COLOR),
        )
