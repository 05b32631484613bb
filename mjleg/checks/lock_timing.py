"""Contact timing of the overcenter lock: does the lock toggle at the right moments of the stride?

The check runs the physics rollout (:func:`mjleg.sim.rollout.simulate`) of a design on a gait and compares the
lock transitions with the foot–floor contact MuJoCo detects on the prescribed kinematics, with the joint
kinematics and with the events of the gait data. It measures the criteria of the paper's mechanism
(section III.A, Figs. 4–5), each pass/fail with its value and threshold (:class:`CheckLockSettings`):

* ``lock_after_heel_contact`` (ankle): the ankle locks after heel contact;
* ``lock_at_extremum`` (ankle, knee): the lock engages at the maximum plantarflexion following heel contact
  (ankle) or at the maximum extension at the end of swing (knee), within ``extremum_tolerance_steps``;
* ``lock_before_heel_contact`` (knee): the knee is locked before heel contact, for load bearing;
* ``unlock_unloaded`` (ankle, knee): the lock releases at least once a stride, and every release happens with
  a constraint load below ``unload_threshold``;
* ``no_swing_torque`` (every joint with a parallel spring, also FSS): |tau_ps| stays below
  ``swing_torque_threshold`` in swing;
* ``transitions_per_stride`` (ankle, knee): at most ``max_transitions`` toggles per stride (no chatter).

Lock criteria do not apply to SEA and FSS joints (``passed is None``, reported "n/a"). The contact events
themselves are compared with the data (``contact_tolerance_ms``) but do not gate the design: they are a
property of the gait and the foot geometry, not of the mechanism (``docs/check-lock.md`` gives the measured
offsets and their cause).

Sensitivity: the rollout is repeated with the heel-contact signal the lock sees shifted by a few ms
(:func:`shift_heel_contact`); criteria are always judged against the unshifted MuJoCo contact.

Times are seconds since the data's heel contact, angles radians, loads and torques N·m, energies J, unless a
name says otherwise (``_ms``, ``_percent``, ``_deg``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from mjleg.errors import DesignError, MjlegError
from mjleg.params import Config, LegDesign, check_range
from mjleg.sim.gait import Gait
from mjleg.sim.model import JOINTS, build_model
from mjleg.sim.rollout import ContactSchedule, RolloutSettings, contact_schedule, simulate
from mjleg.sim.trace import LockEvent, StrideTrace

__all__ = [
    "CheckLockSettings",
    "Criterion",
    "FootEvent",
    "LockTransition",
    "StrideEnergy",
    "ArmingWindow",
    "SensitivityRow",
    "LockCheckReport",
    "RerunEntry",
    "check_lock",
    "evaluate_criteria",
    "foot_events",
    "lock_transitions",
    "stride_energy",
    "shift_heel_contact",
    "format_report",
    "report_dict",
    "rerun_entries",
]

#: Foot events in stride order. Heel contact and toe-off exist in the gait data, the others only in MuJoCo.
FOOT_EVENTS: tuple[str, ...] = ("heel contact", "foot flat", "heel-off", "toe-off")

#: The foot event each lock transition belongs to (paper, Fig. 5), keyed by (joint, target state).
_TRANSITION_EVENT: dict[tuple[str, str], str] = {
    ("ankle", "armed"): "heel contact",
    ("ankle", "locked"): "heel contact",
    ("ankle", "free"): "toe-off",
    ("knee", "armed"): "heel contact",
    ("knee", "locked"): "heel contact",
    ("knee", "free"): "heel contact",
}

_EXTREMUM_NAME = {"ankle": "maximum plantarflexion", "knee": "maximum extension"}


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
            frame of Winter's 70 Hz data: 14 ms); informative, does not gate the design.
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
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise DesignError(f"{name} must be an integer ≥ {low}, got {value!r}")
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

    @property
    def passed(self) -> bool:
        """No applicable criterion failed."""
        return all(c.passed is not False for c in self.criteria)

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


# --------------------------------------------------------------------------------------------- time helpers


def _wrap(dt: float, period: float) -> float:
    """``dt`` wrapped into [−period/2, period/2) [s]."""
    return (dt + 0.5 * period) % period - 0.5 * period


def _rising(flags: np.ndarray) -> np.ndarray:
    """Sample indices where a periodic boolean signal turns on."""
    return np.flatnonzero(flags & ~np.roll(flags, 1))


def _falling(flags: np.ndarray) -> np.ndarray:
    """Sample indices of the first sample off after a periodic boolean signal was on."""
    return np.flatnonzero(~flags & np.roll(flags, 1))


def _nearest(times: np.ndarray, target: float, period: float) -> float | None:
    """The element of ``times`` closest to ``target`` on the stride circle [s]; ``None`` if empty."""
    if times.size == 0:
        return None
    return float(times[np.argmin([abs(_wrap(t - target, period)) for t in times])])


def _circular_window(time: np.ndarray, start: float, stop: float, period: float) -> np.ndarray:
    """Mask of the samples in [start, stop) on the stride circle."""
    return np.mod(time - start, period) < np.mod(stop - start, period)


# --------------------------------------------------------------------------------------------- foot events


def _simulated_events(contacts: ContactSchedule, gait: Gait) -> dict[str, float | None]:
    """Heel contact, foot flat, heel-off and toe-off times in the MuJoCo contact [s] (``None``: not detected).

    Heel contact is the heel's rising edge nearest the data's heel contact, toe-off the toe's falling edge
    nearest the data's toe-off (the last one if the data have none); foot flat is the first
    sample with heel and toe both in contact after heel contact, heel-off the heel's next falling edge.
    """
    t, period = contacts.time, gait.period
    hc = _nearest(t[_rising(contacts.heel)], gait.events.heel_contact, period)
    falls = t[_falling(contacts.toe)]
    if gait.events.toe_off is not None:
        to = _nearest(falls, gait.events.toe_off, period)
    else:
        to = float(falls[-1]) if falls.size else None
    flat = heel_off = None
    if hc is not None:
        order = np.roll(np.arange(t.size), -int(np.searchsorted(t, hc)))  # samples from heel contact on
        since_hc = np.mod(t[order] - hc, period)
        stance_end = period if to is None else float(np.mod(to - hc, period))
        both = np.flatnonzero((contacts.heel & contacts.toe)[order] & (since_hc < stance_end))
        lifted = np.flatnonzero(~contacts.heel[order])
        flat = float(t[order[both[0]]]) if both.size else None
        heel_off = float(t[order[lifted[0]]]) if lifted.size else None
    return {"heel contact": hc, "foot flat": flat, "heel-off": heel_off, "toe-off": to}


def foot_events(contacts: ContactSchedule, gait: Gait, settings: CheckLockSettings) -> tuple[FootEvent, ...]:
    """The MuJoCo contact events next to the data's (heel contact at 0, toe-off from ``gait.events``)."""
    sim = _simulated_events(contacts, gait)
    data = {"heel contact": gait.events.heel_contact, "toe-off": gait.events.toe_off}
    out = []
    for name in FOOT_EVENTS:
        s, d = sim[name], data.get(name)
        offset = None if s is None or d is None else _wrap(s - d, gait.period)
        within = None if offset is None else abs(offset) <= settings.contact_tolerance_ms * 1e-3
        out.append(FootEvent(name=name, simulated=s, data=d, offset=offset, within_tolerance=within))
    return tuple(out)


