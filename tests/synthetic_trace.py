"""Closed-form stride traces for the electrical tests (no rollout needed).

Each joint follows ``theta_j = a·sin(w t)`` with a series-spring torque ``tau_ss = T1·sin(w t + phase) + T0``;
the motor kinematics follow eqs. 5, 7, 8 and the lossless motor torque eq. 10 (eta_m = 1), exactly as the
rollout's trace defines them.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mjleg.params import default_design
from mjleg.sim.trace import JointTrace, StrideTrace

PERIOD = 1.06
N_SAMPLES = 1060


def grid(period: float = PERIOD, n: int = N_SAMPLES) -> np.ndarray:
    return np.arange(n) * (period / n)


def joint_trace(
    t: np.ndarray,
    period: float,
    *,
    amplitude: float = 0.3,
    torque: float = 40.0,
    torque_offset: float = 0.0,
    phase: float = 0.0,
    stiffness: float = 1500.0,
    reduction: float = 300.0,
    rotor_inertia: float = 3.33e-6,
) -> JointTrace:
    w = 2 * np.pi / period
    th, thd, thdd = (
        amplitude * np.sin(w * t),
        amplitude * w * np.cos(w * t),
        -amplitude * w * w * np.sin(w * t),
    )
    tau = torque * np.sin(w * t + phase) + torque_offset
    taud = torque * w * np.cos(w * t + phase)
    taudd = -torque * w * w * np.sin(w * t + phase)
    mot = reduction * (th + tau / stiffness)
    motd = reduction * (thd + taud / stiffness)
    motdd = reduction * (thdd + taudd / stiffness)
    zeros = np.zeros_like(t)
    return JointTrace(
        angle=th,
        velocity=thd,
        acceleration=thdd,
        reference_angle=th,
        tracking_error=zeros,
        gait_torque=tau,
        series_torque=tau,
        parallel_torque=zeros,
        limit_torque=zeros,
        delivered_torque=tau,
        motor_angle=mot,
        motor_speed=motd,
        motor_acceleration=motdd,
        motor_torque=rotor_inertia * motdd + tau / reduction,
        lock_state=np.zeros(t.size, dtype=np.int8),
        lock_force=zeros,
        carriage_angle=zeros,
        reduction=reduction,
    )


def zero_joint(t: np.ndarray, *, reduction: float = 300.0, speed: float = 0.0) -> JointTrace:
    """A joint with no torque at all (optionally with the motor turning at a constant speed)."""
    still = joint_trace(t, PERIOD, amplitude=0.0, torque=0.0, reduction=reduction)
    return dataclasses.replace(still, motor_angle=speed * t, motor_speed=np.full_like(t, speed))


def stride(
    knee: JointTrace | None = None,
    ankle: JointTrace | None = None,
    *,
    period: float = PERIOD,
    n: int = N_SAMPLES,
) -> StrideTrace:
    t = grid(period, n)
    if knee is None:
        # knee: net negative work (sin(phase) < 0), regenerates; ankle: net positive work
        knee = joint_trace(t, period, amplitude=0.5, torque=20.0, phase=-np.pi * 0.75)
    if ankle is None:
        ankle = joint_trace(t, period, amplitude=0.25, torque=25.0, phase=np.pi * 0.6, stiffness=900.0)
    return StrideTrace(
        time=t,
        period=period,
        timestep=period / n,
        knee=knee,
        ankle=ankle,
        heel_contact=np.zeros(n, dtype=bool),
        toe_contact=np.zeros(n, dtype=bool),
        events=(),
        strides_run=1,
        periodicity_residual=0.0,
    )


def design():
    return default_design()
