"""A bank of legs stepped by MuJoCo on prescribed kinematics: what each MuJoCo array addresses; the step loop.

A *unit* is one joint's actuation of one leg (rotor, series spring, parallel-spring carriage, lock); a bank's
units are ordered joint-major (the knee of every leg, then the ankle of every leg), only for the joints the
model has a unit for. :class:`BankIndex` names the MuJoCo addresses of every unit once per compiled model;
:class:`BankStepper` runs stretches of the stride grid on it: the thigh and both hinges follow the gait, the
motors get their commands, MuJoCo integrates rotors and carriages, and the overcenter-lock machine
(:mod:`mjleg.sim.lock`) toggles the lock and follow equalities.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import mujoco
import numpy as np

from mjleg.params import Config
from mjleg.sim.gait import GaitSample
from mjleg.sim.lock import (
    CueSchedule,
    LockSettings,
    LockState,
    Transition,
    initial_machine,
    kinematic_cues,
    spring_slack,
    step,
    wake,
)
from mjleg.sim.model import JOINTS, LegModel
from mjleg.sim.trace import LockEvent

__all__ = ["BankIndex", "bank_index", "Recording", "BankStepper", "FREE_SLACK", "compact_index"]

_STATE_NAMES = tuple(state.name.lower() for state in LockState)  # by LockState code

#: Dead-band length of a free (unlocked) parallel spring [rad]: beyond any joint excursion, so it is slack.
FREE_SLACK = 3.0


@dataclasses.dataclass(frozen=True, kw_only=True)
class BankIndex:
    """The MuJoCo addresses of a bank's units (arrays ``(units,)``, joint-major) and its prescribed hinges.

    Attributes:
        joints: the joints with a unit, in unit order.
        legs: legs in the bank.
        joint_qpos, joint_dof: the unit's joint hinge (the prosthesis joint theta_j).
        rotor_qpos, rotor_dof: the motor rotor, on the joint side of the reduction (theta_mot / N_red).
        carriage_qpos, carriage_dof: the parallel spring's carriage (its anchor, moved by the lock).
        parallel_tendon: the parallel spring's tendon (its dead band opens the slack to theta_r).
        lock_eq: the equality that holds the carriage at its anchor (the overcenter lock locked).
        follow_eq: the equality that makes the carriage follow the joint (the lock free or armed).
        actuator: the motor actuator.
        hinge_joints: the joints with a hinge in the model (both, or a units-only model's unit joints).
        hinge_qpos, hinge_dof: every prescribed hinge, unit or not, ``(len(hinge_joints) · legs,)``,
            joint-major.
        unit_joint: the joint of each unit; unit_leg: its leg.
        is_knee, lockable: per unit; lockable units have a lockable parallel spring (LPS).
        engagement: theta_r of each unit [rad]; reduction: N_red of each unit [-].
    """

    joints: tuple[str, ...]
    legs: int
    joint_qpos: np.ndarray
    joint_dof: np.ndarray
    rotor_qpos: np.ndarray
    rotor_dof: np.ndarray
    carriage_qpos: np.ndarray
    carriage_dof: np.ndarray
    parallel_tendon: np.ndarray
    lock_eq: np.ndarray
    follow_eq: np.ndarray
    actuator: np.ndarray
    hinge_joints: tuple[str, ...]
    hinge_qpos: np.ndarray
    hinge_dof: np.ndarray
    unit_joint: tuple[str, ...]
    unit_leg: np.ndarray
    is_knee: np.ndarray
    lockable: np.ndarray
    engagement: np.ndarray
    reduction: np.ndarray

    @property
    def units(self) -> int:
        return len(self.joints) * self.legs

    def dof_leg(self) -> dict[int, int]:
        """Leg of every hinge, rotor and carriage DOF (to name a diverging leg)."""
        out = {int(v): i % self.legs for i, v in enumerate(self.hinge_dof)}
        out.update({int(v): int(self.unit_leg[u]) for arr in (self.rotor_dof, self.carriage_dof)
                    for u, v in enumerate(arr)})
        return out


_UNIT_FIELDS = {"joint_qpos": "joint_qpos", "joint_dof": "joint_dof", "rotor_qpos": "rotor_qpos",
                "rotor_dof": "rotor_dof", "carriage_qpos": "carriage_qpos", "carriage_dof": "carriage_dof",
                "parallel_tendon": "lps_tendon", "lock_eq": "lock_eq", "follow_eq": "follow_eq",
                "actuator": "actuator"}


def bank_index(leg_model: LegModel) -> BankIndex:
    """The :class:`BankIndex` of a compiled model (designs as :func:`mjleg.sim.model.apply_design` left
    them)."""
    joints, legs = tuple(leg_model.joints), leg_model.n_legs
    arrays = {name: np.concatenate([leg_model.unit_array(field, j) for j in joints])
              for name, field in _UNIT_FIELDS.items()}
    per_unit = [(j, d) for j in joints for d in leg_model.designs]
    hinge_joints = tuple(j for j in JOINTS if j in leg_model.hinges[0])
    return BankIndex(
        joints=joints, legs=legs, **arrays, hinge_joints=hinge_joints,
        hinge_qpos=np.concatenate([leg_model.hinge_array("qpos", j) for j in hinge_joints]),
        hinge_dof=np.concatenate([leg_model.hinge_array("dof", j) for j in hinge_joints]),
        unit_joint=tuple(j for j in joints for _ in range(legs)),
        unit_leg=np.tile(np.arange(legs), len(joints)),
        is_knee=np.repeat([j == "knee" for j in joints], legs),
        lockable=np.array([d.joint(j).config is Config.LPS for j, d in per_unit]),
        engagement=np.array([d.joint(j).engagement_angle for j, d in per_unit]),
        reduction=np.array([d.joint(j).reduction for j, d in per_unit]),
    )


class Recording:
    """Whole rows of MuJoCo arrays per step of the stride grid (one contiguous copy each), split by
    :meth:`column` afterwards. Arrays ``(n, nq | nv | nu | units)``."""

    def __init__(self, m: mujoco.MjModel, n: int, units: int) -> None:
        self.qpos, self.qnext = np.zeros((n, m.nq)), np.zeros((n, m.nq))
        self.qvel, self.qacc, self.spring, self.constraint = (np.zeros((n, m.nv)) for _ in range(4))
        self.force = np.zeros((n, m.nu))
        self.mode = np.zeros((n, units), np.int8)

    @staticmethod
    def column(rows: np.ndarray, index: np.ndarray) -> np.ndarray:
        return rows[:, index]

    def parallel_torque(self, ix: BankIndex) -> np.ndarray:
        """tau_ps + tau_limit on each unit's joint, ``(n, units)`` [N·m]: the constraint force on the hinge
        (the knee stop) minus the spring force on the carriage (the parallel spring)."""
        return self.column(self.constraint, ix.joint_dof) - self.column(self.spring, ix.carriage_dof)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Prescribed:
    """What the gait prescribes per step of the stride grid: thigh pose, hinge angles and speeds, the units'
    reference angles and speeds (arrays ``(n, ...)``) and the lock's kinematic cues."""

    thigh_pos: np.ndarray
    thigh_quat: np.ndarray
    hinge_angle: np.ndarray
    hinge_velocity: np.ndarray
    unit_angle: np.ndarray
    unit_velocity: np.ndarray
    heel: list[bool]
    toe: list[bool]


def prescribed(ix: BankIndex, s: GaitSample, heel: np.ndarray, toe: np.ndarray,
               thigh: tuple[np.ndarray, np.ndarray]) -> Prescribed:
    """The prescribed motion of every leg of the bank on the gait samples ``s``."""
    legs = ix.legs

    def per_leg(values: list[np.ndarray]) -> np.ndarray:
        return np.concatenate([np.repeat(v[:, None], legs, 1) for v in values], axis=1)

    return Prescribed(
        thigh_pos=thigh[0], thigh_quat=thigh[1],
        hinge_angle=per_leg([s.angle(j) for j in ix.hinge_joints]),
        hinge_velocity=per_leg([s.velocity(j) for j in ix.hinge_joints]),
        unit_angle=per_leg([s.angle(j) for j in ix.joints]),
        unit_velocity=per_leg([s.velocity(j) for j in ix.joints]),
        heel=heel.tolist(), toe=toe.tolist(),
    )


def compact_index(index: np.ndarray) -> slice | np.ndarray:
    """``index`` as a basic slice when it is evenly spaced and increasing (a slice gives views, and writes
    through it cost about half a fancy-index write), else unchanged."""
    idx = np.asarray(index, dtype=int)
    if idx.size == 1:
        return slice(int(idx[0]), int(idx[0]) + 1)
    if idx.size >= 2:
        step = int(idx[1] - idx[0])
        if step > 0 and np.all(np.diff(idx) == step):
            return slice(int(idx[0]), int(idx[-1]) + 1, step)
    return idx


class _Targets:
    """Where the step loop writes and reads MuJoCo's arrays (views where the addresses form a slice)."""

    def __init__(self, m: mujoco.MjModel, d: mujoco.MjData, ix: BankIndex, mocap: np.ndarray) -> None:
        self.hinge_q, self.hinge_v = compact_index(ix.hinge_qpos), compact_index(ix.hinge_dof)
        self.actuator = compact_index(ix.actuator)
        self.mocap = (None if m.nmocap == 0 else
                      slice(None) if np.array_equal(mocap, np.arange(m.nmocap)) else mocap)
        eq_flat = m.eq_data.reshape(-1)
        if not np.shares_memory(eq_flat, m.eq_data):  # MuJoCo's arrays are C-contiguous; a copy would lose
            raise RuntimeError("the model's eq_data is not contiguous")  # writes
        self.eq_flat, self.follow = eq_flat, compact_index(ix.follow_eq * m.eq_data.shape[1])
        # The prescribed hinges' smooth forces, cancelled through qfrc_applied: one subtraction on views when
        # the hinges form a slice, else on whole rows times a 0/1 mask (the other DOFs get no applied force).
        if isinstance(self.hinge_v, slice):
            self.cancel = (d.qfrc_bias[self.hinge_v], d.qfrc_passive[self.hinge_v],
                           d.qfrc_applied[self.hinge_v], None)
        else:
            mask = np.zeros(m.nv)
            mask[ix.hinge_dof] = 1.0
            self.cancel = (d.qfrc_bias, d.qfrc_passive, d.qfrc_applied, mask)
        self.carriage_dofs = tuple(int(v) for v in ix.carriage_dof)  # each unit's load in qfrc_spring


class BankStepper:
    """Steps a bank on its prescribed motion, with the motor commands ``ctrl`` ``(n, units)`` it is given, and
    runs the overcenter-lock machine on the MuJoCo foot contact, the joint motion and the spring load.

    The model must have contacts disabled and its timestep on the stride grid (:func:`mjleg.sim.rollout
    .simulate` sets both). ``record`` of :meth:`run` keeps the lock events of the stride being measured.
    """

    def __init__(self, m: mujoco.MjModel, ix: BankIndex, motion: Prescribed, *, time: np.ndarray,
                 mocap: np.ndarray, lock: LockSettings,
                 check: Callable[[mujoco.MjData, tuple[int, int, float]], None]) -> None:
        self.m, self.ix, self.motion, self.t, self.lock = m, ix, motion, time, lock
        self.dt = float(m.opt.timestep)
        self.d = mujoco.MjData(m)
        self._check = check
        self.rec = Recording(m, time.size, ix.units)
        self.machine = initial_machine(is_knee=ix.is_knee, lockable=ix.lockable)
        self.cues = CueSchedule(kinematic_cues(is_knee=ix.is_knee, angle=motion.unit_angle,
                                               velocity=motion.unit_velocity, settings=lock))
        self.watch = wake(self.machine, lock)
        self.seen_contacts = ((bool(self.machine.heel_before[0]), bool(self.machine.toe_before[0]))
                              if ix.lockable.any() else None)
        self.contacts = list(zip(motion.heel, motion.toe, strict=True))
        self.events: list[tuple[int, LockEvent]] = []  # (leg, event) of the stride being recorded
        self.steps = 0
        self.ctrl = np.zeros((time.size, ix.units))
        self._at = _Targets(m, self.d, ix, mocap)

    def start(self, k: int) -> None:
        """Joints on the gait at sample ``k``, carriages on their anchors, locks free."""
        ix, d, m = self.ix, self.d, self.m
        d.qpos[ix.hinge_qpos] = self.motion.hinge_angle[k]
        d.qpos[ix.carriage_qpos] = np.where(ix.lockable, self.motion.unit_angle[k], 0.0)
        d.eq_active[ix.lock_eq] = ~ix.lockable
        d.eq_active[ix.follow_eq] = ix.lockable
        m.eq_data[ix.lock_eq, 0] = 0.0
        m.tendon_lengthspring[ix.parallel_tendon[ix.lockable], 1] = FREE_SLACK

    def set_rotors(self, motor_angle: np.ndarray, motor_speed: np.ndarray) -> None:
        """Rotors at these motor-shaft angles [rad] and speeds [rad/s] of every unit, ``(units,)``."""
        self.d.qpos[self.ix.rotor_qpos] = motor_angle / self.ix.reduction
        self.d.qvel[self.ix.rotor_dof] = motor_speed / self.ix.reduction

    def toggle(self, tr: Transition, k: int, *, record: bool) -> None:
        """Turn the machine's transitions into MuJoCo equality toggles (and, with ``record``, lock events)."""
        ix, d, m = self.ix, self.d, self.m
        to_lock = tr.target == LockState.LOCKED
        locks, frees = tr.units[to_lock], tr.units[~to_lock]
        anchor = d.qpos[ix.carriage_qpos[locks]]
        m.eq_data[ix.lock_eq[locks], 0] = anchor
        slack = spring_slack(ix.engagement[locks], anchor, self.lock)
        m.tendon_lengthspring[ix.parallel_tendon[locks], 1] = slack
        m.tendon_lengthspring[ix.parallel_tendon[frees], 1] = FREE_SLACK
        d.eq_active[ix.lock_eq[locks]], d.eq_active[ix.follow_eq[locks]] = True, False
        d.eq_active[ix.lock_eq[frees]], d.eq_active[ix.follow_eq[frees]] = False, True
        if not record:
            return
        for u, src, dst, cause in zip(tr.units, tr.source, tr.target, tr.cause, strict=True):
            self.events.append((int(ix.unit_leg[u]), LockEvent(
                time=float(self.t[k]), joint=ix.unit_joint[u], source=_STATE_NAMES[src],
                target=_STATE_NAMES[dst], cause=cause,
                load=float(abs(d.qfrc_constraint[ix.carriage_dof[u]])),
                angle=float(self.motion.unit_angle[k, u]),
            )))

    def run(self, k0: int, k1: int, stride_time0: float, progression: float, *, record: bool = False) -> None:
        """Steps ``k0``…``k1 - 1`` of the stride grid, the stride starting at ``stride_time0`` [s] with the
        hip moved forward by ``progression`` [m]; ``record``: a measured stride (keep the lock events and
        every recorded array; otherwise only the spring and constraint forces, which give the parallel
        torque)."""
        m, d, mo, rec, at = self.m, self.d, self.motion, self.rec, self._at
        self.steps += k1 - k0
        positions = mo.thigh_pos + np.array([progression, 0.0, 0.0])
        # Views into the MuJoCo buffers (attribute access creates a new view each time).
        qpos, qvel, qacc, ctrl_in = d.qpos, d.qvel, d.qacc, d.ctrl
        qfrc_spring, qfrc_constraint, actuator_force = d.qfrc_spring, d.qfrc_constraint, d.actuator_force
        mocap_pos, mocap_quat, rows = d.mocap_pos, d.mocap_quat, at.mocap
        hq, hv, act, eq_flat, follow = at.hinge_q, at.hinge_v, at.actuator, at.eq_flat, at.follow
        bias, passive, applied, mask = at.cancel
        rec_q, rec_v, rec_next, rec_a = rec.qpos, rec.qvel, rec.qnext, rec.qacc
        rec_spring, rec_constraint, rec_force, rec_mode = rec.spring, rec.constraint, rec.force, rec.mode
        lockable, contacts, ctrl = self.seen_contacts is not None, self.contacts, self.ctrl
        watch, seen, mode = self.watch, self.seen_contacts, self.machine.mode
        carriage = at.carriage_dofs
        next_cue = self.cues.next_hit(watch, k0)
        for k in range(k0, k1):
            if rows is not None:
                mocap_pos[rows] = positions[k]
                mocap_quat[rows] = mo.thigh_quat[k]
            qpos[hq] = mo.hinge_angle[k]
            qvel[hv] = mo.hinge_velocity[k]
            eq_flat[follow] = mo.unit_angle[k]
            ctrl_in[act] = ctrl[k]
            if record:
                rec_q[k] = qpos
                rec_v[k] = qvel
            mujoco.mj_step1(m, d)
            # The prescribed hinges: smooth forces cancelled, so their unconstrained acceleration is zero.
            np.subtract(bias, passive, out=applied)
            if mask is not None:
                applied *= mask
            mujoco.mj_step2(m, d)
            rec_spring[k] = qfrc_spring
            rec_constraint[k] = qfrc_constraint
            if record:
                rec_next[k] = qpos
                rec_a[k] = qacc
                rec_force[k] = actuator_force
                rec_mode[k] = mode
            if lockable and (k == next_cue or contacts[k] != seen or (
                    watch.watch_load and watch.load_crossed(qfrc_spring.tolist(), carriage))):
                self._lock_step(k, stride_time0, record=record)
                watch, seen, mode = self.watch, self.seen_contacts, self.machine.mode
                next_cue = self.cues.next_hit(watch, k + 1)
        self._check(d, (k0, k1, stride_time0))

    def _lock_step(self, k: int, stride_time0: float, *, record: bool) -> None:
        """The lock machine at step ``k``, which :meth:`run` calls only where it can change (a contact
        changed, a kinematic cue fired or a watched load left its window: :func:`mjleg.sim.lock.needs_step`),
        with the parallel spring's force on each carriage as its load [N·m]."""
        mo = self.motion
        self.seen_contacts = contact = self.contacts[k]
        load = np.abs(self.d.qfrc_spring[self.ix.carriage_dof])
        self.machine, tr = step(self.machine, time=stride_time0 + self.t[k], heel_contact=contact[0],
                                toe_contact=contact[1], angle=mo.unit_angle[k], velocity=mo.unit_velocity[k],
                                load=load, settings=self.lock)
        self.watch = wake(self.machine, self.lock)
        if tr is not None:
            self.toggle(tr, k, record=record)