def _steps(shift_ms: float, dt: float) -> int:
    """A shift [ms] as a whole number of samples of timestep ``dt`` [s]."""
    return int(round(1e-3 * shift_ms / dt))


def shift_heel_contact(contacts: ContactSchedule, shift: float) -> ContactSchedule:
    """The schedule with the heel flags delayed by ``shift`` [s] (negative: advanced), whole timesteps.

    The toe flags are unchanged. The shift is rounded to the nearest sample of the stride grid.
    """
    steps = _steps(1e3 * shift, float(contacts.time[1] - contacts.time[0]))
    return ContactSchedule(
        time=contacts.time.copy(), heel=np.roll(contacts.heel, steps), toe=contacts.toe.copy()
    )


# --------------------------------------------------------------------------------------------- transitions


def _extremum(trace: StrideTrace, joint: str, heel_contact: float | None, window: float) -> int | None:
    """Sample of the joint's minimum angle after heel contact (ankle) or around it (knee)."""
    if heel_contact is None:
        return None
    w = window * trace.period
    start = heel_contact if joint == "ankle" else heel_contact - w
    mask = _circular_window(trace.time, start, heel_contact + w, trace.period)
    idx = np.flatnonzero(mask)
    return int(idx[np.argmin(trace.joint(joint).angle[idx])])


