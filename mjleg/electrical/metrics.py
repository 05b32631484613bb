"""Energy-metrics stage (paper eqs. 18–19): per-joint and total energy per stride and peak figures.

Energies are integrals over one periodic stride [J]; positive means drawn from the supply (electrical) or
delivered by the motor shaft (mechanical). The theoretical minimum is the net work the gait requires at the
joints over the stride, sum_j ∫tau_j·omega_j dt (the paper's 4 J on its data); the global efficiency is that
minimum over the total electrical energy (eq. 19).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from mjleg.electrical.pipeline import PerJointResult, PipelineContext, ResultBase, StageBase
from mjleg.sim.signals import peak_abs, rms, stride_integral

__all__ = ["EnergyJoint", "EnergyResult", "EnergyStage"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class EnergyJoint(ResultBase):
    """Stride figures of one joint.

    Attributes:
        electrical_energy: E_j = ∫p_e dt [J] (eq. 18).
        regenerated_energy: −∫min(p_e, 0) dt [J].
        mechanical_energy: ∫p_m dt, p_m = tau_mot·omega_mot at the motor shaft (eq. 15) [J].
        joint_work: ∫tau_gait·omega_joint dt [J].
        copper_loss_energy, transmission_loss_energy, efficiency_factor_loss_energy: [J].
        motor_bookkeeping_error: relative mismatch of ∫u·i = ∫p_m + ∫R·i² (+ ∫L·i·di/dt = 0) [-].
        peak_electrical_power: max |p_e| [W].
        rms_lossy_motor_torque: RMS of the lossy motor torque tau_mot,loss (drivetrain stage), the torque the
            ``rms_torque`` constraint bounds [N·m] (the replay table's "RMS actuator torque" is the lossless
            MuJoCo actuator force, a different quantity); peak_motor_speed: max |omega_mot| [rad/s];
        peak_voltage: max |u| [V];
        rms_current: [A].
    """

    electrical_energy: float
    regenerated_energy: float
    mechanical_energy: float
    joint_work: float
    copper_loss_energy: float
    transmission_loss_energy: float
    efficiency_factor_loss_energy: float
    motor_bookkeeping_error: float
    peak_electrical_power: float
    rms_lossy_motor_torque: float
    peak_motor_speed: float
    peak_voltage: float
    rms_current: float


@dataclasses.dataclass(frozen=True, kw_only=True)
class EnergyResult(PerJointResult):
    """Per-joint figures and totals.

    Attributes:
        total_electrical_energy: E_tot = E_knee + E_ankle [J] (eq. 19; the joints of the stride only).
        theoretical_minimum: net joint work of the stride, both joints [J].
        global_efficiency: theoretical_minimum / total_electrical_energy [-] (NaN if the total is not > 0).
    """

    knee: EnergyJoint | None = None
    ankle: EnergyJoint | None = None
    total_electrical_energy: float
    theoretical_minimum: float
    global_efficiency: float
    joints: tuple[str, ...] = ("knee", "ankle")


def _energy_joint(context: PipelineContext, joint: str, dt: float) -> EnergyJoint:
    jt = context.trace.joint(joint)
    drive = context.result("drivetrain").joint(joint)
    mot = context.result("motor").joint(joint)
    e_ui = stride_integral(mot.terminal_power, dt)
    e_mech = stride_integral(drive.mechanical_power, dt)
    e_cu = stride_integral(mot.copper_loss, dt)
    scale = max(abs(e_ui), abs(e_mech) + abs(e_cu), 1e-12)
    return EnergyJoint(
        electrical_energy=stride_integral(mot.electrical_power, dt),
        regenerated_energy=-stride_integral(np.minimum(mot.electrical_power, 0.0), dt),
        mechanical_energy=e_mech,
        joint_work=stride_integral(np.asarray(jt.gait_torque) * np.asarray(jt.velocity), dt),
        copper_loss_energy=e_cu,
        transmission_loss_energy=stride_integral(drive.transmission_loss_power, dt),
        efficiency_factor_loss_energy=stride_integral(mot.efficiency_factor_loss, dt),
        motor_bookkeeping_error=abs(e_ui - e_mech - e_cu) / scale,
        peak_electrical_power=peak_abs(mot.electrical_power),
        rms_lossy_motor_torque=rms(drive.motor_torque),
        peak_motor_speed=peak_abs(jt.motor_speed),
        peak_voltage=mot.peak_voltage,
        rms_current=mot.rms_current,
    )


class EnergyStage(StageBase):
    """Built-in stage ``energy``: energy per stride, peaks and global efficiency (eqs. 15, 18, 19)."""

    name = "energy"
    requires = ("drivetrain", "motor")
    provides = (
        "electrical_energy",
        "mechanical_energy",
        "joint_work",
        "peak_electrical_power",
        "rms_lossy_motor_torque",
        "peak_motor_speed",
        "peak_voltage",
        "global_efficiency",
    )
    options_type = None

    def run(self, context: PipelineContext) -> EnergyResult:
        _, dt = self.prepare(context)
        joints = {j: _energy_joint(context, j, dt) for j in context.joints}
        total = sum(e.electrical_energy for e in joints.values())
        minimum = sum(e.joint_work for e in joints.values())
        return EnergyResult(
            **joints,
            total_electrical_energy=total,
            theoretical_minimum=minimum,
            global_efficiency=minimum / total if total > 0.0 else math.nan,
            joints=context.joints,
        )
