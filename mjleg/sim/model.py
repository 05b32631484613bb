"""Build the MuJoCo model of the prosthetic leg from ``models/leg.xml`` and apply designs to it.

The XML holds the structure (bodies, joints, tendons, equalities, actuators). At load time this module

* generates the segment geometry with ``trimesh`` (socket, pylon, actuator housings, foot shell) and writes it
  into the spec's meshes, with masses and inertias from the meshes plus the motors' masses;
* optionally attaches several copies of the leg into one model (a *bank*, one leg per PSO particle);
* compiles, then writes each leg's design into the model arrays (:func:`apply_design`): spring stiffnesses and
  dead bands, rotor armature, gear, controller gains and the knee-stop soft-constraint stiffness. A bank is
  compiled once; new designs are written into the arrays without recompiling.

The knee hyperextension stop is a one-sided spring: the fixed tendon ``knee_stop`` (the knee angle) with
stiffness K_p2 and the dead band [limit angle, 10 rad], so the stop's torque is K_p2 × penetration below the
limit angle, computed by MuJoCo as a passive force (a joint limit, a constraint, would fight the applied
force that prescribes the joint; see :mod:`mjleg.sim.bank`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np
import trimesh

from mjleg.errors import DesignError, ModelError
from mjleg.motors import Motor, get_motor
from mjleg.params import Config, JointName, LegDesign, check_range

__all__ = [
    "ControllerSettings",
    "LegGeometry",
    "UnitIndex",
    "LegModel",
    "build_model",
    "apply_design",
    "model_xml_path",
    "segment_meshes",
    "rigid_leg_spec",
    "JOINTS",
]

JOINTS: tuple[str, str] = ("knee", "ankle")

#: Upper end of the knee stop's dead band [rad]: beyond any knee flexion, so the stop acts on one side only.
STOP_OPEN = 10.0


def model_xml_path(name: str = "leg.xml") -> Path:
    """Path of an MJCF file of ``models/`` (``leg.xml``, the whole leg; ``units.xml``, the actuation units
    alone): the repository's ``models/`` in a source checkout, else the copy in the wheel."""
    package = Path(__file__).resolve().parents[1]
    checkout = package.parent / "models" / name
    if checkout.is_file():
        return checkout
    bundled = Path(str(resources.files("mjleg").joinpath(f"_models/{name}")))
    if bundled.is_file():
        return bundled
    raise ModelError(f"{name} not found in {checkout.parent} nor in the installed package")


@dataclasses.dataclass(frozen=True, kw_only=True)
class ControllerSettings:
    """SEA motor controller: feedforward from the closed-form reference plus PD feedback on the motor shaft.

    Attributes:
        bandwidth_hz: closed-loop natural frequency of the rotor position loop [Hz].
        damping_ratio: damping ratio of that loop [-].
    """

    bandwidth_hz: float = 40.0
    damping_ratio: float = 1.0

    def __post_init__(self) -> None:
        check_range("bandwidth_hz", self.bandwidth_hz, low=1.0, high=200.0)
        check_range("damping_ratio", self.damping_ratio, low=0.1, high=5.0)

    def gains(self, rotor_inertia: float | np.ndarray) -> tuple[float | np.ndarray, float | np.ndarray]:
        """PD gains ``(kp [N·m/rad], kd [N·m·s/rad])`` on the motor shaft for a rotor inertia [kg·m²]."""
        wn = 2.0 * math.pi * self.bandwidth_hz
        return rotor_inertia * wn * wn, 2.0 * self.damping_ratio * rotor_inertia * wn