def _describe(e: LockEvent, event: str, offset: float | None, at_extremum: bool) -> str:
    verb = {"free": "unlocked"}.get(e.target, e.target)
    when = (
        "(event not detected)"
        if offset is None
        else (f"{abs(offset) * 1e3:.0f} ms {'after' if offset >= 0 else 'before'} {event}")
    )
    where = f"the {_EXTREMUM_NAME[e.joint]} " if at_extremum else ""
    return f"{e.joint} {verb} {when}, at {where}{math.degrees(e.angle):.1f}° (load {e.load:.2f} N·m)"


def lock_transitions(
    trace: StrideTrace, events: Sequence[FootEvent], settings: CheckLockSettings
) -> tuple[LockTransition, ...]:
    """The trace's lock events with the foot event each belongs to and a one-line description."""
    sim = {e.name: e.simulated for e in events}
    out = []
    for e in trace.events:
        name = _TRANSITION_EVENT.get((e.joint, e.target), "heel contact")
        ref = sim.get(name)
        offset = None if ref is None else _wrap(e.time - ref, trace.period)
        at_ext = False
        if e.target == "locked":
            k = _extremum(trace, e.joint, sim["heel contact"], settings.extremum_window)
            at_ext = k is not None and _lock_offset_steps(trace, e, k) <= settings.extremum_tolerance_steps
        out.append(
            LockTransition(
                joint=e.joint,
                source=e.source,
                target=e.target,
                cause=e.cause,
                time=e.time,
                angle=e.angle,
                load=e.load,
                event=name,
                offset=offset,
                description=_describe(e, name, offset, at_ext),
            )
        )
    return tuple(out)


def _lock_offset_steps(trace: StrideTrace, e: LockEvent, k: int) -> int:
    """|time of ``e`` − time of sample ``k``| in timesteps, on the stride circle (events are on the grid)."""
    return abs(round(_wrap(e.time - float(trace.time[k]), trace.period) / trace.timestep))


# --------------------------------------------------------------------------------------------- criteria


def _criterion(
    name: str, joint: str, value: float | None, threshold: float, relation: str, unit: str, detail: str
) -> Criterion:
    ops = {"<": float.__lt__, "≤": float.__le__, ">": float.__gt__, "≥": float.__ge__}
    passed = value is not None and bool(ops[relation](float(value), float(threshold)))
    return Criterion(
        name=name,
        joint=joint,
        passed=passed,
        value=value,
        threshold=threshold,
        relation=relation,
        unit=unit,
        detail=detail,
    )


def _not_applicable(name: str, joint: str, config: Config, unit: str) -> Criterion:
    return Criterion(
        name=name,
        joint=joint,
        passed=None,
        value=None,
        threshold=None,
        relation="",
        unit=unit,
        detail=f"no overcenter lock ({config.value})",
    )


def _locks(trace: StrideTrace, joint: str) -> list[LockEvent]:
    return [e for e in trace.events if e.joint == joint and e.target == "locked"]


def _lock_near(trace: StrideTrace, joint: str, k: int | None) -> LockEvent | None:
    """The lock event of ``joint`` closest to sample ``k`` (``None`` if none or ``k`` is ``None``)."""
    locks = _locks(trace, joint)
    if not locks or k is None:
        return None
    return min(locks, key=lambda e: _lock_offset_steps(trace, e, k))


def _extremum_criterion(trace: StrideTrace, joint: str, hc: float | None, s: CheckLockSettings) -> Criterion:
    name = _EXTREMUM_NAME[joint]
    k = _extremum(trace, joint, hc, s.extremum_window)
    e = _lock_near(trace, joint, k)
    tol = s.extremum_tolerance_steps * trace.timestep * 1e3
    if e is None or k is None:
        why = "no heel contact detected" if k is None else "the lock never engages"
        return _criterion("lock_at_extremum", joint, None, tol, "≤", "ms", why)
    steps = _lock_offset_steps(trace, e, k)
    after = _wrap(e.time - float(trace.time[k]), trace.period) >= 0.0
    angle = math.degrees(trace.joint(joint).angle[k])
    detail = (
        f"locks {steps} step(s) {'after' if after else 'before'} the {name} "
        f"({angle:.2f}° at {100 * trace.time[k] / trace.period:.1f} %), at {math.degrees(e.angle):.2f}°"
    )
    return _criterion("lock_at_extremum", joint, steps * trace.timestep * 1e3, tol, "≤", "ms", detail)


