"""The paper's lock criteria (section III.A, Figs. 4–5) judged on a simulated stride, and its energy."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from mjleg.checks.foot_events import (
    circular_window,
    wrap_to_period,
)
from mjleg.checks.lock_types import (
    EXTREMUM_NAME,
    TRANSITION_EVENT,
    ArmingWindow,
    CheckLockSettings,
    Criterion,
    FootEvent,
    LockTransition,
    StrideEnergy,
)
from mjleg.errors import MjlegError
from mjleg.motors import Motor
from mjleg.params import Config, LegDesign
from mjleg.sim.model import JOINTS
from mjleg.sim.trace import LockEvent, StrideTrace

# --------------------------------------------------------------------------------------------- transitions


def _extremum(trace: StrideTrace, joint: str, heel_contact: float | None, window: float) -> int | None:
    """Sample of the joint's minimum angle after heel contact (ankle) or around it (knee)."""
    if heel_contact is None:
        return None
    w = window * trace.period
    start = heel_contact if joint == "ankle" else heel_contact - w
    mask = circular_window(trace.time, start, heel_contact + w, trace.period)
    idx = np.flatnonzero(mask)
    return int(idx[np.argmin(trace.joint(joint).angle[idx])])


def _describe(e: LockEvent, event: str, offset: float | None, at_extremum: bool) -> str:
    verb = {"free": "unlocked"}.get(e.target, e.target)
    when = (
        "(event not detected)"
        if offset is None
        else (f"{abs(offset) * 1e3:.0f} ms {'after' if offset >= 0 else 'before'} {event}")
    )
    where = f"the {EXTREMUM_NAME[e.joint]} " if at_extremum else ""
    return f"{e.joint} {verb} {when}, at {where}{math.degrees(e.angle):.1f}° (load {e.load:.2f} N·m)"


def lock_transitions(
    trace: StrideTrace, events: Sequence[FootEvent], settings: CheckLockSettings
) -> tuple[LockTransition, ...]:
    """The trace's lock events with the foot event each belongs to and a one-line description."""
    sim = {e.name: e.simulated for e in events}
    out = []
    for e in trace.events:
        name = TRANSITION_EVENT.get((e.joint, e.target), "heel contact")
        ref = sim.get(name)
        offset = None if ref is None else wrap_to_period(e.time - ref, trace.period)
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
    return abs(round(wrap_to_period(e.time - float(trace.time[k]), trace.period) / trace.timestep))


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
    name = EXTREMUM_NAME[joint]
    k = _extremum(trace, joint, hc, s.extremum_window)
    e = _lock_near(trace, joint, k)
    tol = s.extremum_tolerance_steps * trace.timestep * 1e3
    if e is None or k is None:
        why = "no heel contact detected" if k is None else "the lock never engages"
        return _criterion("lock_at_extremum", joint, None, tol, "≤", "ms", why)
    steps = _lock_offset_steps(trace, e, k)
    after = wrap_to_period(e.time - float(trace.time[k]), trace.period) >= 0.0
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
    lag_ms = wrap_to_period(e.time - hc, trace.period) * 1e3
    value = lag_ms if ankle else -lag_ms
    detail = f"locks {abs(lag_ms):.0f} ms {'after' if lag_ms >= 0 else 'before'} the MuJoCo heel contact"
    if not ankle and k is not None:
        data_lead = -wrap_to_period(e.time - 0.0, trace.period) * 1e3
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
            mask |= circular_window(trace.time, start, stop, trace.period)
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
        advance=wrap_to_period(heel_contact - start, trace.period),
        delay=float(np.mod(trace.time[k] - heel_contact, trace.period)),
    )


# --------------------------------------------------------------------------------------------- energy


def _electrical_energy(
    trace: StrideTrace, design: LegDesign, motors: Mapping[str, Motor] | None = None, options: Any = None
) -> tuple[float | None, str]:
    """E_tot of the electrical pipeline (stages drivetrain, motor, energy) [J], or ``None`` and a note."""
    try:
        from mjleg.electrical.energy import run_electrical
    except ImportError:
        try:
            from mjleg.electrical.motor import run_electrical  # type: ignore[attr-defined,no-redef]
        except ImportError:
            return None, "electrical pipeline not available (no run_electrical)"
    try:
        result = run_electrical(trace, design, stages=("energy",), motors=motors, options=options)
        return float(result["energy"].total_electrical_energy), ""
    except (MjlegError, KeyError, AttributeError, TypeError) as exc:
        return None, f"electrical pipeline failed: {exc}"


def stride_energy(
    trace: StrideTrace,
    design: LegDesign,
    *,
    electrical: bool = True,
    motors: Mapping[str, Motor] | None = None,
    options: Any = None,
) -> StrideEnergy:
    """Energy per stride: electrical (if the pipeline is available) and mechanical at the motor shafts.

    ``motors`` extends the built-in catalogue; ``options`` are the electrical stages' options.
    """
    powers = [trace.joint(j).motor_torque * trace.joint(j).motor_speed for j in JOINTS]
    dt = trace.timestep
    e_el, note = (
        _electrical_energy(trace, design, motors, options)
        if electrical
        else (None, "electrical energy not requested")
    )
    return StrideEnergy(
        electrical=e_el,
        motor_mechanical=float(sum(np.sum(np.abs(p)) for p in powers) * dt),
        motor_positive_work=float(sum(np.sum(np.maximum(p, 0.0)) for p in powers) * dt),
        note=note,
    )