@dataclasses.dataclass(frozen=True, kw_only=True)
class LegGeometry:
    """Segment geometry and masses (SI). Defaults: Winter (2009) subject, from the marker data.

    thigh_length (hip marker → knee marker, mean 0.3139 m) and shank_length (knee → lateral malleolus, mean
    0.4185 m) are the stride's mean marker distances; heel and toe points are the heel and toe markers' mean
    positions in the foot frame (tests re-derive them from the CSV). Masses are a typical powered prosthesis
    (socket and segments) without motors; each motor's datasheet mass is added to its housing.

    Contact shapes (spheres in the foot frame, ``[m]``): heel and toe, plus an optional forefoot sphere (the
    5th metatarsal head); ``contact_margin`` is the distance below which MuJoCo reports a contact [m]. The
    defaults are the paper-parity foot (15 mm margin); :data:`mjleg.sim.kinematics.GROUNDED_FOOT` is the foot
    placed from the markers for the grounded segment kinematics (2 mm margin).
    """

    thigh_length: float = 0.3139
    shank_length: float = 0.4185
    heel_point: tuple[float, float] = (-0.0491, -0.0553)
    toe_point: tuple[float, float] = (0.1723, -0.0342)
    heel_radius: float = 0.030
    toe_radius: float = 0.020
    forefoot_point: tuple[float, float] | None = None
    forefoot_radius: float = 0.0
    contact_margin: float = 0.015
    socket_mass: float = 0.6
    pylon_mass: float = 0.3
    knee_housing_mass: float = 0.7
    ankle_housing_mass: float = 0.7
    foot_mass: float = 0.45


@dataclasses.dataclass(frozen=True, kw_only=True)
class UnitIndex:
    """Model indices of one actuation unit (one joint of one leg)."""

    joint_id: int
    joint_qpos: int
    joint_dof: int
    rotor_qpos: int
    rotor_dof: int
    carriage_qpos: int
    carriage_dof: int
    sea_tendon: int
    lps_tendon: int
    lock_eq: int
    follow_eq: int
    actuator: int
    stop_tendon: int = -1


@dataclasses.dataclass(frozen=True, kw_only=True)
class LegModel:
    """A compiled model of ``n_legs`` legs and the per-unit indices.

    Attributes:
        model: the compiled ``MjModel`` (its arrays are rewritten by :func:`apply_design`).
        n_legs: legs in the model.
        units: ``units[leg][joint]`` indices.
        designs: design currently written into each leg.
        motors: motor of each joint of each leg.
        mocap_ids: mocap index of each leg's thigh (empty for a units-only model, whose thighs are static).
        body_names: names of the bodies of leg 0 (for visualisation).
        controller: SEA controller gains in use.
        prefix: name prefix of each leg's elements (``""`` for a single leg, ``p<i>/`` in a bank).
        dynamics_only: the legs have no geoms or sites (see :func:`build_model`).
        units_only: the model holds the actuation units without the leg (``models/units.xml``).
        joints: joints that have an actuation unit (``units[leg]`` holds only these; see :func:`build_model`).
        hinges: ``hinges[leg][joint]`` = (qpos address, dof address) of each leg's prosthesis joints (both;
            a units-only model: those with a unit).
        geometry: the segment geometry the legs were built with.
    """

    model: mujoco.MjModel
    n_legs: int
    units: tuple[dict[str, UnitIndex], ...]
    designs: list[LegDesign]
    motors: list[dict[str, Motor]]
    mocap_ids: np.ndarray
    controller: ControllerSettings
    prefix: tuple[str, ...]
    dynamics_only: bool = False
    units_only: bool = False
    joints: tuple[str, ...] = JOINTS
    hinges: tuple[dict[str, tuple[int, int]], ...] = ()
    geometry: LegGeometry = dataclasses.field(default_factory=LegGeometry)

    def unit_array(self, field: str, joint: str) -> np.ndarray:
        """``field`` of ``joint`` for every leg, as an int array ``(n_legs,)``."""
        return np.array([getattr(u[joint], field) for u in self.units], dtype=int)

    def hinge_array(self, which: str, joint: str) -> np.ndarray:
        """``"qpos"`` or ``"dof"`` address of ``joint`` (unit or not) for every leg, ``(n_legs,)``."""
        col = {"qpos": 0, "dof": 1}[which]
        return np.array([h[joint][col] for h in self.hinges], dtype=int)