def _heel_contact_criterion(
    trace: StrideTrace, joint: str, hc: float | None, s: CheckLockSettings
) -> Criterion:
    """Ankle: locks after heel contact; knee: locked before heel contact."""
    k = _extremum(trace, joint, hc, s.extremum_window)
    e = _lock_near(trace, joint, k)
    ankle = joint == "ankle"
    name, threshold = (
        ("lock_after_heel_contact", s.ankle_lock_delay_ms)
        if ankle
        else ("lock_before_heel_contact", s.knee_lock_margin_ms)
    )
    relation = "≥" if ankle else ">"
    if hc is None or e is None:
        return _criterion(
            name,
            joint,
            None,
            threshold,
            relation,
            "ms",
            "no heel contact detected" if hc is None else "the lock never engages",
        )
    lag_ms = _wrap(e.time - hc, trace.period) * 1e3
    value = lag_ms if ankle else -lag_ms
    detail = f"locks {abs(lag_ms):.0f} ms {'after' if lag_ms >= 0 else 'before'} the MuJoCo heel contact"
    if not ankle and k is not None:
        data_lead = -_wrap(e.time - 0.0, trace.period) * 1e3
        detail += f" ({data_lead:.0f} ms before the data's)"
    return _criterion(name, joint, value, threshold, relation, "ms", detail)


def _unload_criterion(trace: StrideTrace, joint: str, s: CheckLockSettings) -> Criterion:
    releases = [e for e in trace.events if e.joint == joint and e.source == "locked" and e.target == "free"]
    if not releases:
        return _criterion(
            "unlock_unloaded",
            joint,
            None,
            s.unload_threshold,
            "<",
            "N·m",
            "the lock never releases in the stride",
        )
    worst = max(releases, key=lambda e: e.load)
    detail = (
        f"{len(releases)} release(s); largest load {worst.load:.2f} N·m at "
        f"{100 * worst.time / trace.period:.1f} % ({worst.cause})"
    )
    return _criterion("unlock_unloaded", joint, worst.load, s.unload_threshold, "<", "N·m", detail)


def swing_mask(trace: StrideTrace, events: Sequence[FootEvent]) -> np.ndarray:
    """Samples in swing: MuJoCo toe-off → MuJoCo heel contact, united with data toe-off → data heel contact.

    The union is the stricter choice: the spring must be slack whenever either source says the foot is off the
    ground. Only the data window is used where a MuJoCo event is missing, and vice versa.
    """
    ev = {e.name: e for e in events}
    mask = np.zeros(trace.time.size, bool)
    for kind in ("simulated", "data"):
        start, stop = getattr(ev["toe-off"], kind), getattr(ev["heel contact"], kind)
        if start is not None and stop is not None:
            mask |= _circular_window(trace.time, start, stop, trace.period)
    return mask


def _swing_criterion(trace: StrideTrace, joint: str, mask: np.ndarray, s: CheckLockSettings) -> Criterion:
    if not mask.any():
        return _criterion(
            "no_swing_torque",
            joint,
            None,
            s.swing_torque_threshold,
            "<",
            "N·m",
            "no swing window (toe-off or heel contact missing)",
        )
    tau = np.abs(trace.joint(joint).parallel_torque)
    k = int(np.flatnonzero(mask)[np.argmax(tau[mask])])
    detail = (
        f"peak |tau_ps| in swing {tau[k]:.2f} N·m at {100 * trace.time[k] / trace.period:.1f} % "
        f"(angle {math.degrees(trace.joint(joint).angle[k]):.1f}°)"
    )
    return _criterion("no_swing_torque", joint, float(tau[k]), s.swing_torque_threshold, "<", "N·m", detail)


def _chatter_criterion(trace: StrideTrace, joint: str, s: CheckLockSettings) -> Criterion:
    evs = [e for e in trace.events if e.joint == joint]
    seq = " → ".join(e.target for e in evs) or "none"
    return _criterion(
        "transitions_per_stride", joint, float(len(evs)), float(s.max_transitions), "≤", "", f"toggles: {seq}"
    )


