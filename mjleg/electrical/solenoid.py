"""Lock-actuation stage ``lock_actuation``: energy of the bistable solenoids that switch the overcenter locks.

A bistable (latching) solenoid holds either position without power and changes it on one short coil pulse.
It moves the lock's pawl between *disengaged* (lock ``FREE``) and *engaged* (``ARMED``: the ratchet holds one
way; ``LOCKED``: the ratchet has caught at the joint's extremum). ``ARMED → LOCKED`` is the ratchet catching
by itself, with no pulse, so a toggle is a transition into or out of ``FREE``: two per lock per stride (engage
and release), the paper's "toggled twice per stride" (section VI). With
:attr:`LockActuationOptions.pulse_on_every_transition` every lock transition counts instead (a lock whose
locking step is also actuated).

Per joint: ``toggles`` (counted from the stride's lock events), ``energy = toggles × pulse energy`` [J/stride]
at the coil, and the share of the stride's electrical energy: ``E_lock / (E_elec,total + E_lock)`` with
``E_elec,total`` the motors' energy of the ``energy`` stage (eq. 19). The energy drawn from the battery
(through the converter) is the ``autonomy`` stage's business.
"""

from __future__ import annotations

import dataclasses
import math

from mjleg.electrical.parts import SolenoidPulse, builtin_solenoid
from mjleg.electrical.pipeline import PerJointResult, PipelineContext, ResultBase, StageBase
from mjleg.options import set_flag
from mjleg.sim.trace import LockEvent

__all__ = ["LockActuationOptions", "LockActuationJoint", "LockActuationResult", "LockActuationStage",
           "count_toggles"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class LockActuationOptions:
    """Options of the lock-actuation stage.

    Attributes:
        solenoid: drive pulse of one toggle (default: ``power.toml`` ``[solenoid]``, an ESTIMATE).
        pulse_on_every_transition: count every lock transition as a toggle (default: only transitions into
            or out of ``FREE``, see the module docstring).
    """

    solenoid: SolenoidPulse = dataclasses.field(default_factory=builtin_solenoid)
    pulse_on_every_transition: bool = False

    def __post_init__(self) -> None:
        set_flag(self, "pulse_on_every_transition")


def count_toggles(events: tuple[LockEvent, ...], joint: str, *, every_transition: bool = False) -> int:
    """Solenoid toggles of ``joint``'s lock in a stride's events (see the module docstring)."""
    return sum(
        1 for e in events
        if e.joint == joint and (every_transition or "free" in (e.source, e.target))
    )


@dataclasses.dataclass(frozen=True, kw_only=True)
class LockActuationJoint(ResultBase):
    """Lock actuation of one joint per stride.

    Attributes:
        toggles: solenoid pulses per stride [-].
        energy: toggles × pulse energy [J/stride], at the coil.
    """

    toggles: int
    energy: float


@dataclasses.dataclass(frozen=True, kw_only=True)
class LockActuationResult(PerJointResult):
    """The lock actuation of each joint the stride has (a joint the stride does not have is ``None``).

    Attributes:
        pulse_energy: V·I·t of one toggle [J].
        total_toggles: the joints' sum [-]; total_energy: [J/stride] at the coils.
        motor_energy: the motors' electrical energy per stride, all joints (eq. 19) [J].
        fraction_of_total: total_energy / (motor_energy + total_energy) [-] (NaN if that sum is not > 0).
        options: the options used (the solenoid's figures and source).
    """

    knee: LockActuationJoint | None = None
    ankle: LockActuationJoint | None = None
    pulse_energy: float
    total_toggles: int
    total_energy: float
    motor_energy: float
    fraction_of_total: float
    options: LockActuationOptions


class LockActuationStage(StageBase):
    """Stage ``lock_actuation``: solenoid toggles per stride and their energy."""

    name = "lock_actuation"
    requires = ("energy",)
    provides = ("toggles", "energy", "fraction_of_total")
    options_type = LockActuationOptions

    def run(self, context: PipelineContext) -> LockActuationResult:
        options, _ = self.prepare(context)
        pulse = options.solenoid.energy_J
        joints = {}
        for j in context.joints:
            n = count_toggles(context.trace.events, j, every_transition=options.pulse_on_every_transition)
            joints[j] = LockActuationJoint(toggles=n, energy=n * pulse)
        total = sum(r.energy for r in joints.values())
        motor = float(context.result("energy").total_electrical_energy)
        whole = motor + total
        return LockActuationResult(
            **joints,
            pulse_energy=pulse,
            total_toggles=sum(r.toggles for r in joints.values()),
            total_energy=total,
            motor_energy=motor,
            fraction_of_total=total / whole if whole > 0.0 else math.nan,
            options=options,
        )