def _taper(mesh: trimesh.Trimesh, top_scale: float, bottom_scale: float) -> trimesh.Trimesh:
    v = mesh.vertices.copy()
    z = v[:, 2]
    s = bottom_scale + (top_scale - bottom_scale) * (z - z.min()) / (np.ptp(z) or 1.0)
    v[:, 0] *= s
    v[:, 1] *= s
    return trimesh.Trimesh(v, mesh.faces, process=True)


def segment_meshes(geometry: LegGeometry) -> dict[str, trimesh.Trimesh]:
    """Watertight meshes of the segments in their body frames [m]."""
    ls = geometry.shank_length
    socket = trimesh.creation.cylinder(radius=0.065, height=0.22, sections=32)
    socket = _taper(socket, 1.0, 0.7)
    socket.apply_translation([0.0, 0.0, -0.03 - 0.11])
    pylon = trimesh.creation.cylinder(radius=0.016, height=ls - 0.12, sections=24)
    pylon.apply_translation([0.0, 0.0, -0.06 - (ls - 0.12) / 2])
    knee_housing = trimesh.creation.box(extents=[0.07, 0.07, 0.14])
    knee_housing.apply_translation([0.0, 0.0, -0.09])
    ankle_housing = trimesh.creation.box(extents=[0.065, 0.06, 0.13])
    ankle_housing.apply_translation([0.0, 0.0, -ls + 0.14])
    hx, hz = geometry.heel_point
    tx, tz = geometry.toe_point
    outline = np.array([[hx - 0.01, hz - 0.025], [tx + 0.01, tz - 0.018], [tx + 0.01, tz + 0.012],
                        [0.05, 0.0], [-0.02, 0.02], [hx - 0.01, hz + 0.02]])
    points = np.concatenate(
        [np.c_[outline[:, 0], np.full(len(outline), y), outline[:, 1]] for y in (-0.045, 0.045)]
    )
    foot = trimesh.convex.convex_hull(points)
    return {"socket": socket, "pylon": pylon, "knee_housing": knee_housing, "ankle_housing": ankle_housing,
            "foot_shell": foot}


def _mass_properties(parts: Sequence[tuple[trimesh.Trimesh, float]],
                     points: Sequence[tuple[np.ndarray, float]] = ()) -> tuple[float, np.ndarray, np.ndarray]:
    """Total mass [kg], centre of mass [m] and inertia about it (3×3) [kg·m²] of meshes and point masses."""
    items = []
    for mesh, mass in parts:
        m = mesh.copy()
        m.density = mass / m.volume
        items.append((mass, np.asarray(m.center_mass), np.asarray(m.moment_inertia)))
    for pos, mass in points:
        items.append((mass, np.asarray(pos, float), np.zeros((3, 3))))
    total = sum(i[0] for i in items)
    com = sum(i[0] * i[1] for i in items) / total
    inertia = np.zeros((3, 3))
    for mass, c, i_c in items:
        d = c - com
        inertia += i_c + mass * (np.dot(d, d) * np.eye(3) - np.outer(d, d))
    return total, com, inertia


def _set_inertial(body: mujoco.MjsBody, mass: float, com: np.ndarray, inertia: np.ndarray) -> None:
    body.mass = mass
    body.ipos = com
    body.fullinertia = [
        inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2],
    ]
    body.explicitinertial = True