def evaluate_criteria(
    trace: StrideTrace, design: LegDesign, events: Sequence[FootEvent], settings: CheckLockSettings
) -> tuple[Criterion, ...]:
    """Every criterion of both joints for one stride; lock criteria are n/a for SEA and FSS joints.

    Args:
        trace: the stride to judge.
        design: the design it was simulated with (for the configurations).
        events: foot events of the unshifted MuJoCo contact (:func:`foot_events`).
        settings: thresholds.
    """
    hc = next(e.simulated for e in events if e.name == "heel contact")
    mask = swing_mask(trace, events)
    out: list[Criterion] = []
    for joint in JOINTS:
        config = design.joint(joint).config
        timing = [
            _heel_contact_criterion(trace, joint, hc, settings),
            _extremum_criterion(trace, joint, hc, settings),
        ]
        lock = [
            *(timing if joint == "ankle" else timing[::-1]),
            _unload_criterion(trace, joint, settings),
            _chatter_criterion(trace, joint, settings),
        ]
        if config is not Config.LPS:
            lock = [_not_applicable(c.name, joint, config, c.unit) for c in lock]
        out += [*lock[:-1], _swing_criterion(trace, joint, mask, settings), lock[-1]]
    return tuple(out)


def arming_window(
    trace: StrideTrace, heel_contact: float | None, settings: CheckLockSettings
) -> ArmingWindow | None:
    """Ankle heel-contact timing margin: the stretch of monotonic plantarflexion that ends at the minimum."""
    k = _extremum(trace, "ankle", heel_contact, settings.extremum_window)
    if k is None or heel_contact is None:
        return None
    vel = trace.ankle.velocity
    n = vel.size
    j = k
    while vel[(j - 1) % n] < 0.0 and (k - j) < n - 1:
        j -= 1
    start = float(trace.time[j % n])
    return ArmingWindow(
        advance=_wrap(heel_contact - start, trace.period),
        delay=float(np.mod(trace.time[k] - heel_contact, trace.period)),
    )


# --------------------------------------------------------------------------------------------- energy


def _electrical_energy(trace: StrideTrace, design: LegDesign) -> tuple[float | None, str]:
    """E_tot of the electrical pipeline (stages drivetrain, motor, energy) [J], or ``None`` and a note."""
    try:
        from mjleg.electrical.energy import run_electrical
    except ImportError:
        try:
            from mjleg.electrical.motor import run_electrical  # type: ignore[attr-defined,no-redef]
        except ImportError:
            return None, "electrical pipeline not available (no run_electrical)"
    try:
        result = run_electrical(trace, design, stages=("energy",))
        return float(result["energy"].total_electrical_energy), ""
    except (MjlegError, KeyError, AttributeError, TypeError) as exc:
        return None, f"electrical pipeline failed: {exc}"


def stride_energy(trace: StrideTrace, design: LegDesign, *, electrical: bool = True) -> StrideEnergy:
    """Energy per stride: electrical (if the pipeline is available) and mechanical at the motor shafts."""
    powers = [trace.joint(j).motor_torque * trace.joint(j).motor_speed for j in JOINTS]
    dt = trace.timestep
    e_el, note = (
        _electrical_energy(trace, design) if electrical else (None, "electrical energy not requested")
    )
    return StrideEnergy(
        electrical=e_el,
        motor_mechanical=float(sum(np.sum(np.abs(p)) for p in powers) * dt),
        motor_positive_work=float(sum(np.sum(np.maximum(p, 0.0)) for p in powers) * dt),
        note=note,
    )


# --------------------------------------------------------------------------------------------- check


def _rollout(
    design: LegDesign,
    gait: Gait,
    contacts: ContactSchedule,
    timestep: float,
    settings: RolloutSettings | None,
) -> StrideTrace:
    return simulate(build_model(design, timestep=timestep), gait, settings=settings, contacts=contacts)[0]


def _transition_key(t: LockTransition) -> str:
    return f"{t.joint} {t.target}"


def _time_changes(
    base: Sequence[LockTransition], other: Sequence[LockTransition], period: float
) -> dict[str, float | None]:
    """Change of each transition's time vs ``base`` (first occurrence per joint and target) [s]."""
    first = {}
    for t in base:
        first.setdefault(_transition_key(t), t.time)
    shifted = {}
    for t in other:
        shifted.setdefault(_transition_key(t), t.time)
    keys = list(first) + [k for k in shifted if k not in first]
    return {
        k: (None if k not in first or k not in shifted else _wrap(shifted[k] - first[k], period))
        for k in keys
    }


