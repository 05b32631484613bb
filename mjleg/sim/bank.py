"""A bank of legs stepped by MuJoCo on prescribed kinematics: what each MuJoCo array addresses; its stretches.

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
    LockMachine,
    LockSettings,
    LockState,
    Transition,
    initial_machine,
    kinematic_cues,
    next_true,
    spring_slack,
    step,
    wake,
)
from mjleg.sim.model import JOINTS, LegModel
from mjleg.sim.stretches import StretchLayout, StretchRows, hinge_accelerations, roll
from mjleg.sim.trace import LockEvent

__all__ = ["BankIndex", "bank_index", "Recording", "BankStepper", "FREE_SLACK", "BAD_STATE"]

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
        series_tendon: the series spring's tendon.
        stop_tendon: the knee stop's tendon (-1: an ankle unit, no stop).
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
    series_tendon: np.ndarray
    stop_tendon: np.ndarray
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
                "parallel_tendon": "lps_tendon", "series_tendon": "sea_tendon", "stop_tendon": "stop_tendon",
                "lock_eq": "lock_eq", "follow_eq": "follow_eq",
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
    """What each step of the stride grid did, per unit (arrays ``(n, units)``, joint-major) [SI]: the
    series, parallel and limit torques on the joint; the rotor's joint-side angle, speed (step start) and
    acceleration; the carriage angle and the lock's constraint force on it; the joint angle after the step;
    the motor actuator force; the lock state."""

    FIELDS = ("series", "parallel", "limit", "rotor_q", "rotor_v", "rotor_a", "carriage_q", "lock_force",
              "joint_next", "motor_force")

    def __init__(self, n: int, units: int) -> None:
        for name in self.FIELDS:
            setattr(self, name, np.zeros((n, units)))
        self.mode = np.zeros((n, units), np.int8)

    def parallel_torque(self) -> np.ndarray:
        """tau_ps + tau_limit on each unit's joint, ``(n, units)`` [N·m]."""
        return self.parallel + self.limit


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