def _leg_spec(
    geometry: LegGeometry,
    motors: Mapping[str, Motor],
    *,
    dynamics_only: bool = False,
    joints: Sequence[str] = JOINTS,
) -> mujoco.MjSpec:
    spec = mujoco.MjSpec.from_file(str(model_xml_path()))
    meshes = segment_meshes(geometry)
    for name, mesh in meshes.items():
        spec.mesh(name).uservert = mesh.vertices.astype(float).ravel().tolist()
        spec.mesh(name).userface = mesh.faces.astype(int).ravel().tolist()
    spec.body("shank").pos = [0.0, 0.0, -geometry.thigh_length]
    spec.body("foot").pos = [0.0, 0.0, -geometry.shank_length]
    spec.geom("heel").pos = [geometry.heel_point[0], 0.0, geometry.heel_point[1]]
    spec.geom("toe").pos = [geometry.toe_point[0], 0.0, geometry.toe_point[1]]
    spec.geom("heel").size = [geometry.heel_radius, 0.0, 0.0]
    spec.geom("toe").size = [geometry.toe_radius, 0.0, 0.0]
    if geometry.forefoot_point is None:
        spec.delete(spec.geom("forefoot"))
    else:
        spec.geom("forefoot").pos = [geometry.forefoot_point[0], 0.0, geometry.forefoot_point[1]]
        spec.geom("forefoot").size = [geometry.forefoot_radius, 0.0, 0.0]
    for name in ("heel", "toe", "forefoot"):
        if geometry.forefoot_point is not None or name != "forefoot":
            spec.geom(name).margin = geometry.contact_margin
    _set_inertial(spec.body("thigh"), *_mass_properties([(meshes["socket"], geometry.socket_mass)]))
    knee_motor_pos = meshes["knee_housing"].centroid
    ankle_motor_pos = meshes["ankle_housing"].centroid
    _set_inertial(
        spec.body("shank"),
        *_mass_properties(
            [(meshes["pylon"], geometry.pylon_mass), (meshes["knee_housing"], geometry.knee_housing_mass),
             (meshes["ankle_housing"], geometry.ankle_housing_mass)],
            [(knee_motor_pos, motors["knee"].mass_kg), (ankle_motor_pos, motors["ankle"].mass_kg)],
        ),
    )
    _set_inertial(spec.body("foot"), *_mass_properties([(meshes["foot_shell"], geometry.foot_mass)]))
    if dynamics_only:  # the inertias above are explicit, so the geoms carry nothing the dynamics needs
        for element in [*(g for g in spec.geoms if g.name != "floor"), *spec.sites, *spec.meshes]:
            spec.delete(element)
    _drop_units(spec, joints)
    return spec


def _drop_units(spec: mujoco.MjSpec, joints: Sequence[str]) -> None:
    """Delete the actuation unit of every joint not in ``joints``: its hinge stays (prescribed), with no
    rotor, carriage, springs, motor or stop."""
    for j in JOINTS:
        if j in joints:
            continue
        for element in (spec.tendon(f"{j}_sea"), spec.tendon(f"{j}_lps"), spec.equality(f"{j}_lock"),
                        spec.equality(f"{j}_follow"), spec.actuator(f"{j}_motor"), spec.body(f"{j}_rotor"),
                        spec.body(f"{j}_carriage"), spec.tendon(f"{j}_stop")):
            if element is not None:
                spec.delete(element)


def _unit_spec(joints: Sequence[str]) -> mujoco.MjSpec:
    """The actuation units of ``joints`` without the leg (``models/units.xml``): a joint without a unit has
    no hinge either (nothing it drives is simulated)."""
    spec = mujoco.MjSpec.from_file(str(model_xml_path("units.xml")))
    for j in JOINTS:
        if j not in joints:
            spec.delete(spec.body(f"{j}_unit"))  # with its joints, tendons, equalities and motor
    return spec


def rigid_leg_spec(geometry: LegGeometry, motors: Mapping[str, Motor]) -> mujoco.MjSpec:
    """The leg's spec without actuation units: thigh, shank (with the motors' masses) and foot, as built.

    The segment inertias are those of :func:`build_model`; rotors, carriages, springs and the knee stop are
    left out (for inverse dynamics, :mod:`mjleg.sim.dynamics`).
    """
    return _leg_spec(geometry, motors, joints=())


def _resolve_motors(design: LegDesign, catalogue: Mapping[str, Motor] | None) -> dict[str, Motor]:
    return {j: get_motor(design.joint(j).motor, catalogue) for j in JOINTS}