def _criterion_key(c: Criterion) -> str:
    return f"{c.joint} {c.name}"


def check_lock(
    design: LegDesign,
    gait: Gait,
    *,
    settings: CheckLockSettings | None = None,
    rollout_settings: RolloutSettings | None = None,
    shifts_ms: Sequence[float] = (-10.0, 10.0),
    heel_shift_ms: float = 0.0,
    timestep: float = 1e-3,
    electrical: bool = True,
) -> LockCheckReport:
    """Check the lock timing of ``design`` on ``gait`` (one rollout, plus one per shift).

    Args:
        design: the design to check.
        gait: the reference stride.
        settings: thresholds; default :class:`CheckLockSettings`.
        rollout_settings: rollout and lock-logic settings; default :class:`~mjleg.sim.rollout.RolloutSettings`.
        shifts_ms: heel-contact signal shifts for the sensitivity rows [ms] (positive: delayed); ``()`` skips.
        heel_shift_ms: shift of the heel-contact signal the lock sees in the checked rollout itself [ms], e.g.
            to model a late contact detector; the criteria are judged against the unshifted MuJoCo contact.
        timestep: MuJoCo timestep [s].
        electrical: also compute the electrical energy per stride (the electrical pipeline).

    Returns:
        The report; ``report.passed`` is ``False`` if any applicable criterion failed.
    """
    settings = settings or CheckLockSettings()
    for v in (*shifts_ms, heel_shift_ms):
        check_range("heel-contact shift [ms]", v, low=-0.5e3 * gait.period, high=0.5e3 * gait.period)
    contacts = contact_schedule(gait, timestep=timestep)
    events = foot_events(contacts, gait, settings)
    hc = events[0].simulated

    def run(shift_ms: float) -> tuple[StrideTrace, tuple[LockTransition, ...], tuple[Criterion, ...]]:
        seen = shift_heel_contact(contacts, 1e-3 * shift_ms) if shift_ms else contacts
        trace = _rollout(design, gait, seen, timestep, rollout_settings)
        return (
            trace,
            lock_transitions(trace, events, settings),
            evaluate_criteria(trace, design, events, settings),
        )

    trace, transitions, criteria = run(heel_shift_ms)
    base_status = {_criterion_key(c): c.passed for c in criteria}
    rows = []
    for shift in shifts_ms:
        total = heel_shift_ms + float(shift)
        tr, trans, crit = run(total)
        rows.append(
            SensitivityRow(
                shift_ms=float(shift),
                applied_shift=(_steps(total, tr.timestep) - _steps(heel_shift_ms, tr.timestep)) * tr.timestep,
                transitions=trans,
                time_changes=_time_changes(transitions, trans, tr.period),
                criteria=crit,
                changed=tuple(
                    _criterion_key(c) for c in crit if base_status.get(_criterion_key(c)) != c.passed
                ),
                energy=stride_energy(tr, design, electrical=electrical),
            )
        )
    ankle_lps = design.ankle.config is Config.LPS
    return LockCheckReport(
        period=trace.period,
        timestep=trace.timestep,
        configs={j: design.joint(j).config.value for j in JOINTS},
        foot_events=events,
        transitions=transitions,
        criteria=criteria,
        energy=stride_energy(trace, design, electrical=electrical),
        arming_window=arming_window(trace, hc, settings) if ankle_lps else None,
        sensitivity=tuple(rows),
        heel_shift_ms=float(heel_shift_ms),
        settings=settings,
        trace=trace,
    )


# --------------------------------------------------------------------------------------------- output


def _pct(t: float | None, period: float) -> str:
    return "-" if t is None else f"{100 * t / period:5.1f} %"


def _ms(t: float | None, signed: bool = True) -> str:
    return "-" if t is None else (f"{t * 1e3:+.0f} ms" if signed else f"{t * 1e3:.0f} ms")


def _num(v: float | None, spec: str = ".2f") -> str:
    return "-" if v is None else format(v, spec)


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    fmt = lambda r: "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()  # noqa: E731
    return [fmt(header), "  ".join("-" * w for w in widths), *(fmt(r) for r in rows)]


