"""Stretches of the stride grid stepped in C by ``mujoco.rollout``; what each step did, read off its states.

Between two samples where the overcenter-lock machine can change, nothing Python decides acts on the bank: the
motor commands, the thigh pose and the prescription of the hinges are known in advance. A stretch is therefore
one :func:`mujoco.rollout.rollout` call with those schedules as its controls (``mjSTATE_CTRL``,
``mjSTATE_QFRC_APPLIED``, ``mjSTATE_EQ_ACTIVE``, the mocap pose), and the quantities a trace needs are
computed from the states it returns (:class:`StretchRows`), exactly as MuJoCo computed them within the step:

* the hinges are prescribed by an applied force ``I_h a_k`` with ``a_k`` the gait's second difference, so
  MuJoCo's semi-implicit Euler step (``v' = v + h a``, ``q' = q + h v'``) lands each hinge on the gait's angle
  at every sample; ``I_h`` is the hinge's diagonal of the mass matrix (its 1e12 kg·m² armature), so the
  springs' reactions move it by < 1e-13 rad between the samples where it is put back on the gait;
* spring forces are the tendons' dead-band springs on the step-start positions (MuJoCo's ``qfrc_spring``);
* accelerations are the velocity differences over the step (semi-implicit Euler, no damping);
* the motor force is the affine actuator on the step's command and step-start rotor state;
* the lock's constraint force on a carriage is its inertia times its acceleration minus the spring force on it
  (the carriage's only other forces: the equalities).
"""

from __future__ import annotations

import dataclasses

import mujoco
import mujoco.rollout
import numpy as np

__all__ = ["StretchLayout", "StretchRows", "hinge_accelerations", "roll"]

_STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS
_CTRL = int(mujoco.mjtState.mjSTATE_CTRL)
_APPLIED = int(mujoco.mjtState.mjSTATE_QFRC_APPLIED)
_EQ = int(mujoco.mjtState.mjSTATE_EQ_ACTIVE)
_MOCAP_POS = int(mujoco.mjtState.mjSTATE_MOCAP_POS)
_MOCAP_QUAT = int(mujoco.mjtState.mjSTATE_MOCAP_QUAT)


@dataclasses.dataclass(frozen=True, kw_only=True)
class StretchLayout:
    """Where a model's state and control vectors hold what a stretch writes and reads.

    Attributes:
        spec: the ``mjtState`` bits of the control vector.
        width: length of a control row.
        ctrl, applied, eq_active, mocap_pos, mocap_quat: slices of a control row.
        qpos, qvel: slices of a state row (``mjSTATE_FULLPHYSICS``: time, qpos, qvel, ...).
        state_size: length of a state row.
    """

    spec: int
    width: int
    ctrl: slice
    applied: slice
    eq_active: slice
    mocap_pos: slice
    mocap_quat: slice
    qpos: slice
    qvel: slice
    state_size: int

    @classmethod
    def of(cls, m: mujoco.MjModel) -> StretchLayout:
        bits = [_CTRL, _APPLIED, _EQ] + ([_MOCAP_POS, _MOCAP_QUAT] if m.nmocap else [])
        at, parts = 0, {}
        for bit in bits:  # mj_getState orders the parts by bit
            size = mujoco.mj_stateSize(m, bit)
            parts[bit] = slice(at, at + size)
            at += size
        empty = slice(0, 0)
        return cls(spec=sum(bits), width=at, ctrl=parts[_CTRL], applied=parts[_APPLIED],
                   eq_active=parts[_EQ], mocap_pos=parts.get(_MOCAP_POS, empty),
                   mocap_quat=parts.get(_MOCAP_QUAT, empty), qpos=slice(1, 1 + m.nq),
                   qvel=slice(1 + m.nq, 1 + m.nq + m.nv), state_size=mujoco.mj_stateSize(m, _STATE))


def hinge_accelerations(angle: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The step-start speeds ``(q_k − q_{k−1})/h`` [rad/s] and the accelerations
    ``(q_{k+1} − 2 q_k + q_{k−1})/h²`` [rad/s²] that land a semi-implicit Euler step on the periodic samples
    ``angle`` ``(n, hinges)`` [rad] at every sample."""
    backward = angle - np.roll(angle, 1, axis=0)
    return backward / dt, (np.roll(backward, -1, axis=0) - backward) / dt**2


@dataclasses.dataclass(frozen=True, kw_only=True)
class StretchRows:
    """The states of one stretch of ``s`` steps: ``start`` ``(s, nstate)`` before each step, ``end`` after."""

    start: np.ndarray
    end: np.ndarray
    layout: StretchLayout

    def qpos(self, index: np.ndarray, *, after: bool = False) -> np.ndarray:
        return (self.end if after else self.start)[:, self.layout.qpos][:, index]

    def qvel(self, index: np.ndarray, *, after: bool = False) -> np.ndarray:
        return (self.end if after else self.start)[:, self.layout.qvel][:, index]

    def acceleration(self, index: np.ndarray, dt: float) -> np.ndarray:
        """The step's acceleration of the DOFs ``index`` [rad/s²]: the velocity change over the step / h."""
        return (self.qvel(index, after=True) - self.qvel(index)) / dt

    @property
    def time(self) -> np.ndarray:
        return self.end[:, 0]


#: One rollout engine per process, run on the calling thread (a bank is one trajectory; the pool's workers
#: are the parallelism).
_ENGINE = mujoco.rollout.Rollout(nthread=0)


def roll(m: mujoco.MjModel, d: mujoco.MjData, layout: StretchLayout, controls: np.ndarray) -> StretchRows:
    """Step ``d`` through ``controls`` ``(steps, layout.width)`` in one rollout call; ``d`` is left on the
    last state (its warning counters say whether MuJoCo found a bad state)."""
    steps = controls.shape[0]
    states = np.empty((steps + 1, layout.state_size))  # the start, then the state after each step
    mujoco.mj_getState(m, d, states[0], _STATE)
    _ENGINE.rollout([m], [d], states[:1], controls[None], control_spec=layout.spec, skip_checks=True,
                    nstep=steps, initial_warmstart=d.qacc_warmstart[None, :].copy(), state=states[None, 1:])
    mujoco.mj_setState(m, d, states[-1], _STATE)
    return StretchRows(start=states[:-1], end=states[1:], layout=layout)