class BankStepper:
    """Steps a bank on its prescribed motion, with the motor commands ``ctrl`` ``(n, units)`` it is given, and
    runs the overcenter-lock machine on the MuJoCo foot contact, the joint motion and the spring load.

    The steps between two samples where the lock machine can change (a kinematic cue, a contact edge, a
    watched spring load leaving its window) are one stretch in C (:mod:`mjleg.sim.stretches`); the machine
    runs in Python at the stretch's end. A load crossing is not known in advance: the stretch ends where the
    spring's load on the locked carriage's anchor predicts it, and a stretch in which the load crossed earlier
    is resumed from the state after that step (so every lock transition happens at the sample it would have
    happened at step by step).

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
        self.rec = Recording(time.size, ix.units)
        self.machine = initial_machine(is_knee=ix.is_knee, lockable=ix.lockable)
        self.cues = CueSchedule(kinematic_cues(is_knee=ix.is_knee, angle=motion.unit_angle,
                                               velocity=motion.unit_velocity, settings=lock))
        self._set_machine(self.machine)
        self.seen_contacts = ((bool(self.machine.heel_before[0]), bool(self.machine.toe_before[0]))
                              if ix.lockable.any() else None)
        self.contacts = list(zip(motion.heel, motion.toe, strict=True))
        self._contact_change = _contact_changes(motion.heel, motion.toe)
        self.events: list[tuple[int, LockEvent]] = []  # (leg, event) of the stride being recorded
        self.steps = 0
        self.ctrl = np.zeros((time.size, ix.units))
        self.layout = StretchLayout.of(m)
        self._mocap = mocap
        self._hinge_v, hinge_a = hinge_accelerations(motion.hinge_angle, self.dt)
        mujoco.mj_forward(m, self.d)
        dense = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, self.d, dense)
        diagonal = np.diag(dense).copy()
        self._hinge_force = hinge_a * diagonal[ix.hinge_dof]
        self._carriage_inertia = diagonal[ix.carriage_dof]
        self._knee_units = np.flatnonzero(ix.stop_tendon >= 0)
        # MuJoCo's Euler step integrates joint damping implicitly, v' = v + h (M + h D)^-1 M qacc: the factor
        # from a rotor's velocity change over the step to its (explicit) qacc.
        self._rotor_implicit = 1.0 + self.dt * m.dof_damping[ix.rotor_dof] / diagonal[ix.rotor_dof]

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
                target=_STATE_NAMES[dst], cause=cause, load=float(abs(self.rec.lock_force[k, u])),
                angle=float(self.motion.unit_angle[k, u]),
            )))

    def run(self, k0: int, k1: int, stride_time0: float, progression: float, *, record: bool = False) -> None:
        """Steps ``k0``…``k1 - 1`` of the stride grid, the stride starting at ``stride_time0`` [s] with the
        hip moved forward by ``progression`` [m]; ``record``: a measured stride (keep the lock events and
        every recorded series; otherwise only the parallel and limit torques)."""
        self.steps += k1 - k0
        lockable = self.seen_contacts is not None
        controls = self._controls(k0, k1, progression)
        k = k0
        self._on_gait(k)
        while k < k1:
            if k % ON_GAIT_EVERY == 0:
                self._on_gait(k)
            stop = min(k1, (k // ON_GAIT_EVERY + 1) * ON_GAIT_EVERY)
            event = self._next_event(k) if lockable else k1
            end = self._stretch_end(k, min(stop, event + 1)) if lockable else stop
            rows = self._roll(controls[k - k0:end - k0], k, stride_time0)
            self._store(rows, k, record=record)
            j = self._first_lock_step(k, end, event) if lockable else None
            if j is None:
                k = end
                continue
            if j < end - 1:  # a load crossed before the stretch's end: resume after that step
                mujoco.mj_setState(self.m, self.d, rows.end[j - k], mujoco.mjtState.mjSTATE_FULLPHYSICS)
                self.d.qacc_warmstart[:] = (rows.end[j - k, self.layout.qvel]
                                            - rows.start[j - k, self.layout.qvel]) / self.dt
            self._lock_step(j, stride_time0, record=record)
            k = j + 1

    def _on_gait(self, k: int) -> None:
        """The hinges on the gait at sample ``k``: its angle and the speed the prescription gives there."""
        self.d.qpos[self.ix.hinge_qpos] = self.motion.hinge_angle[k]
        self.d.qvel[self.ix.hinge_dof] = self._hinge_v[k]

    def _controls(self, k0: int, k1: int, progression: float) -> np.ndarray:
        """The control rows of steps ``k0``…``k1 - 1`` (:class:`~mjleg.sim.stretches.StretchLayout`): motor
        commands, the hinges' prescribing forces and every leg's thigh pose; the equality states are written
        per stretch."""
        lay, ix, mo = self.layout, self.ix, self.motion
        controls = np.zeros((k1 - k0, lay.width))
        controls[:, lay.ctrl.start + ix.actuator] = self.ctrl[k0:k1]
        controls[:, lay.applied.start + ix.hinge_dof] = self._hinge_force[k0:k1]
        if self.m.nmocap:
            steps, legs = k1 - k0, self.m.nmocap
            pos = controls[:, lay.mocap_pos].reshape(steps, legs, 3)
            pos[:, self._mocap] = (mo.thigh_pos[k0:k1] + np.array([progression, 0.0, 0.0]))[:, None]
            controls[:, lay.mocap_pos] = pos.reshape(steps, -1)
            quat = controls[:, lay.mocap_quat].reshape(steps, legs, 4)
            quat[:, self._mocap] = mo.thigh_quat[k0:k1, None]
            controls[:, lay.mocap_quat] = quat.reshape(steps, -1)
        return controls

    def _roll(self, controls: np.ndarray, k: int, stride_time0: float) -> StretchRows:
        """The steps of ``controls`` (rows from sample ``k``) in one rollout call, with the equalities as they
        are now; raises through ``check`` if MuJoCo found a bad state."""
        controls[:, self.layout.eq_active] = self.d.eq_active
        rows = roll(self.m, self.d, self.layout, controls)
        if any(self.d.warning[code].number for code in _BAD_STATE_CODES):
            steps = controls.shape[0]
            expected = rows.start[0, 0] + self.dt * np.arange(1, steps + 1)
            bad = int(np.argmax(~np.isclose(rows.time, expected, rtol=0.0, atol=0.5 * self.dt)))
            self._check(self.d, (k + bad, k + bad + 1, stride_time0))
        return rows

    def _store(self, rows: StretchRows, k: int, *, record: bool) -> None:
        """The stretch's per-step quantities (:class:`Recording`) into rows ``k``… of the recording."""
        ix, m, rec = self.ix, self.m, self.rec
        s = rows.start.shape[0]
        span = slice(k, k + s)
        q_joint = rows.qpos(ix.joint_qpos)
        q_carriage = rows.qpos(ix.carriage_qpos)
        rec.parallel[span] = _spring(m, ix.parallel_tendon, q_joint - q_carriage)
        knee = self._knee_units  # the other units' limit torque stays 0
        if knee.size:
            rec.limit[span, knee] = _spring(m, ix.stop_tendon[knee], q_joint[:, knee])
        if not record:
            return
        q_rotor = rows.qpos(ix.rotor_qpos)
        v_rotor = rows.qvel(ix.rotor_dof)
        rec.series[span] = -_spring(m, ix.series_tendon, q_rotor - q_joint)
        rec.rotor_q[span], rec.rotor_v[span] = q_rotor, v_rotor
        rec.rotor_a[span] = rows.acceleration(ix.rotor_dof, self.dt) * self._rotor_implicit
        rec.carriage_q[span] = q_carriage
        rec.lock_force[span] = (self._carriage_inertia * rows.acceleration(ix.carriage_dof, self.dt)
                                + rec.parallel[span])
        rec.joint_next[span] = rows.qpos(ix.joint_qpos, after=True)
        act = ix.actuator
        gear = m.actuator_gear[act, 0]
        bias = m.actuator_biasprm[act]
        rec.motor_force[span] = (m.actuator_gainprm[act, 0] * self.ctrl[span] + bias[:, 0]
                                 + bias[:, 1] * gear * q_rotor + bias[:, 2] * gear * v_rotor)
        rec.mode[span] = self.machine.mode

    def _next_event(self, k: int) -> int:
        """The first sample ``≥ k`` where a kinematic cue can change the machine or a contact changes."""
        heel, toe = self.seen_contacts
        return min(self.cues.next_hit(self.watch, k), int(self._contact_change[2 * heel + toe, k]))

    def _stretch_end(self, k: int, k1: int) -> int:
        """One past the last step of the stretch from ``k``, at most ``k1`` (the caller's bound, one past the
        next cue or contact edge): where a locked spring is predicted to unload (its load on the anchor, from
        the prescribed joint angle)."""
        last = k1 - 1
        w = self.watch
        if w.watch_load and last > k:
            units = self._watched
            q_carriage = self.d.qpos[self.ix.carriage_qpos[units]]
            predicted = _spring(self.m, self.ix.parallel_tendon[units],
                                self.motion.unit_angle[k:last + 1, units] - q_carriage)
            release, _ = _releases(np.abs(predicted), len(w.rising), w.engage_load, w.unload_load)
            last = min(last, k + release)
        return last + 1

    def _first_lock_step(self, k: int, end: int, event: int) -> int | None:
        """The first sample of ``k``…``end - 1`` where the lock machine must step (``event``: the next cue or
        contact edge, :meth:`_next_event`; or a loaded spring unloading), or ``None``.

        A locked spring that becomes loaded changes nothing MuJoCo simulates, only the machine's ``loaded``
        flag: that is set here for the samples up to the machine's next step, as :func:`~mjleg.sim.lock.step`
        would have set it at each of them."""
        w, first = self.watch, event
        if not w.watch_load:
            return first if first < end else None
        load = np.abs(self.rec.parallel[k:end][:, self._watched])
        release, rise = _releases(load, len(w.rising), w.engage_load, w.unload_load)
        first = min(first, k + release)
        seen = (first if first < end else end - 1) - k
        risen = [u for u, r in zip(w.rising, rise, strict=True) if r <= seen]
        if risen:
            loaded = self.machine.loaded.copy()
            loaded[risen] = True
            self._set_machine(dataclasses.replace(self.machine, loaded=loaded))
        return first if first < end else None

    def _set_machine(self, machine: LockMachine) -> None:
        self.machine = machine
        self.watch = wake(machine, self.lock)
        self._watched = np.array(self.watch.rising + self.watch.falling, dtype=int)

    def _lock_step(self, k: int, stride_time0: float, *, record: bool) -> None:
        """The lock machine at step ``k``, with the parallel spring's force on each carriage as its load
        [N·m]."""
        mo = self.motion
        self.seen_contacts = contact = self.contacts[k]
        self.machine, tr = step(self.machine, time=stride_time0 + self.t[k], heel_contact=contact[0],
                                toe_contact=contact[1], angle=mo.unit_angle[k], velocity=mo.unit_velocity[k],
                                load=np.abs(self.rec.parallel[k]), settings=self.lock)
        self._set_machine(self.machine)
        if tr is not None:
            self.toggle(tr, k, record=record)