def _foot_lines(report: LockCheckReport) -> list[str]:
    p, tol = report.period, report.settings.contact_tolerance_ms
    rows = []
    for e in report.foot_events:
        agree = "-" if e.within_tolerance is None else ("yes" if e.within_tolerance else f"no (> {tol:g} ms)")
        sim = "not detected" if e.simulated is None else f"{e.simulated:.3f} s {_pct(e.simulated, p)}"
        data = "-" if e.data is None else f"{e.data:.3f} s {_pct(e.data, p)}"
        off = "-" if e.offset is None else f"{_ms(e.offset)} {100 * e.offset / p:+.1f} %"
        rows.append([e.name, sim, data, off, agree])
    return [
        "Foot events (MuJoCo contact vs gait data)",
        *_table(["event", "MuJoCo", "data", "offset", f"within {tol:g} ms"], rows),
    ]


def _transition_lines(report: LockCheckReport) -> list[str]:
    p = report.period
    rows = [
        [
            t.joint,
            f"{t.source}->{t.target}",
            f"{t.time:.3f} s",
            _pct(t.time, p),
            f"{math.degrees(t.angle):6.1f}°",
            f"{t.load:.2f}",
            t.description,
        ]
        for t in sorted(report.transitions, key=lambda t: (t.joint, t.time))
    ]
    return [
        "Lock transitions",
        *_table(["joint", "transition", "time", "stride", "angle", "load N·m", "event"], rows or [["-"] * 7]),
    ]


def _criteria_lines(criteria: Sequence[Criterion]) -> list[str]:
    rows = [
        [
            c.joint,
            c.name,
            c.status,
            _num(c.value, ".2f"),
            "-" if c.threshold is None else f"{c.relation} {c.threshold:g} {c.unit}".rstrip(),
            c.detail,
        ]
        for c in criteria
    ]
    return ["Criteria", *_table(["joint", "criterion", "result", "value", "threshold", "detail"], rows)]


def _energy_text(e: StrideEnergy, base: StrideEnergy | None = None) -> str:
    def delta(a: float | None, b: float | None) -> str:
        return "" if base is None or a is None or b is None else f" ({a - b:+.3f})"

    b_el = None if base is None else base.electrical
    b_mech = None if base is None else base.motor_mechanical
    return (
        f"E_elec {_num(e.electrical, '.3f')}{delta(e.electrical, b_el)} J, "
        f"motor |p| {e.motor_mechanical:.3f}{delta(e.motor_mechanical, b_mech)} J"
    )


def _sensitivity_lines(report: LockCheckReport) -> list[str]:
    lines = ["Sensitivity to the heel-contact timing (criteria judged against the unshifted MuJoCo contact)"]
    w = report.arming_window
    if w is not None:
        lines.append(
            f"  ankle arming window: the heel-contact signal may come {w.advance * 1e3:.0f} ms earlier "
            f"or {w.delay * 1e3:.0f} ms later and the ankle still locks at the maximum plantarflexion"
        )
    lines.append(f"  unshifted: {_energy_text(report.energy)}")
    for r in report.sensitivity:
        changes = (
            ", ".join(f"{k} {_ms(v)}" for k, v in r.time_changes.items() if v is None or abs(v) > 0) or "none"
        )
        lines.append(
            f"  shift {r.shift_ms:+g} ms (applied {r.applied_shift * 1e3:+.0f} ms): lock time changes: "
            f"{changes}; criteria changed: {', '.join(r.changed) or 'none'}; "
            f"{_energy_text(r.energy, report.energy)}"
        )
    if report.energy.note:
        lines.append(f"  note: {report.energy.note}")
    return lines


def format_report(report: LockCheckReport) -> str:
    """Plain-text report: foot events, lock transitions, criteria, sensitivity and the verdict."""
    head = (
        f"check-lock: knee {report.configs['knee']}, ankle {report.configs['ankle']}; stride "
        f"{report.period:.3f} s, timestep {report.timestep * 1e3:g} ms"
    )
    if report.heel_shift_ms:
        head += f"; heel-contact signal shifted {report.heel_shift_ms:+g} ms"
    failed = ", ".join(_criterion_key(c) for c in report.failed)
    verdict = "PASS: every applicable criterion holds" if report.passed else f"FAIL: {failed}"
    parts = [
        [head],
        _foot_lines(report),
        _transition_lines(report),
        _criteria_lines(report.criteria),
        _sensitivity_lines(report),
        [verdict],
    ]
    return "\n\n".join("\n".join(p) for p in parts)


