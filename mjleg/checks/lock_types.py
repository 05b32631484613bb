"""Settings and result records of the lock-timing check (criteria, foot events, transitions, energy)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

from mjleg.electrical.feasibility import Verdict
from mjleg.params import check_count, check_range
from mjleg.sim.trace import StrideTrace

#: Foot events in stride order. Heel contact and toe-off exist in the gait data, the others only in MuJoCo.
FOOT_EVENTS: tuple[str, ...] = ("heel contact", "foot flat", "heel-off", "toe-off")

#: The foot event each lock transition belongs to (paper, Fig. 5), keyed by (joint, target state).
TRANSITION_EVENT: dict[tuple[str, str], str] = {
    ("ankle", "armed"): "heel contact",
    ("ankle", "locked"): "heel contact",
    ("ankle", "free"): "toe-off",
    ("knee", "armed"): "heel contact",
    ("knee", "locked"): "heel contact",
    ("knee", "free"): "heel contact",
}

EXTREMUM_NAME = {"ankle": "maximum plantarflexion", "knee": "maximum extension"}


@dataclasses.dataclass(frozen=True, kw_only=True)
class CheckLockSettings:
    """Thresholds of the lock check.

    Attributes:
        extremum_tolerance_steps: the lock must engage within this many timesteps of the joint's sampled
            extremum (one step: the velocity sign change lies between two samples) [-], ≥ 0.
        extremum_window: half-width of the search window of the extremum, as a fraction of the stride [-]:
            ankle minimum in [heel contact, heel contact + window], knee minimum in
            [heel contact − window, heel contact + window]; in (0, 0.5).
        unload_threshold: a release counts as unloaded below this lock constraint load [N·m], > 0.
        swing_torque_threshold: largest |tau_ps| allowed in swing [N·m], > 0.
        max_transitions: most lock toggles per joint and stride (armed, locked, free = 3) [-], ≥ 1.
        ankle_lock_delay_ms: smallest delay of the ankle lock after heel contact [ms], ≥ 0.
        knee_lock_margin_ms: smallest lead of the knee lock before heel contact [ms], ≥ 0 (a lead of exactly 0
            fails: the knee must be locked when the heel lands).
        contact_tolerance_ms: MuJoCo contact events within this of the data's count as agreeing [ms] (one
            frame of Winter's 70 Hz data: 14 ms). Heel contact and toe-off gate the verdict: a report whose
            MuJoCo contact disagrees with the force plate beyond this (or misses an event) fails, because the
            lock is then judged against the wrong contact.
    """

    extremum_tolerance_steps: int = 1
    extremum_window: float = 0.15
    unload_threshold: float = 1.0
    swing_torque_threshold: float = 0.5
    max_transitions: int = 3
    ankle_lock_delay_ms: float = 0.0
    knee_lock_margin_ms: float = 0.0
    contact_tolerance_ms: float = 14.0

    def __post_init__(self) -> None:
        for name, low in (("extremum_tolerance_steps", 0), ("max_transitions", 1)):
            check_count(name, getattr(self, name), low=low)
        check_range(
            "extremum_window",
            self.extremum_window,
            low=0.0,
            high=0.5,
            low_inclusive=False,
            high_inclusive=False,
        )
        for name in ("unload_threshold", "swing_torque_threshold", "contact_tolerance_ms"):
            check_range(name, getattr(self, name), low=0.0, low_inclusive=False, high=1e4)
        for name in ("ankle_lock_delay_ms", "knee_lock_margin_ms"):
            check_range(name, getattr(self, name), low=0.0, high=1e3)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Criterion:
    """One pass/fail criterion of the mechanism.

    Attributes:
        name: criterion id (see the module docstring).
        joint: ``"knee"`` or ``"ankle"``.
        passed: ``True``/``False``, or ``None`` when it does not apply to the joint's configuration.
        value: measured value (``None`` when it could not be measured or does not apply).
        threshold: the limit ``value`` is compared with.
        relation: how ``value`` must compare with ``threshold`` (``"<"``, ``"≤"``, ``">"``, ``"≥"``).
        unit: unit of value and threshold.
        detail: one sentence for the designer.
    """

    name: str
    joint: str
    passed: bool | None
    value: float | None
    threshold: float | None
    relation: str
    unit: str
    detail: str

    @property
    def status(self) -> str:
        return "n/a" if self.passed is None else ("pass" if self.passed else "FAIL")


@dataclasses.dataclass(frozen=True, kw_only=True)
class FootEvent:
    """A foot event from the MuJoCo contact next to the same event of the gait data.

    Attributes:
        name: one of :data:`FOOT_EVENTS`.
        simulated: time of the event in the MuJoCo contact [s], ``None`` if not detected.
        data: time of the event in the gait data [s], ``None`` if the data do not have it.
        offset: simulated − data, wrapped into [−T/2, T/2) [s]; ``None`` unless both exist.
        within_tolerance: ``|offset| ≤ contact_tolerance_ms``; ``None`` unless both exist.
    """

    name: str
    simulated: float | None
    data: float | None
    offset: float | None
    within_tolerance: bool | None


@dataclasses.dataclass(frozen=True, kw_only=True)
class LockTransition:
    """A lock transition with the gait event it belongs to.

    Attributes:
        joint, source, target, cause: as :class:`mjleg.sim.trace.LockEvent`.
        time: time of the transition [s] (the sample whose observation triggered it).
        angle: joint angle at that instant [rad].
        load: lock constraint load at that instant [N·m].
        event: the foot event it belongs to (``"heel contact"``, ``"toe-off"``).
        offset: time since that event, wrapped into [−T/2, T/2) [s] (negative: before); ``None`` if the event
            was not detected.
        description: e.g. ``"ankle locked 75 ms after heel contact, at the maximum plantarflexion −7.4°"``.
    """

    joint: str
    source: str
    target: str
    cause: str
    time: float
    angle: float
    load: float
    event: str
    offset: float | None
    description: str


@dataclasses.dataclass(frozen=True, kw_only=True)
class StrideEnergy:
    """Energy per stride, both joints.

    Attributes:
        electrical: electrical energy E_tot of the electrical pipeline (eq. 19) [J]; ``None`` if unavailable.
        motor_mechanical: ∫|tau_mot·omega_mot| dt on the motor shafts [J].
        motor_positive_work: ∫max(tau_mot·omega_mot, 0) dt, per motor, summed [J].
        note: why ``electrical`` is missing, or ``""``.
    """

    electrical: float | None
    motor_mechanical: float
    motor_positive_work: float
    note: str = ""


@dataclasses.dataclass(frozen=True, kw_only=True)
class ArmingWindow:
    """When the ankle's heel-contact signal may arrive so that the lock still engages at the minimum.

    Arming while the ankle plantarflexes towards its minimum is harmless (the ratchet follows it); arming
    after the minimum locks late; arming while the ankle still dorsiflexes (late swing) locks at once, too
    early.

    Attributes:
        advance: how much earlier than the MuJoCo heel contact the signal may come [s] (negative: the ankle
            still dorsiflexes at the MuJoCo heel contact, so even an exact signal locks too early).
        delay: how much later it may come [s].
    """

    advance: float
    delay: float


@dataclasses.dataclass(frozen=True, kw_only=True)
class SensitivityRow:
    """The check repeated with the heel-contact signal shifted.

    Attributes:
        shift_ms: requested shift of the heel-contact signal the lock sees [ms] (positive: delayed).
        applied_shift: shift actually applied, a whole number of timesteps [s].
        transitions: lock transitions of the shifted rollout.
        time_changes: ``{"<joint> <target>": change of the transition time vs the unshifted run [s]}``
            (``None`` where the transition is missing in one of the runs).
        criteria: criteria of the shifted rollout (judged against the unshifted MuJoCo contact).
        changed: names ``"<joint> <criterion>"`` whose pass/fail differs from the unshifted run.
        energy: energy per stride of the shifted rollout.
    """

    shift_ms: float
    applied_shift: float
    transitions: tuple[LockTransition, ...]
    time_changes: dict[str, float | None]
    criteria: tuple[Criterion, ...]
    changed: tuple[str, ...]
    energy: StrideEnergy


@dataclasses.dataclass(frozen=True, kw_only=True)
class LockCheckReport:
    """Result of :func:`check_lock`.

    Attributes:
        period: stride period [s]; timestep: rollout timestep [s].
        configs: ``{"knee": "lps", "ankle": "lps"}``.
        foot_events: MuJoCo contact events next to the data's.
        transitions: lock transitions of the periodic stride.
        criteria: the criteria, per joint.
        energy: energy per stride of the unshifted rollout.
        arming_window: ankle heel-contact timing margin (``None`` unless the ankle is an LPS).
        sensitivity: one row per heel-contact shift.
        heel_shift_ms: shift of the heel-contact signal in the checked (base) rollout [ms], normally 0.
        settings: thresholds used.
        trace: the checked stride.
        feasibility: the design's verdict per joint under the limit set checked (``None``: electrical
            figures not requested); a feasibility verdict does not change :attr:`passed` (lock timing).
    """

    period: float
    timestep: float
    configs: dict[str, str]
    foot_events: tuple[FootEvent, ...]
    transitions: tuple[LockTransition, ...]
    criteria: tuple[Criterion, ...]
    energy: StrideEnergy
    arming_window: ArmingWindow | None
    sensitivity: tuple[SensitivityRow, ...]
    heel_shift_ms: float
    settings: CheckLockSettings
    trace: StrideTrace = dataclasses.field(repr=False, compare=False)
    feasibility: Mapping[str, Verdict] | None = None

    @property
    def contact_agrees(self) -> bool:
        """The MuJoCo heel contact and toe-off both exist and lie within the tolerance of the data's."""
        return all(e.within_tolerance is True for e in self.foot_events if e.data is not None)

    @property
    def passed(self) -> bool:
        """No applicable criterion failed and the contact events agree with the data."""
        return self.contact_agrees and all(c.passed is not False for c in self.criteria)

    @property
    def failed(self) -> tuple[Criterion, ...]:
        return tuple(c for c in self.criteria if c.passed is False)

    def criterion(self, joint: str, name: str) -> Criterion:
        """The criterion ``name`` of ``joint``; ``KeyError`` if there is none."""
        for c in self.criteria:
            if c.joint == joint and c.name == name:
                return c
        raise KeyError(f"no criterion {name!r} for {joint!r}")

    def event(self, name: str) -> FootEvent:
        """The foot event ``name`` (one of :data:`FOOT_EVENTS`)."""
        for e in self.foot_events:
            if e.name == name:
                return e
        raise KeyError(f"no foot event {name!r}; expected one of {FOOT_EVENTS}")


def criterion_key(c: Criterion) -> str:
    """``"<joint> <criterion name>"``: a criterion's key across rollouts (sensitivity rows)."""
    return f"{c.joint} {c.name}"