def build_model(
    designs: LegDesign | Sequence[LegDesign],
    *,
    timestep: float = 1e-3,
    geometry: LegGeometry | None = None,
    controller: ControllerSettings | None = None,
    catalogue: Mapping[str, Motor] | None = None,
    dynamics_only: bool = False,
    joints: Sequence[str] = JOINTS,
    units_only: bool = False,
) -> LegModel:
    """Compile a model holding one leg per design and write the designs into it.

    Args:
        designs: one design (a single leg) or several (a bank: one leg each, prefixed ``p<i>/``).
        timestep: MuJoCo timestep [s], in [1e-4, 5e-3].
        geometry: segment geometry; default :class:`LegGeometry`.
        controller: SEA controller settings; default :class:`ControllerSettings`.
        catalogue: motor catalogue; default the built-in one.
        dynamics_only: leave out the legs' geoms and sites (visual meshes, heel/toe contact spheres). The
            dynamics are identical (inertias are explicit, the rollout disables contacts) and a step is ~25 %
            cheaper; the optimiser's banks use it. Such a model cannot give the contact schedule or be drawn.
        joints: joints that get their actuation unit (rotor, carriage, springs, lock, motor; the knee also its
            stop). The others remain prescribed hinges without one, and the rollout returns no trace for them.
            The optimiser simulates only the joint it optimises: the units of the two joints do not interact
            (the joints are prescribed), so the optimised joint's metrics are the same (ankle to round-off,
            knee to ≤ 1e-8 relative through the tiny inertias the ankle unit adds to the shank;
            ``tests/test_optimise.py``) at ~35 % less engine time.
        units_only: the actuation units of ``joints`` without the leg (``models/units.xml``: one body per
            unit holding its hinge, rotor and carriage; no thigh, shank, foot, nor the hinge of a joint
            without a unit). The joints are prescribed, so the units' forces are the whole leg's (motor
            torques and energies to ≤ 1e-9 relative, the same lock events; ``tests/test_rollout.py``) at
            0.4–0.6× the engine time (``benchmarks/bench_optimise.py``); the optimiser's banks use it.
            Implies ``dynamics_only`` (no contacts, nothing to draw, no mocap).

    Raises:
        DesignError: a design is invalid or names an unknown motor.
        ModelError: the XML does not have the expected elements.
    """
    single = isinstance(designs, LegDesign)
    design_list = [designs] if single else list(designs)
    if not design_list:
        raise DesignError("build_model needs at least one design")
    timestep = check_range("timestep", timestep, low=1e-4, high=5e-3)
    if isinstance(joints, str) or not joints or any(j not in JOINTS for j in joints):
        raise DesignError(f"joints must be a non-empty subset of {JOINTS}, got {joints!r}")
    joints = tuple(j for j in JOINTS if j in joints)
    geometry = geometry or LegGeometry()
    controller = controller or ControllerSettings()
    motors = [_resolve_motors(d, catalogue) for d in design_list]

    dynamics_only = dynamics_only or units_only
    xml = model_xml_path("units.xml" if units_only else "leg.xml")

    def leg_spec(mot: Mapping[str, Motor]) -> mujoco.MjSpec:
        return _unit_spec(joints) if units_only else _leg_spec(geometry, mot, dynamics_only=dynamics_only,
                                                                joints=joints)

    if single:
        spec = leg_spec(motors[0])
        prefixes: tuple[str, ...] = ("",)
    else:
        spec = mujoco.MjSpec.from_file(str(xml))
        # Keep the world (floor, light) of the XML; replace its leg by one attached copy per design.
        for element in [*spec.actuators, *spec.equalities, *spec.tendons, *spec.meshes]:
            spec.delete(element)
        spec.delete(spec.body("thigh"))
        prefixes = tuple(f"p{i}/" for i in range(len(design_list)))
        for prefix, mot in zip(prefixes, motors, strict=True):
            frame = spec.worldbody.add_frame()
            frame.attach_body(leg_spec(mot).body("thigh"), prefix, "")
    spec.option.timestep = timestep
    try:
        model = spec.compile()
    except ValueError as exc:
        raise ModelError(f"cannot compile {xml}: {exc}") from None

    units = []
    hinges = []
    for prefix in prefixes:
        per_joint = {}
        hinge = {}
        for j in (joints if units_only else JOINTS):
            jid = model.joint(prefix + j).id
            hinge[j] = (int(model.jnt_qposadr[jid]), int(model.jnt_dofadr[jid]))
            if j not in joints:
                continue
            try:
                rid = model.joint(f"{prefix}{j}_rotor").id
                cid = model.joint(f"{prefix}{j}_carriage").id
                per_joint[j] = UnitIndex(
                    joint_id=jid,
                    joint_qpos=int(model.jnt_qposadr[jid]),
                    joint_dof=int(model.jnt_dofadr[jid]),
                    rotor_qpos=int(model.jnt_qposadr[rid]),
                    rotor_dof=int(model.jnt_dofadr[rid]),
                    carriage_qpos=int(model.jnt_qposadr[cid]),
                    carriage_dof=int(model.jnt_dofadr[cid]),
                    sea_tendon=model.tendon(f"{prefix}{j}_sea").id,
                    lps_tendon=model.tendon(f"{prefix}{j}_lps").id,
                    lock_eq=model.equality(f"{prefix}{j}_lock").id,
                    follow_eq=model.equality(f"{prefix}{j}_follow").id,
                    actuator=model.actuator(f"{prefix}{j}_motor").id,
                    stop_tendon=model.tendon(f"{prefix}{j}_stop").id if j == "knee" else -1,
                )
            except KeyError as exc:
                raise ModelError(f"{xml}: missing element {exc}") from None
        units.append(per_joint)
        hinges.append(hinge)
    mocap_ids = (np.zeros(0, dtype=int) if units_only  # the units model has no thigh to pose
                 else np.array([model.body_mocapid[model.body(p + "thigh").id] for p in prefixes], dtype=int))

    leg_model = LegModel(
        model=model,
        n_legs=len(prefixes),
        units=tuple(units),
        designs=list(design_list),
        motors=motors,
        mocap_ids=mocap_ids,
        controller=controller,
        prefix=prefixes,
        dynamics_only=dynamics_only,
        units_only=units_only,
        joints=joints,
        hinges=tuple(hinges),
        geometry=geometry,
    )
    for i, d in enumerate(design_list):
        apply_design(leg_model, i, d, catalogue=catalogue)
    return leg_model