def _criterion_dict(c: Criterion) -> dict[str, Any]:
    return {**dataclasses.asdict(c), "status": c.status}


def _transition_dict(t: LockTransition, period: float) -> dict[str, Any]:
    return {
        "joint": t.joint,
        "from": t.source,
        "to": t.target,
        "cause": t.cause,
        "time_s": t.time,
        "percent_stride": 100 * t.time / period,
        "angle_deg": math.degrees(t.angle),
        "load_Nm": t.load,
        "event": t.event,
        "offset_ms": None if t.offset is None else 1e3 * t.offset,
        "description": t.description,
    }


def _energy_dict(e: StrideEnergy) -> dict[str, Any]:
    return {
        "electrical_J": e.electrical,
        "motor_mechanical_abs_J": e.motor_mechanical,
        "motor_positive_work_J": e.motor_positive_work,
        "note": e.note,
    }


def _scaled(v: float | None, factor: float) -> float | None:
    return None if v is None else factor * v


def report_dict(report: LockCheckReport) -> dict[str, Any]:
    """JSON-able form of the report (times in s and % of stride, offsets in ms, angles in degrees)."""
    p = report.period
    return {
        "passed": report.passed,
        "period_s": p,
        "timestep_s": report.timestep,
        "configs": dict(report.configs),
        "heel_shift_ms": report.heel_shift_ms,
        "settings": dataclasses.asdict(report.settings),
        "foot_events": [
            {
                "event": e.name,
                "simulated_s": e.simulated,
                "simulated_percent": _scaled(e.simulated, 100 / p),
                "data_s": e.data,
                "data_percent": _scaled(e.data, 100 / p),
                "offset_ms": _scaled(e.offset, 1e3),
                "offset_percent": _scaled(e.offset, 100 / p),
                "within_tolerance": e.within_tolerance,
            }
            for e in report.foot_events
        ],
        "transitions": [_transition_dict(t, p) for t in report.transitions],
        "criteria": [_criterion_dict(c) for c in report.criteria],
        "energy": _energy_dict(report.energy),
        "arming_window_ms": None
        if report.arming_window is None
        else {"advance": 1e3 * report.arming_window.advance, "delay": 1e3 * report.arming_window.delay},
        "sensitivity": [
            {
                "shift_ms": r.shift_ms,
                "applied_shift_ms": 1e3 * r.applied_shift,
                "time_changes_ms": {k: _scaled(v, 1e3) for k, v in r.time_changes.items()},
                "changed_criteria": list(r.changed),
                "criteria": [_criterion_dict(c) for c in r.criteria],
                "transitions": [_transition_dict(t, p) for t in r.transitions],
                "energy": _energy_dict(r.energy),
            }
            for r in report.sensitivity
        ],
    }


@dataclasses.dataclass(frozen=True, kw_only=True)
class RerunEntry:
    """One text event for a Rerun recording of the stride (the recorder logs it as a ``TextLog``).

    Attributes:
        time: time since the start of the stride [s].
        path: entity path, e.g. ``"events/lock/ankle"`` or ``"events/foot"``.
        text: the message.
        level: ``"INFO"`` or ``"WARN"`` (a failed criterion).
    """

    time: float
    path: str
    text: str
    level: str


def rerun_entries(report: LockCheckReport) -> tuple[RerunEntry, ...]:
    """The report as time-stamped text events: foot events, lock transitions, failed criteria (at t = 0)."""
    out = [
        RerunEntry(time=e.simulated, path="events/foot", text=f"{e.name} (MuJoCo contact)", level="INFO")
        for e in report.foot_events
        if e.simulated is not None
    ]
    out += [
        RerunEntry(time=t.time, path=f"events/lock/{t.joint}", text=t.description, level="INFO")
        for t in report.transitions
    ]
    out += [
        RerunEntry(time=0.0, path=f"events/check/{c.joint}", text=f"FAIL {c.name}: {c.detail}", level="WARN")
        for c in report.failed
    ]
    return tuple(sorted(out, key=lambda r: r.time))
