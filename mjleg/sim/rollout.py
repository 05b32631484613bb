"""The stride rollout: the gait is prescribed kinematically, MuJoCo simulates rotors, carriages and springs.

Per MuJoCo step (all legs of a bank at once): the thigh (mocap) is posed from the gait and an applied force
lands each prosthesis joint on the gait's angle; MuJoCo computes the springs (series, parallel, the knee stop:
tendons, see :mod:`mjleg.sim.model`), solves the lock/follow equalities, applies the motor actuator
(feedforward + PD, see below) and integrates the rotors and carriages. Between two samples where the
overcenter-lock machine (:mod:`mjleg.sim.lock`) can change, the steps run in C, one ``mujoco.rollout`` call
per stretch; at a stretch's end the machine sees the MuJoCo foot–floor contact, the joint motion and the
spring load, and toggles the equalities (``data.eq_active``) for the next step (:mod:`mjleg.sim.bank`).

Motor controller (an SEA torque controller): the series spring must deliver
``tau_ss* = tau_gait − tau_ps − tau_limit`` so that the joint receives the gait torque. The reference
``theta_mot* = N (theta_j + tau_ss*/K_s)`` (eq. 5) and the feedforward ``tau_ff = I_mot dd(theta_mot*) +
tau_ss*/N`` (eq. 10) are computed on the stride grid; PD feedback on the motor shaft corrects the discrete-
time drift. ``tau_ps`` and ``tau_limit`` are the MuJoCo forces measured in the previous stride (they depend on
the prescribed kinematics only, so one stride is enough), smoothed by a periodic running mean as in the paper
(applied twice by default, see :class:`RolloutSettings`). The reference's derivatives are the grid differences
that MuJoCo's semi-implicit Euler step realises (see :func:`_motor_reference`), and the recorded
motor speed is the step's midpoint speed, so torque and speed are paired at the same instant.

Schedule: a warm-up from the swing's peak knee flexion (≈ 0.3 stride; the knee locks in late swing, so the
locks are in their periodic state at t = 0, see :func:`_warmup_start`; a bank without a knee unit starts
just before touch-down instead, ≈ 0.1 stride), one stride that measures the parallel
and limit torques (its last ``settle_time`` already runs on the final reference, so the controller's reset
transient has decayed), then measured strides until two consecutive strides agree (``periodic_tolerance``) or
``max_strides`` is reached. The last stride is returned.
Foot–floor contacts come from MuJoCo collision detection on the same prescribed kinematics (design
independent, computed once per gait) and the dynamic steps run with contacts disabled, since the prescribed
leg receives no contact forces.

The stretches and the addresses of every unit in the MuJoCo arrays are :mod:`mjleg.sim.bank`; this module
holds the schedule (:func:`simulate`), the motor reference (:func:`_motor_reference`) and the trace assembly.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

import mujoco
import numpy as np

from mjleg import __version__
from mjleg.errors import DivergenceError, GaitError
from mjleg.motors import Motor
from mjleg.params import LegDesign, check_count, check_range
from mjleg.sim.bank import BAD_STATE, BankStepper, bank_index, prescribed
from mjleg.sim.gait import Gait, GaitSample
from mjleg.sim.kinematics import leg_geometry
from mjleg.sim.lock import LockSettings
from mjleg.sim.model import JOINTS, LegModel, build_model
from mjleg.sim.signals import periodic_running_mean
from mjleg.sim.trace import JointTrace, LockEvent, StrideTrace

__all__ = [
    "RolloutSettings", "ContactSchedule", "simulate", "simulate_design", "contact_schedule", "stride_grid",
    "joint_torques",
]


@dataclasses.dataclass(frozen=True, kw_only=True)
class RolloutSettings:
    """Settings of the stride rollout.

    Attributes:
        smoothing_window: width of the periodic running mean applied to the measured parallel and limit
            torques before they enter the motor reference [s] (the paper's running-mean filter); 0 disables
            it.
        smoothing_passes: how many times that running mean is applied (1–4). With 2 (default, a triangular
            window over twice the width) a spring's kink becomes a continuous second derivative of the series-
            torque target, so the feedforward torque has no step and the stride's energy and raw peak power
            converge with the timestep (< 0.3 % and < 2 % from 1 to 0.5 ms, docs/model.md); with 1
            the target's second derivative is a box whose edges put torque steps into the motor, whose
            sampled peak power then moves by up to ~6 % between 1 and 0.5 ms.
        periodic_tolerance: two consecutive strides whose motor torques differ by less than this count as
            periodic [N·m].
        max_strides: most measured strides to run (≥ 1). With 1 the periodicity is not checked (the
            residual is reported as NaN); the optimiser uses that, the replay the default.
        settle_time: the rotors are reset onto the final motor reference this long before the measured
            strides, so that the controller's reset transient has decayed when they start [s].
        lock: thresholds of the overcenter lock.
        drivers_off: the motor drivers are off (battery empty): no motor torque (ctrl 0; the model's actuator
            bias must be off too, see :func:`mjleg.sim.fallback.passive_model`, which also sets the rotor
            damping of an open or shorted winding); periodicity is judged on the series-spring torque.
    """

    smoothing_window: float = 0.01
    smoothing_passes: int = 2
    periodic_tolerance: float = 1e-6
    max_strides: int = 4
    settle_time: float = 0.1
    lock: LockSettings = dataclasses.field(default_factory=LockSettings)
    drivers_off: bool = False

    def __post_init__(self) -> None:
        check_range("smoothing_window", self.smoothing_window, low=0.0, high=0.2)
        check_count("smoothing_passes", self.smoothing_passes, low=1, high=4, error=ValueError)
        check_range("periodic_tolerance", self.periodic_tolerance, low=0.0, low_inclusive=False)
        check_range("settle_time", self.settle_time, low=0.0, high=0.5, low_inclusive=False)
        check_count("max_strides", self.max_strides, low=1, error=ValueError)


@dataclasses.dataclass(frozen=True, kw_only=True)
class ContactSchedule:
    """Foot–floor contact flags on the stride grid, from MuJoCo collision detection. Arrays ``(n,)``."""

    time: np.ndarray
    heel: np.ndarray
    toe: np.ndarray


def stride_grid(gait: Gait, timestep: float) -> tuple[np.ndarray, float]:
    """Uniform grid over one stride with the timestep adjusted so a whole number of steps fits [s]."""
    n = max(int(round(gait.period / timestep)), 50)
    dt = gait.period / n
    return np.arange(n) * dt, dt


def _thigh_quat(angle: np.ndarray) -> np.ndarray:
    """Quaternions (w, x, y, z) of the thigh: rotation about −y by (thigh angle − 90°)."""
    half = 0.5 * (angle - 0.5 * math.pi)
    q = np.zeros((angle.size, 4))
    q[:, 0] = np.cos(half)
    q[:, 2] = -np.sin(half)
    return q


def thigh_pose(s: GaitSample) -> tuple[np.ndarray, np.ndarray]:
    """Thigh (mocap) positions ``(n, 3)`` [m] and quaternions ``(n, 4)`` (w, x, y, z) for the gait samples."""
    pos = np.column_stack([s.hip_x, np.zeros_like(s.hip_x), s.hip_y])
    return pos, _thigh_quat(s.thigh_angle)


#: Contact schedules by (id(gait), timestep), with the gait kept alive so its id stays valid; design
#: independent, so one MuJoCo collision sweep serves every rollout of a gait (oldest dropped beyond 8).
_CONTACT_CACHE: dict[tuple[int, float], tuple[Gait, ContactSchedule]] = {}
_CONTACT_CACHE_SIZE = 8


def contact_schedule(
    gait: Gait, *, timestep: float = 1e-3, leg_model: LegModel | None = None
) -> ContactSchedule:
    """Heel and toe contact over one stride from MuJoCo collision detection on the prescribed kinematics.

    A geom is in contact when MuJoCo reports a contact with the floor, i.e. within its margin. The foot is the
    one of the gait's kinematic mode (:func:`mjleg.sim.kinematics.leg_geometry`): tabulated, heel and toe
    spheres with a 15 mm margin, which absorbs the centimetre-level foot height error of rigid-segment
    kinematics driven by tabulated joint angles; segments, heel, forefoot and toe spheres placed from the
    markers with a 2 mm margin (the forefoot counts as toe contact).

    A gait without some channels (:attr:`~mjleg.sim.gait.Gait.standins`: one joint, or no thigh/hip columns)
    has no foot kinematics: heel and toe are then in contact over the stance phase, from heel contact (t = 0)
    to the data's toe-off.

    The schedule depends on the gait and the timestep only (not on the design, nor on ``leg_model``, which
    merely saves building a model), so it is computed once per gait object and timestep; its arrays are
    read-only.
    """
    key = (id(gait), float(timestep))
    cached = _CONTACT_CACHE.get(key)
    if cached is not None and cached[0] is gait:
        return cached[1]
    schedule = _contact_sweep(gait, timestep, leg_model)
    for arr in (schedule.time, schedule.heel, schedule.toe):
        arr.setflags(write=False)
    while len(_CONTACT_CACHE) >= _CONTACT_CACHE_SIZE:
        _CONTACT_CACHE.pop(next(iter(_CONTACT_CACHE)))
    _CONTACT_CACHE[key] = (gait, schedule)
    return schedule


def _contact_sweep(gait: Gait, timestep: float, leg_model: LegModel | None) -> ContactSchedule:
    """:func:`contact_schedule` computed: every contact the model can make is a foot sphere's with the floor
    (the leg's other geoms do not collide), so a sample's contacts are read from MuJoCo's contact geoms."""
    if not gait.kinematic_contact:
        t, _ = stride_grid(gait, timestep)
        stance = t < (gait.events.toe_off if gait.events.toe_off is not None else gait.period)
        return ContactSchedule(time=t, heel=stance.copy(), toe=stance.copy())
    geometry = leg_geometry(gait)
    usable = (leg_model is not None and leg_model.n_legs == 1 and not leg_model.dynamics_only
              and leg_model.geometry == geometry)
    lm = leg_model if usable else None
    if lm is None:
        from mjleg.params import default_design

        lm = build_model(default_design(), timestep=timestep, geometry=geometry)
    m = lm.model
    d = mujoco.MjData(m)
    t, _ = stride_grid(gait, timestep)
    s = gait.sample(t)
    floor = m.geom("floor").id
    prefix = lm.prefix[0]
    heel_id = m.geom(prefix + "heel").id
    toe_names = ("toe", "forefoot") if lm.geometry.forefoot_point is not None else ("toe",)
    toe_ids = np.array([m.geom(prefix + name).id for name in toe_names])
    knee_q, ankle_q = lm.hinges[0]["knee"][0], lm.hinges[0]["ankle"][0]
    heel = np.zeros(t.size, bool)
    toe = np.zeros(t.size, bool)
    pos, quat = thigh_pose(s)
    mocap = lm.mocap_ids[0]
    for k in range(t.size):
        d.mocap_pos[mocap] = pos[k]
        d.mocap_quat[mocap] = quat[k]
        d.qpos[knee_q] = s.knee_angle[k]
        d.qpos[ankle_q] = s.ankle_angle[k]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        if d.ncon:
            pairs = d.contact.geom[: d.ncon]
            with_floor = pairs[(pairs == floor).any(axis=1)]
            heel[k] = bool((with_floor == heel_id).any())
            toe[k] = bool(np.isin(with_floor, toe_ids).any())
    return ContactSchedule(time=t, heel=heel, toe=toe)


@dataclasses.dataclass(frozen=True)
class _Reference:
    """Motor reference per step of the stride grid; arrays ``(n, legs)``."""

    motor_angle: np.ndarray
    motor_speed: np.ndarray
    ctrl: np.ndarray


def _motor_reference(lm: LegModel, joint: str, s: GaitSample, dt: float, parallel: np.ndarray,
                     torque: np.ndarray) -> _Reference:
    """Closed-form SEA reference (eqs. 5, 7, 8, 10 without efficiency) for ``joint`` of every leg; ``torque``
    ``(n, legs)`` is the joint torque to deliver (:func:`joint_torques`).

    The motor angle ``theta_mot* = N (theta_j + tau_ss*/K_s)`` is sampled on the stride grid and its
    derivatives are the differences that MuJoCo's semi-implicit Euler step realises exactly: with
    ``v_{k+1} = v_k + h a_k`` and ``q_{k+1} = q_k + h v_{k+1}``, a rotor on the sampled reference has the
    step-start speed ``(q_k − q_{k−1})/h`` and the acceleration ``(q_{k+1} − 2 q_k + q_{k−1})/h²``. At a kink
    of ``tau_ss*`` (a parallel spring engaging or releasing, the knee stop) these differences stay within the
    range of the neighbouring slopes, where a cubic spline through the samples overshoots and puts one-sample
    spikes into the feedforward torque.
    """
    tau_ss = torque - parallel
    ks = np.array([d.joint(joint).series_stiffness for d in lm.designs])
    red = np.array([d.joint(joint).reduction for d in lm.designs])
    inertia = np.array([mot[joint].rotor_inertia_kg_m2 for mot in lm.motors])
    theta = s.angle(joint)[:, None]
    motor_angle = red * (theta + tau_ss / ks)
    backward = motor_angle - np.roll(motor_angle, 1, axis=0)
    motor_speed = backward / dt
    motor_acc = (np.roll(backward, -1, axis=0) - backward) / dt**2
    kp, kd = lm.controller.gains(inertia)
    ff = inertia * motor_acc + tau_ss / red
    ctrl = ff + kp * motor_angle + kd * motor_speed
    return _Reference(motor_angle, motor_speed, ctrl)


def joint_torques(leg_model: LegModel, gait: Gait, s: GaitSample) -> dict[str, np.ndarray]:
    """The torque each joint of each leg must deliver on the samples ``s``, ``{joint: (n, legs)}`` [N·m].

    The gait's torque source: ``"gait"``, the data's moments (the same for every leg); ``"dynamics"``, MuJoCo
    inverse dynamics of each leg's own segments and motors with the measured ground reaction
    (:func:`mjleg.sim.dynamics.joint_torques`).
    """
    legs = leg_model.n_legs
    if gait.torques != "dynamics":
        return {j: np.repeat(s.torque(j)[:, None], legs, 1) for j in JOINTS}
    from mjleg.sim.dynamics import joint_torques as inverse

    per_leg = [inverse(gait, s.time, geometry=leg_model.geometry, motors=leg_model.motors[leg])
               for leg in range(legs)]
    return {j: np.column_stack([r.torque(j) for r in per_leg]) for j in JOINTS}


def _leaking_units(measured: np.ndarray, used: np.ndarray, tail: int, *, tolerance: float) -> np.ndarray:
    """Units whose parallel torque in the reference's warm-up stretch (samples ``tail`` on, ``(n, units)``
    [N·m]) differs from the measured stride's by more than ``tolerance`` [N·m]: the lock ended the warm-up in
    another state than the measured stride, so the reference must be rebuilt from the measured stride."""
    return np.flatnonzero(np.max(np.abs(measured[tail:] - used[tail:]), axis=0) > tolerance)


def _warmup_start(knee_angle: np.ndarray, latest: int, *, knee_unit: bool, foot_down: np.ndarray,
                  margin: int = 0) -> int:
    """Sample where the warm-up starts: the swing's peak knee flexion (the stride's maximum), or mid-stride if
    that comes after ``latest``; without a knee unit, as late as ``latest - margin`` if the foot stays off the
    ground from that peak on (``foot_down``: heel or toe contact per sample).

    From the peak of swing every lock reaches its periodic state by the end of the stride whatever the design:
    the ankle is free in swing (its spring, anchored at the plantarflexion minimum after heel strike, is
    unloaded beyond toe-off), and the knee has seen its swing flexion, so it arms and locks in late swing. An
    ankle stays free until the foot touches down, and the lock machine starts free, so without a knee unit
    the steps from the peak to the last sample before touch-down change nothing that is kept: the rotors
    are reset on the final reference ``settle_time`` before the measured strides, and a free or missing
    parallel spring carries no load. A fixed spring (FSS) does, and its carriage starts undeflected: the
    caller gives a ``margin`` for that transient (the soft lock's 2 ms time constant) to decay before the
    warm-up's tail, whose parallel torque the motor reference uses.
    """
    peak = int(np.argmax(knee_angle))
    start = peak if peak < latest else knee_angle.size // 2
    latest -= margin
    if knee_unit or latest <= start:
        return start
    touch = np.flatnonzero(foot_down[start:latest + 1])
    if touch.size == 0:
        return latest
    return start + max(int(touch[0]) - 1, 0)


#: A unit whose parallel torque in the warm-up's tail differs from the measured stride's by more than this
#: many periodic tolerances gets its motor reference rebuilt from the measured stride (once per rollout).
LEAK_FACTOR = 1000.0


class _MotorReference:
    """The SEA controller's reference of every unit from the parallel and limit torques it must add to
    (:func:`_motor_reference` per joint, on the smoothed torques), and the motor commands from it."""

    def __init__(self, leg_model: LegModel, s: GaitSample, dt: float, torque: dict[str, np.ndarray],
                 settings: RolloutSettings) -> None:
        self.leg_model, self.s, self.dt, self.torque, self.settings = leg_model, s, dt, torque, settings
        self.width = int(round(settings.smoothing_window / dt))

    def smooth(self, parallel: np.ndarray) -> np.ndarray:
        """The paper's running mean on tau_ps + tau_limit ``(n, units)`` [N·m], ``smoothing_passes`` times."""
        for _ in range(self.settings.smoothing_passes):
            parallel = periodic_running_mean(parallel, self.width)
        return parallel

    def build(self, parallel: np.ndarray) -> _Reference:
        """The reference on ``parallel`` (already smoothed), arrays ``(n, units)``; with the drivers off the
        commands are zero."""
        lm, legs = self.leg_model, self.leg_model.n_legs
        parts = [_motor_reference(lm, j, self.s, self.dt, parallel[:, i * legs:(i + 1) * legs],
                                  self.torque[j]) for i, j in enumerate(lm.joints)]
        ctrl = np.concatenate([r.ctrl for r in parts], axis=1)
        return _Reference(motor_angle=np.concatenate([r.motor_angle for r in parts], axis=1),
                          motor_speed=np.concatenate([r.motor_speed for r in parts], axis=1),
                          ctrl=np.zeros_like(ctrl) if self.settings.drivers_off else ctrl)


def _use(bank: BankStepper, ref: _Reference, *, rotors_at: int | None = None) -> None:
    """Drive the bank with ``ref`` (and put its rotors on the reference at sample ``rotors_at``)."""
    bank.ctrl = ref.ctrl
    if rotors_at is not None:
        bank.set_rotors(ref.motor_angle[rotors_at], ref.motor_speed[rotors_at])


def _periodic_stride(bank: BankStepper, reference: _MotorReference, gait: Gait,
                     settings: RolloutSettings) -> tuple[int, float]:
    """Run the schedule (module docstring) to the periodic stride, which stays in ``bank.rec``; returns the
    strides run and the periodicity residual [N·m] (NaN when one measured stride was run)."""
    n, ix, rec = bank.t.size, bank.ix, bank.rec
    settle = min(max(int(round(settings.settle_time / bank.dt)), 1), n // 2)
    fixed_spring = ~ix.lockable & (bank.m.tendon_stiffness[ix.parallel_tendon] > 0.0)
    start = _warmup_start(reference.s.knee_angle, n - settle, knee_unit=bool(ix.is_knee.any()),
                          foot_down=np.logical_or(bank.motion.heel, bank.motion.toe),
                          margin=settle if fixed_spring.any() else 0)
    bank.start(start)
    _use(bank, reference.build(np.zeros((n, ix.units))), rotors_at=start)
    # Warm-up: the locks reach their periodic state; its tail gives tau_ps, tau_limit for the stride's end.
    bank.run(start, n, -gait.period, -gait.stride_length)
    tail = rec.parallel_torque()[n - settle:]
    # Stride 1: measure the parallel and limit torques the motor reference needs ...
    bank.run(0, n - settle, 0.0, 0.0)
    parallel = rec.parallel_torque()
    parallel[n - settle:] = tail
    # ... and settle the rotors on the new reference before the measured strides start.
    _use(bank, reference.build(reference.smooth(parallel)), rotors_at=n - settle)
    bank.run(n - settle, n, 0.0, 0.0)
    strides, rebuilt, residual, previous = 1, False, math.nan, None
    for measured in range(1, settings.max_strides + 1):
        bank.events.clear()
        strides += 1
        bank.run(0, n, 0.0, measured * gait.stride_length, record=True)
        motor_torque = (rec.series if settings.drivers_off else rec.motor_force).copy()
        if not rebuilt and measured < settings.max_strides:
            # A lock that ended the warm-up in another state than this stride left the warm-up's torque in
            # the reference: rebuild those units' reference from this (whole, measured) stride.
            now = rec.parallel_torque()
            leaking = _leaking_units(now, parallel, n - settle,
                                     tolerance=LEAK_FACTOR * settings.periodic_tolerance)
            if leaking.size:
                parallel[:, leaking] = now[:, leaking]
                _use(bank, reference.build(reference.smooth(parallel)))
                rebuilt, previous = True, None
                continue
        if previous is not None:
            residual = float(np.max(np.abs(motor_torque - previous)))
            if residual < settings.periodic_tolerance:
                break
        previous = motor_torque
    return strides, residual


def simulate(
    leg_model: LegModel,
    gait: Gait,
    *,
    settings: RolloutSettings | None = None,
    contacts: ContactSchedule | None = None,
) -> list[StrideTrace]:
    """Run every leg of ``leg_model`` on ``gait`` to the periodic state; return the last stride of each leg.

    Args:
        leg_model: a model from :func:`mjleg.sim.model.build_model` (one leg, or a bank).
        gait: the reference stride.
        settings: rollout settings; default :class:`RolloutSettings`.
        contacts: contact schedule on this gait's grid; computed with MuJoCo if omitted.

    Returns:
        One :class:`~mjleg.sim.trace.StrideTrace` per leg, in the model's leg order.

    The model is left set up for rollouts: timestep on the stride grid, contacts disabled, lock anchors and
    dead bands as the last step left them (:func:`mjleg.sim.model.apply_design` resets the anchors).
    """
    settings = settings or RolloutSettings()
    missing = [j for j in leg_model.joints if j not in gait.joints]
    if missing:
        raise GaitError(f"{gait.source}: the gait has no {' and '.join(missing)} columns, but the model has "
                        f"a {' and '.join(missing)} unit; build it with joints={list(gait.joints)}")
    m = leg_model.model
    t, dt = stride_grid(gait, m.opt.timestep)
    if contacts is None:
        contacts = contact_schedule(gait, timestep=m.opt.timestep, leg_model=leg_model)
    if contacts.time.size != t.size:
        raise ValueError(f"contacts has {contacts.time.size} samples, the stride grid {t.size}")
    s = gait.sample(t)
    m.opt.timestep = dt
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    ix = bank_index(leg_model)
    if settings.drivers_off and np.any(m.actuator_biasprm[ix.actuator, :3] != 0.0):
        raise ValueError("drivers_off needs the motor actuators' bias (PD) off: build the model with "
                         "mjleg.sim.fallback.passive_model")
    dof_leg = ix.dof_leg()

    def check(d: mujoco.MjData, segment: tuple[int, int, float]) -> None:
        check_divergence(d, dt, t, dof_leg, leg_model.designs, (), segment=segment)

    bank = BankStepper(m, ix, prescribed(ix, s, contacts.heel, contacts.toe, thigh_pose(s)), time=t,
                       mocap=leg_model.mocap_ids, lock=settings.lock, check=check)
    torque = joint_torques(leg_model, gait, s)
    strides, residual = _periodic_stride(bank, _MotorReference(leg_model, s, dt, torque, settings), gait,
                                         settings)
    rec = bank.rec
    check_divergence(bank.d, dt, t, dof_leg, leg_model.designs,
                     [rec.rotor_q, rec.rotor_v, rec.rotor_a, rec.carriage_q, rec.motor_force])
    return _traces(leg_model, gait, s, bank, torque, contacts, strides=strides, residual=residual)


def _unit_series(bank: BankStepper, s: GaitSample) -> dict[str, np.ndarray]:
    """The recorded stride as per-unit series, each ``(units, n)`` and C-contiguous (one gather and one
    transposed copy per array), so a unit's series is a row of it; with the trace's derived series (delivered
    torque, motor-shaft quantities, tracking error) computed for every unit at once."""
    rec, ix, dt = bank.rec, bank.ix, bank.dt

    def rows(recorded: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(recorded.T)

    red = ix.reduction[:, None]
    tau_ss, tau_ps, tau_lim = rows(rec.series), rows(rec.parallel), rows(rec.limit)
    rotor_v, rotor_a = rows(rec.rotor_v), rows(rec.rotor_a)
    following = np.concatenate([np.repeat(np.roll(s.angle(j), -1)[None, :], ix.legs, 0) for j in ix.joints])
    return {
        "angle": np.ascontiguousarray(bank.motion.unit_angle.T),
        "velocity": np.ascontiguousarray(bank.motion.unit_velocity.T),
        "series_torque": tau_ss, "parallel_torque": tau_ps, "limit_torque": tau_lim,
        "delivered_torque": tau_ss + tau_ps + tau_lim,
        "motor_angle": red * rows(rec.rotor_q),
        # Midpoint speed: the step-start velocity is half a step behind the torque of the step.
        "motor_speed": red * (rotor_v + 0.5 * dt * rotor_a),
        "motor_acceleration": red * rotor_a,
        "motor_torque": rows(rec.motor_force),
        "lock_state": np.ascontiguousarray(rec.mode.T),
        "lock_force": rows(rec.lock_force),
        "carriage_angle": rows(rec.carriage_q),
        "tracking_error": rows(rec.joint_next) - following,
    }


def _joint_trace(bank: BankStepper, series: dict[str, np.ndarray], s: GaitSample, torque: np.ndarray,
                 joint: str, u: int) -> JointTrace:
    """Unit ``u``'s series over the measured stride (``torque``: the joint torque it delivers, ``(n,)``;
    ``series``: :func:`_unit_series`, whose rows it views)."""
    return JointTrace(
        **{name: block[u] for name, block in series.items()},
        acceleration=s.acceleration(joint).copy(),
        reference_angle=s.angle(joint).copy(),
        gait_torque=torque.copy(),
        reduction=float(bank.ix.reduction[u]),
        lock_end_state=int(bank.machine.mode[u]),
    )


def _traces(leg_model: LegModel, gait: Gait, s: GaitSample, bank: BankStepper, torque: dict[str, np.ndarray],
            contacts: ContactSchedule, *, strides: int, residual: float) -> list[StrideTrace]:
    """One :class:`StrideTrace` per leg from the bank's recording of the measured stride."""
    legs, t = leg_model.n_legs, bank.t
    series = _unit_series(bank, s)
    events: dict[int, list[LockEvent]] = {leg: [] for leg in range(legs)}
    for leg, event in bank.events:
        events[leg].append(event)
    traces = []
    for leg in range(legs):
        joints: dict[str, JointTrace | None] = dict.fromkeys(JOINTS)
        for i, j in enumerate(leg_model.joints):
            joints[j] = _joint_trace(bank, series, s, torque[j][:, leg], j, i * legs + leg)
        traces.append(StrideTrace(
            time=t.copy(), period=gait.period, timestep=bank.dt, knee=joints["knee"], ankle=joints["ankle"],
            heel_contact=contacts.heel.copy(), toe_contact=contacts.toe.copy(),
            events=tuple(events[leg]), strides_run=strides,
            periodicity_residual=residual, steps_simulated=bank.steps,
            meta={
                "design": leg_model.designs[leg].to_dict(),
                "gait": {"source": gait.source, "period_s": gait.period,
                         "subject_mass_kg": gait.subject_mass_kg, "stride_length_m": gait.stride_length,
                         "kinematics": gait.kinematics, "torques": gait.torques,
                         "toe_off_s": gait.events.toe_off,
                         "cutoff_hz": gait.cutoff_hz, "derivative": gait.derivative},
                "versions": {"mjleg": __version__, "mujoco": mujoco.__version__, "numpy": np.__version__},
                "timestep": bank.dt,
            },
        ))
    return traces




def check_divergence(
    d: mujoco.MjData,
    dt: float,
    t: np.ndarray,
    dof_leg: dict[int, int],
    designs: Sequence[LegDesign],
    recorded: Sequence[np.ndarray],
    *,
    segment: tuple[int, int, float] | None = None,
) -> None:
    """Raise :class:`~mjleg.errors.DivergenceError` if the rollout diverged.

    MuJoCo resets the data when an acceleration, velocity or position goes bad (NaN or beyond 1e10) and counts
    a warning. Called at the end of each simulated segment (``segment = (k0, k1, stride_time0)``: grid steps
    ``k0..k1`` starting at stride time ``stride_time0``): a reset sets the simulation time to 0, so ``d.time``
    counts the steps since the last reset, which gives its step (the first one when the segment had one).
    Called with ``recorded`` rows, any non-finite row is reported. The error's ``legs`` attribute lists the
    bank legs at fault (all legs when unknown).
    """
    if segment is not None:
        k0, k1, t0 = segment
        for name in BAD_STATE:
            w = d.warning[int(getattr(mujoco.mjtWarning, name))]
            if not w.number:
                continue
            k = min(max(k1 - int(round(d.time / dt)), k0), k1 - 1)
            leg = dof_leg.get(int(w.lastinfo))
            legs = [leg] if leg is not None else list(range(len(designs)))
            more = "" if w.number == 1 else f" (the last of {w.number} resets in steps {k0}..{k1 - 1})"
            err = DivergenceError(
                f"rollout diverged: MuJoCo found a bad {name[10:].lower()} (DOF {w.lastinfo}) and reset the "
                f"simulation at step {k} of the stride grid ({'warm-up, ' if t0 < 0 else ''}stride time "
                f"t = {t0 + t[k]:.4f} s){more}; "
                f"design: {designs[legs[0]].describe()}"
            )
            err.legs = legs  # type: ignore[attr-defined]
            raise err
    for arr in recorded:
        rows = np.flatnonzero(~np.isfinite(arr).all(axis=1))
        if rows.size:
            k = int(rows[0])
            who = (designs[0].describe() if len(designs) == 1
                   else f"one of the {len(designs)} legs of the bank")
            err = DivergenceError(f"rollout diverged: non-finite state from step {k} of the stride "
                                  f"(t = {t[k]:.4f} s); design: {who}")
            err.legs = list(range(len(designs)))  # type: ignore[attr-defined]
            raise err


def simulate_design(
    design: LegDesign,
    gait: Gait,
    *,
    timestep: float = 1e-3,
    settings: RolloutSettings | None = None,
    catalogue: Mapping[str, Motor] | None = None,
) -> StrideTrace:
    """Build a one-leg model of ``design`` and return its periodic stride (convenience wrapper).

    Only the gait's joints get their actuation unit (a one-joint gait simulates that joint alone; the trace
    has no series for the other).

    ``catalogue`` holds user motors extending the built-in catalogue (see
    :func:`mjleg.motors.user_catalogue`).
    """
    lm = build_model(design, timestep=timestep, catalogue=catalogue, joints=gait.joints,
                     geometry=leg_geometry(gait))
    return simulate(lm, gait, settings=settings)[0]