def apply_design(leg_model: LegModel, leg: int, design: LegDesign, *,
                 catalogue: Mapping[str, Motor] | None = None) -> None:
    """Write ``design`` into leg ``leg``'s model arrays (no recompilation).

    The motor's mass is not changed in a bank (it only affects the prescribed segments, not the actuation).
    """
    if not 0 <= leg < leg_model.n_legs:
        raise IndexError(f"leg must be in [0, {leg_model.n_legs}), got {leg}")
    m = leg_model.model
    ctrl = leg_model.controller
    motors = _resolve_motors(design, catalogue)
    for j in leg_model.joints:
        unit = design.joint(j)
        idx = leg_model.units[leg][j]
        motor = motors[j]
        n = unit.reduction
        m.tendon_stiffness[idx.sea_tendon] = unit.series_stiffness
        m.tendon_lengthspring[idx.sea_tendon] = (0.0, 0.0)
        m.tendon_stiffness[idx.lps_tendon] = unit.parallel_stiffness if unit.has_parallel_spring else 0.0
        slack = unit.engagement_angle if unit.config is Config.FSS else 0.0
        m.tendon_lengthspring[idx.lps_tendon] = (-10.0, slack)
        m.dof_armature[idx.rotor_dof] = motor.rotor_inertia_kg_m2 * n * n
        m.actuator_gear[idx.actuator, 0] = n
        kp, kd = ctrl.gains(motor.rotor_inertia_kg_m2)
        m.actuator_biasprm[idx.actuator, :3] = (0.0, -kp, -kd)
        m.eq_data[idx.lock_eq, 0] = 0.0
        if j == JointName.KNEE.value:
            m.tendon_stiffness[idx.stop_tendon] = unit.limit_stiffness
            m.tendon_lengthspring[idx.stop_tendon] = (unit.limit_angle, STOP_OPEN)
    leg_model.designs[leg] = design
    leg_model.motors[leg] = motors
