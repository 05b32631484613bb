"""Drivetrain stage: gearhead and ball-screw efficiency on the motor torque (paper eqs. 9–11).

The trace's ``motor_torque`` is MuJoCo's lossless actuator force, ``tau_mot = I·dd(theta_mot) + tau_ss/N``
(eq. 10 with eta_m = 1). The lossy motor torque replaces the load term by its efficiency-weighted value::

    tau_mot,loss = tau_mot - tau_ss/N + (tau_ss/N)·eta_m  [+ b·omega_mot]  [+ J_g·dd(theta_mot)]
    eta_m = 1/(eta_g·eta_s)  if p_ss = tau_ss·omega_mot/N > 0 (motor drives the spring/joint)
            eta_g·eta_s      otherwise (the joint back-drives the motor)                     # eq. 11

N = N_red = ball-screw/lever reduction (150:1) × gearhead ratio; eta_g is looked up at the
gearhead's own ratio N_red/150 by default (``gearhead_ratio_basis``). See ``docs/electrical.md``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import tomllib
from enum import StrEnum
from importlib import resources
from typing import Any

import numpy as np

from mjleg.electrical.pipeline import PerJointResult, PipelineContext, ResultBase, StageBase
from mjleg.motors import Motor
from mjleg.options import set_choice, set_flag, set_range
from mjleg.params import BALL_SCREW_REDUCTION
from mjleg.sim.signals import peak_abs

__all__ = [
    "GearheadBasis",
    "GearheadModel",
    "EfficiencyMode",
    "DrivetrainOptions",
    "DrivetrainJoint",
    "DrivetrainResult",
    "DrivetrainStage",
    "gearhead_efficiency",
    "gearhead_data",
    "transmission_factor",
    "Chain",
    "chain",
    "LossyTorque",
    "lossy_motor_torque",
    "viscous_coefficient",
]


class GearheadBasis(StrEnum):
    """Which ratio the gearhead efficiency is looked up at."""

    #: N_red, the paper's wording ("as a function of the optimized reduction ratio N_red"); an option
    TOTAL = "total"
    #: the gearhead's own ratio N_red / 150 (default: physically consistent, and it reproduces the paper's
    #: figures, see docs/electrical.md "Which gearhead ratio")
    GEARHEAD = "gearhead"


class GearheadModel(StrEnum):
    STAGE = "stage"  #: stage-loss fit of the maxon catalogue (estimate E3), floored at 50 %
    TABLE = "table"  #: piecewise-linear in ln(ratio) through the catalogue points
    #: DrivetrainOptions.gearhead_efficiency at every lookup ratio > 1 (ratio ≤ 1: no gearhead, eta_g = 1)
    CONSTANT = "constant"


class EfficiencyMode(StrEnum):
    DIRECTION = "direction"  #: eq. 11: divide when the motor delivers power, multiply when it absorbs it
    DIVISOR = "divisor"  #: always divide the load torque by eta_g·eta_s


@dataclasses.dataclass(frozen=True, kw_only=True)
class DrivetrainOptions:
    """Loss model of the transmission. Defaults follow the paper.

    Attributes:
        gearhead_ratio_basis: ratio the gearhead efficiency is looked up at: ``"gearhead"`` (N_red /
            screw_reduction, default: it reproduces the paper's figures) or ``"total"`` (N_red, the paper's
            wording).
        gearhead_model: ``"stage"`` (default), ``"table"`` or ``"constant"``.
        gearhead_efficiency: eta_g for ``gearhead_model="constant"`` [-], in (0, 1].
        screw_efficiency: eta_s of the ball screw [-], in (0, 1]; 0.86 (paper, after SKF).
        screw_reduction: ball-screw/lever reduction [-], > 0; 150 (paper).
        efficiency_mode: ``"direction"`` (eq. 11, default) or ``"divisor"``.
        viscous_friction: add the motor's viscous friction b·omega (if the motor data give b > 0).
        gearhead_inertia: add the reference gearhead's input inertia J_g·dd(theta_mot).
    """

    gearhead_ratio_basis: GearheadBasis | str = GearheadBasis.GEARHEAD
    gearhead_model: GearheadModel | str = GearheadModel.STAGE
    gearhead_efficiency: float = 0.70
    screw_efficiency: float = 0.86
    screw_reduction: float = BALL_SCREW_REDUCTION
    efficiency_mode: EfficiencyMode | str = EfficiencyMode.DIRECTION
    viscous_friction: bool = False
    gearhead_inertia: bool = False

    def __post_init__(self) -> None:
        set_choice(self, "gearhead_ratio_basis", GearheadBasis)
        set_choice(self, "gearhead_model", GearheadModel)
        set_choice(self, "efficiency_mode", EfficiencyMode)
        set_range(self, "gearhead_efficiency", low=0.0, high=1.0, low_inclusive=False)
        set_range(self, "screw_efficiency", low=0.0, high=1.0, low_inclusive=False)
        set_range(self, "screw_reduction", low=0.0, low_inclusive=False)
        set_flag(self, "viscous_friction")
        set_flag(self, "gearhead_inertia")


@functools.cache
def gearhead_data() -> dict[str, Any]:
    """The gearhead data file ``mjleg/data/gearheads.toml`` (stage model, catalogue table, reference head)."""
    text = resources.files("mjleg").joinpath("data/gearheads.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)


def gearhead_efficiency(
    ratio: float, *, model: GearheadModel | str = GearheadModel.STAGE, constant: float = 0.70
) -> float:
    """Gearhead efficiency eta_g [-] at ``ratio`` [-].

    Rule for every model, the constant one included: a lookup ratio ≤ 1 means *no gearhead stage*, so there is
    no gearhead loss and eta_g = 1 (the ball screw's eta_s still applies). With the ``"total"`` basis the
    lookup ratio is N_red > 1, so this only happens with the (default) ``"gearhead"`` basis and N_red ≤
    screw reduction. A constant efficiency of the whole drivetrain at every ratio is
    ``gearhead_model = "constant"``, ``gearhead_efficiency = 1`` and ``screw_efficiency`` = that constant.
    The drivetrain summary reports the outcome per joint as ``gearhead_loss_applied``.

    The stage model counts ``max(1, ln ratio / ln stage_ratio)`` stages, so any ratio above 1 costs at least
    one stage (``stage_efficiency``, 90 %); the table model is constant beyond its end points (≤ 81 %).
    """
    model = GearheadModel(model)
    if ratio <= 1.0:
        return 1.0
    if model is GearheadModel.CONSTANT:
        return float(constant)
    data = gearhead_data()
    if model is GearheadModel.STAGE:
        sm = data["stage_model"]
        # A gearhead has at least one stage: below one stage's ratio the loss of a whole stage applies, so
        # no ratio is credited with more than a real single stage reaches.
        stages = max(1.0, math.log(ratio) / math.log(sm["stage_ratio"]))
        return float(max(sm["stage_efficiency"] ** stages, sm["min_efficiency"]))
    points = sorted((p["ratio"], p["efficiency"]) for p in data["table"])
    ratios, effs = zip(*points, strict=True)
    return float(np.interp(math.log(ratio), np.log(ratios), effs))


def positive_fraction(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Fraction of an interval on which a quantity varying linearly from ``start`` to ``end`` is > 0 [-]."""
    start, end = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    crossing = (start > 0.0) != (end > 0.0)
    # where it crosses zero at s = start / (start - end) of the interval
    at = np.divide(start, start - end, out=np.zeros_like(start), where=crossing)
    return np.where(crossing, np.where(start > 0.0, at, 1.0 - at), (start > 0.0).astype(float))


def transmission_factor(
    series_power: np.ndarray, chain_efficiency: float, mode: EfficiencyMode | str = EfficiencyMode.DIRECTION
) -> np.ndarray:
    """eta_m per sample (eq. 11): ``1/eta`` where ``series_power > 0``, else ``eta``; ``1/eta`` everywhere for
    the ``"divisor"`` mode.

    ``series_power`` is one periodic stride sampled at equal steps, along the last axis (a stack ``(legs, n)``
    takes ``chain_efficiency`` per leg as ``(legs, 1)``). Each sample stands for its cell (half a
    step either side); where ``series_power`` changes sign inside a cell (linear between samples), eta_m is
    the cell's time average of the two branches, so the stride sums of the lossy torque's quantities (energy,
    copper loss, RMS torque) do not jump with where the switch falls between samples (a first-order error
    in the step otherwise: 0.53–0.66 % of a knee SEA design's energy between 1 and 0.5 ms, docs/model.md).
    Away from sign changes the factor is eq. 11's exactly.
    """
    if EfficiencyMode(mode) is EfficiencyMode.DIVISOR:
        return np.ones_like(series_power, dtype=float) / chain_efficiency
    p = np.asarray(series_power, dtype=float)
    before, after = 0.5 * (np.roll(p, 1, axis=-1) + p), 0.5 * (p + np.roll(p, -1, axis=-1))  # the cell's ends
    driving = 0.5 * (positive_fraction(before, p) + positive_fraction(p, after))
    return driving / chain_efficiency + (1.0 - driving) * chain_efficiency


@dataclasses.dataclass(frozen=True, kw_only=True)
class DrivetrainJoint(ResultBase):
    """Drivetrain quantities of one joint (arrays over the stride, motor shaft side).

    Attributes:
        gearhead_ratio: N_red / screw reduction [-].
        lookup_ratio: ratio the gearhead efficiency was looked up at [-].
        gearhead_efficiency: eta_g [-].
        chain_efficiency: eta_g·eta_s [-].
        series_power: p_ss = tau_ss·omega_mot/N [W].
        efficiency_factor: eta_m per sample [-].
        motor_torque: lossy motor torque tau_mot,loss [N·m].
        friction_torque: viscous friction torque b·omega_mot [N·m] (zero unless enabled).
        transmission_loss_power: power lost in gearhead, screw and viscous friction [W] (>= 0).
        mechanical_power: p_m = tau_mot,loss·omega_mot [W] (eq. 15).
        peak_input_speed: peak |omega_mot| at the gearhead input [rad/s].
        input_speed_limit: max. continuous input speed of the reference gearhead [rad/s] (data, not enforced).
        viscous_friction_applied, gearhead_inertia_applied: whether the optional terms were included.
        gearhead_loss_applied: whether eta_g < 1 entered (false when the lookup ratio is ≤ 1: no gearhead).
    """

    gearhead_ratio: float
    lookup_ratio: float
    gearhead_efficiency: float
    chain_efficiency: float
    series_power: np.ndarray
    efficiency_factor: np.ndarray
    motor_torque: np.ndarray
    friction_torque: np.ndarray
    transmission_loss_power: np.ndarray
    mechanical_power: np.ndarray
    peak_input_speed: float
    input_speed_limit: float
    viscous_friction_applied: bool
    gearhead_inertia_applied: bool
    gearhead_loss_applied: bool


@dataclasses.dataclass(frozen=True, kw_only=True)
class DrivetrainResult(PerJointResult):
    knee: DrivetrainJoint | None = None
    ankle: DrivetrainJoint | None = None
    options: DrivetrainOptions


@dataclasses.dataclass(frozen=True, kw_only=True)
class Chain:
    """How a reduction N_red splits between gearhead and ball screw, and what the chain loses.

    Attributes:
        gearhead_ratio: N_red / screw reduction [-].
        lookup_ratio: ratio the gearhead efficiency is looked up at [-].
        gearhead_efficiency: eta_g [-].
        chain_efficiency: eta_g·eta_s [-].
        gearhead_inertia: J_g of the reference gearhead when the option is on and there is a gearhead stage,
            else 0 [kg·m²].
    """

    gearhead_ratio: float
    lookup_ratio: float
    gearhead_efficiency: float
    chain_efficiency: float
    gearhead_inertia: float


def chain(reduction: float, options: DrivetrainOptions) -> Chain:
    """The :class:`Chain` of a joint with reduction N_red = ``reduction`` [-]."""
    n_red = float(reduction)
    gear_ratio = n_red / options.screw_reduction
    lookup = n_red if options.gearhead_ratio_basis is GearheadBasis.TOTAL else gear_ratio
    eta_g = gearhead_efficiency(lookup, model=options.gearhead_model, constant=options.gearhead_efficiency)
    ref = gearhead_data()["reference_gearhead"]
    j_g = float(ref["inertia_kg_m2"]) if options.gearhead_inertia and gear_ratio > 1.0 else 0.0
    return Chain(gearhead_ratio=gear_ratio, lookup_ratio=lookup, gearhead_efficiency=eta_g,
                 chain_efficiency=eta_g * options.screw_efficiency, gearhead_inertia=j_g)


@dataclasses.dataclass(frozen=True, kw_only=True)
class LossyTorque:
    """Eq. 10–11 on the motor shaft, arrays over the stride (last axis) [SI].

    Attributes:
        series_power: p_ss = tau_ss·omega_mot/N [W].
        efficiency_factor: eta_m per sample [-].
        friction_torque: b·omega_mot [N·m].
        motor_torque: tau_mot,loss [N·m].
    """

    series_power: np.ndarray
    efficiency_factor: np.ndarray
    friction_torque: np.ndarray
    motor_torque: np.ndarray


def lossy_motor_torque(
    *, motor_torque: np.ndarray, series_torque: np.ndarray, motor_speed: np.ndarray,
    motor_acceleration: np.ndarray, reduction: float | np.ndarray, chain_efficiency: float | np.ndarray,
    gearhead_inertia: float | np.ndarray, viscous_friction: float, mode: EfficiencyMode | str,
) -> LossyTorque:
    """The lossy motor torque of the module docstring from the trace's arrays (one stride ``(n,)``, or a
    bank's strides ``(legs, n)`` with the per-leg constants ``reduction``, ``chain_efficiency`` and
    ``gearhead_inertia`` as ``(legs, 1)``); ``viscous_friction`` b [N·m·s/rad]."""
    omega = np.asarray(motor_speed, dtype=float)
    load = np.asarray(series_torque, dtype=float) / reduction
    p_ss = load * omega
    eta_m = transmission_factor(p_ss, chain_efficiency, mode)
    friction = viscous_friction * omega
    accel = np.asarray(motor_acceleration, dtype=float)
    tau = np.asarray(motor_torque, dtype=float) - load + load * eta_m + friction + gearhead_inertia * accel
    return LossyTorque(series_power=p_ss, efficiency_factor=eta_m, friction_torque=friction, motor_torque=tau)


def viscous_coefficient(motor: Motor, options: DrivetrainOptions) -> float:
    """b [N·m·s/rad] the drivetrain applies: the motor's when the option is on, else 0."""
    return motor.viscous_friction_Nm_s_per_rad if options.viscous_friction else 0.0


def drivetrain_joint(context: PipelineContext, joint: str, options: DrivetrainOptions) -> DrivetrainJoint:
    """Compute the drivetrain quantities of ``joint`` from the trace."""
    jt = context.trace.joint(joint)
    ch = chain(jt.reduction, options)
    b = viscous_coefficient(context.motor(joint), options)
    omega = np.asarray(jt.motor_speed, dtype=float)
    lossy = lossy_motor_torque(
        motor_torque=jt.motor_torque, series_torque=jt.series_torque, motor_speed=omega,
        motor_acceleration=jt.motor_acceleration, reduction=float(jt.reduction),
        chain_efficiency=ch.chain_efficiency, gearhead_inertia=ch.gearhead_inertia, viscous_friction=b,
        mode=options.efficiency_mode)
    p_ss, eta_m, friction, tau = (lossy.series_power, lossy.efficiency_factor, lossy.friction_torque,
                                  lossy.motor_torque)
    return DrivetrainJoint(
        gearhead_ratio=ch.gearhead_ratio,
        lookup_ratio=ch.lookup_ratio,
        gearhead_efficiency=ch.gearhead_efficiency,
        chain_efficiency=ch.chain_efficiency,
        series_power=p_ss,
        efficiency_factor=eta_m,
        motor_torque=tau,
        friction_torque=friction,
        transmission_loss_power=p_ss * (eta_m - 1.0) + friction * omega,
        mechanical_power=tau * omega,
        peak_input_speed=peak_abs(omega),
        input_speed_limit=float(gearhead_data()["reference_gearhead"]["max_input_speed_rad_s"]),
        viscous_friction_applied=b > 0.0,
        gearhead_inertia_applied=ch.gearhead_inertia > 0.0,
        gearhead_loss_applied=ch.lookup_ratio > 1.0 and ch.gearhead_efficiency < 1.0,
    )


class DrivetrainStage(StageBase):
    """Built-in stage ``drivetrain``: lossy motor torque and mechanical power (eqs. 9–11, 15)."""

    name = "drivetrain"
    requires = ()
    provides = (
        "motor_torque",
        "mechanical_power",
        "series_power",
        "efficiency_factor",
        "friction_torque",
        "transmission_loss_power",
    )
    options_type = DrivetrainOptions

    def run(self, context: PipelineContext) -> DrivetrainResult:
        options, _ = self.prepare(context)
        joints = {j: drivetrain_joint(context, j, options) for j in context.joints}
        return DrivetrainResult(**joints, options=options)