#: The hinges are put back on the gait at every sample that is a multiple of this (whatever the stretches of
#: a bank, so a leg's steps do not depend on the other legs): the prescription's round-off and the springs'
#: reaction on the 1e12 kg·m² hinge then stay below 1e-13 rad.
ON_GAIT_EVERY = 128

#: MuJoCo's checks for a diverging state (it resets the simulation and counts these).
BAD_STATE = ("mjWARN_BADQACC", "mjWARN_BADQVEL", "mjWARN_BADQPOS")
_BAD_STATE_CODES = tuple(int(getattr(mujoco.mjtWarning, name)) for name in BAD_STATE)


def _spring(m: mujoco.MjModel, tendon: np.ndarray, length: np.ndarray) -> np.ndarray:
    """The force of fixed tendons' dead-band springs at these lengths ``(steps, tendons)``: MuJoCo's
    ``-k (L - clamp(L, lower, upper))`` [N·m]."""
    band = m.tendon_lengthspring[tendon]
    return -m.tendon_stiffness[tendon] * (length - np.clip(length, band[:, 0], band[:, 1]))


def _first_true(flags: np.ndarray) -> np.ndarray:
    """Per column of ``flags`` ``(steps, units)``, the first row that is true (``steps``: none)."""
    return np.where(flags.any(axis=0), flags.argmax(axis=0), flags.shape[0])


def _releases(load: np.ndarray, rising: int, engage: float, unload: float) -> tuple[int, np.ndarray]:
    """Where locked springs unload, from their loads ``(steps, units)`` [N·m], the first ``rising`` columns
    those not yet loaded: the first row where a loaded spring's load is below ``unload`` (a not yet loaded
    one must first exceed ``engage``), ``steps`` if none; and the first row where each not yet loaded spring
    exceeds ``engage``."""
    steps = load.shape[0]
    low = load < unload
    rise = _first_true(load[:, :rising] > engage)
    after_rise = np.arange(steps)[:, None] > rise[None, :]
    release = min(int(_first_true(low[:, :rising] & after_rise).min(initial=steps)),
                  int(_first_true(low[:, rising:]).min(initial=steps)))
    return release, rise


def _contact_changes(heel: list[bool], toe: list[bool]) -> np.ndarray:
    """``out[2 heel + toe, k]``: the first sample ``≥ k`` whose contacts differ from (heel, toe) (``n``:
    none), ``(4, n + 1)``."""
    code = 2 * np.asarray(heel, int) + np.asarray(toe, int)
    return next_true(code[:, None] != np.arange(4)[None, :]).T
