"""DC motor electrical stage (paper eqs. 12–17), SI units.

From the lossy motor torque of the drivetrain stage and the motor speed::

    i   = tau_mot / K_mot                                    # eq. 14 as intended (printed: theta_dot = tau/K)
    u   = R·i [+ L·di/dt] + K_mot·omega_mot                   # eq. 13 (+ winding inductance, optional)
    p_e = u·i·eta_e,  eta_e = 1/eta_me if u·i > 0 else eta_me # eqs. 16–17 (printed with theta_dot for i)

``eta_me`` is the motor's maximum efficiency (datasheet); the factor is optional. R is the datasheet terminal
resistance at its reference temperature unless :attr:`MotorModelOptions.winding_temperature_C` is given, in
which case it is scaled with copper's temperature coefficient (:data:`COPPER_ALPHA_PER_K`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mjleg.electrical.pipeline import PerJointResult, PipelineContext, ResultBase, StageBase
from mjleg.errors import DesignError
from mjleg.motors import Motor
from mjleg.options import set_flag, set_range
from mjleg.sim.signals import peak_abs, periodic_derivative, rms

__all__ = [
    "COPPER_ALPHA_PER_K",
    "MotorModelOptions",
    "MotorJoint",
    "MotorResult",
    "MotorStage",
    "resistance_at",
    "motor_electrical",
    "MotorArrays",
    "motor_arrays",
]

#: Temperature coefficient of the resistance of annealed copper near 20 °C [1/K] (IEC 60028: 0.00393).
COPPER_ALPHA_PER_K = 0.00393


def resistance_at(motor: Motor, temperature_C: float, *, alpha: float = COPPER_ALPHA_PER_K) -> float:
    """Winding resistance [Ω] at ``temperature_C``: R_ref·(1 + alpha·(T − T_ref))."""
    return motor.resistance_ohm * (1.0 + alpha * (temperature_C - motor.resistance_reference_temperature_C))


@dataclasses.dataclass(frozen=True, kw_only=True)
class MotorModelOptions:
    """Options of the DC motor model. Defaults follow the paper.

    Attributes:
        efficiency_factor: apply the eta_me factor of eqs. 16–17 (default on, as in the paper).
        inductance: add L·di/dt to the voltage when the motor data give L > 0 (default off: the paper
            neglects the inductance).
        winding_temperature_C: take R at this winding temperature [°C] instead of the datasheet reference
            temperature; ``None`` (default) uses the datasheet value.
    """

    efficiency_factor: bool = True
    inductance: bool = False
    winding_temperature_C: float | None = None

    def __post_init__(self) -> None:
        set_flag(self, "efficiency_factor")
        set_flag(self, "inductance")
        if self.winding_temperature_C is not None:
            set_range(self, "winding_temperature_C", low=-50.0, high=300.0)


@dataclasses.dataclass(frozen=True, kw_only=True)
class MotorJoint(ResultBase):
    """Electrical quantities of one joint's motor (arrays over the stride).

    Attributes:
        current: i [A].
        voltage: terminal voltage u [V].
        back_emf: K·omega [V].
        terminal_power: u·i [W].
        electrical_power: p_e [W] (eq. 16; equals terminal_power when the eta_me factor is off).
        copper_loss: R·i² [W].
        efficiency_factor_loss: p_e − u·i [W], the loss the eta_me factor adds.
        resistance: R used [Ω].
        inductance: L used [H] (0 when not applied).
        eta_me: motor maximum efficiency used by the factor (1 when the factor is off).
        rms_current [A], peak_current [A], peak_voltage [V]: stride figures.
    """

    current: np.ndarray
    voltage: np.ndarray
    back_emf: np.ndarray
    terminal_power: np.ndarray
    electrical_power: np.ndarray
    copper_loss: np.ndarray
    efficiency_factor_loss: np.ndarray
    resistance: float
    inductance: float
    eta_me: float
    rms_current: float
    peak_current: float
    peak_voltage: float


@dataclasses.dataclass(frozen=True, kw_only=True)
class MotorResult(PerJointResult):
    knee: MotorJoint | None = None
    ankle: MotorJoint | None = None
    options: MotorModelOptions


@dataclasses.dataclass(frozen=True, kw_only=True)
class MotorArrays:
    """Eqs. 12–16 on arrays over the stride (last axis: one stride ``(n,)`` or a bank's ``(legs, n)``).

    Attributes:
        current [A], voltage [V], back_emf [V], terminal_power [W], electrical_power [W]: as in
            :class:`MotorJoint`.
        resistance [Ω], inductance [H], eta_me [-]: the constants used.
    """

    current: np.ndarray
    voltage: np.ndarray
    back_emf: np.ndarray
    terminal_power: np.ndarray
    electrical_power: np.ndarray
    resistance: float
    inductance: float
    eta_me: float


def motor_arrays(
    motor: Motor, torque: np.ndarray, speed: np.ndarray, dt: float, options: MotorModelOptions
) -> MotorArrays:
    """Motor current, voltage and powers for periodic torque [N·m] and speed [rad/s] profiles sampled every
    ``dt`` [s] along their last axis (see :func:`motor_electrical`)."""
    k = motor.torque_constant_Nm_per_A
    r = (
        motor.resistance_ohm
        if options.winding_temperature_C is None
        else resistance_at(motor, options.winding_temperature_C)
    )
    if r <= 0.0:
        raise DesignError(
            f"MotorModelOptions.winding_temperature_C gives a non-positive resistance for {motor.key}"
        )
    ell = motor.inductance_H if options.inductance else 0.0
    i = np.asarray(torque, dtype=float) / k
    emf = k * np.asarray(speed, dtype=float)
    u = r * i + emf
    if ell > 0.0:
        u = u + ell * periodic_derivative(i, dt)
    ui = u * i
    eta_me = motor.max_efficiency if options.efficiency_factor else 1.0
    p_e = np.where(ui > 0.0, ui / eta_me, ui * eta_me)
    return MotorArrays(current=i, voltage=u, back_emf=emf, terminal_power=ui, electrical_power=p_e,
                       resistance=r, inductance=ell, eta_me=eta_me)


def motor_electrical(
    motor: Motor, torque: np.ndarray, speed: np.ndarray, dt: float, options: MotorModelOptions
) -> MotorJoint:
    """Motor current, voltage and powers for a periodic torque [N·m] and speed [rad/s] profile.

    Args:
        motor: datasheet constants.
        torque: motor shaft torque tau_mot (lossy) [N·m].
        speed: motor shaft speed [rad/s].
        dt: sample spacing of the periodic grid [s].
        options: model options.
    """
    a = motor_arrays(motor, torque, speed, dt, options)
    i, u = a.current, a.voltage
    return MotorJoint(
        current=i,
        voltage=u,
        back_emf=a.back_emf,
        terminal_power=a.terminal_power,
        electrical_power=a.electrical_power,
        copper_loss=a.resistance * i * i,
        efficiency_factor_loss=a.electrical_power - a.terminal_power,
        resistance=a.resistance,
        inductance=a.inductance,
        eta_me=a.eta_me,
        rms_current=rms(i),
        peak_current=peak_abs(i),
        peak_voltage=peak_abs(u),
    )


class MotorStage(StageBase):
    """Built-in stage ``motor``: current, voltage and electrical power of each motor (eqs. 12–17)."""

    name = "motor"
    requires = ("drivetrain",)
    provides = (
        "current",
        "voltage",
        "back_emf",
        "terminal_power",
        "electrical_power",
        "copper_loss",
        "efficiency_factor_loss",
    )
    options_type = MotorModelOptions

    def run(self, context: PipelineContext) -> MotorResult:
        options, dt = self.prepare(context)
        drive = context.result("drivetrain")
        joints = {
            j: motor_electrical(
                context.motor(j), drive.joint(j).motor_torque, context.trace.joint(j).motor_speed, dt, options
            )
            for j in context.joints
        }
        return MotorResult(**joints, options=options)
