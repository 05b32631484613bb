"""The lock-timing report as text (terminal), as a JSON-ready dict, and as Rerun notes."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

from mjleg.checks.lock_types import (
    Criterion,
    LockCheckReport,
    LockTransition,
    StrideEnergy,
    criterion_key,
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
    failed = [criterion_key(c) for c in report.failed]
    if not report.contact_agrees:
        off = ", ".join(
            f"{e.name} {'not detected' if e.offset is None else _ms(e.offset)}"
            for e in report.foot_events if e.data is not None and e.within_tolerance is not True
        )
        failed.insert(0, f"contact events disagree with the force plate ({off}; tolerance "
                         f"{report.settings.contact_tolerance_ms:g} ms)")
    verdict = "PASS: every applicable criterion holds" if report.passed else f"FAIL: {', '.join(failed)}"
    parts = [
        [head],
        _foot_lines(report),
        _transition_lines(report),
        _criteria_lines(report.criteria),
        _sensitivity_lines(report),
        [verdict],
    ]
    if report.feasibility:
        from mjleg.electrical.feasibility import format_verdicts

        parts.append([format_verdicts(report.feasibility)])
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
        "contact_agrees": report.contact_agrees,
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
        "limits": None if not report.feasibility else next(iter(report.feasibility.values())).limits,
        "feasibility": None
        if report.feasibility is None
        else {j: v.to_dict() for j, v in report.feasibility.items()},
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


@dataclasses.dataclass(frozen=True, kw_only=True)
class RerunMarker:
    """A time marker for a Rerun recording: an event of the gait data itself (not of the simulation).

    Attributes:
        time: time since the start of the stride [s].
        label: e.g. ``"toe-off (gait data)"``.
    """

    time: float
    label: str


def rerun_markers(report: LockCheckReport) -> tuple[RerunMarker, ...]:
    """The gait data's own foot events (the times the check compares the MuJoCo contact with)."""
    return tuple(
        RerunMarker(time=e.data, label=f"{e.name} (gait data)")
        for e in report.foot_events
        if e.data is not None
    )


def _fmt_value(v: float | None, unit: str) -> str:
    return "-" if v is None else f"{v:.4g} {unit}".strip()


def rerun_check_markdown(report: LockCheckReport) -> str:
    """Markdown of the verdict, the criteria table and the foot events (the recording's "Check result")."""
    failed = ", ".join(criterion_key(c) for c in report.failed)
    verdict = "**PASS**: every applicable criterion holds" if report.passed else f"**FAIL**: {failed}"
    lines = [
        f"# check-lock: {'PASS' if report.passed else 'FAIL'}",
        "",
        verdict,
        "",
        f"knee {report.configs['knee']}, ankle {report.configs['ankle']}; stride {report.period:.3f} s, "
        f"timestep {1e3 * report.timestep:g} ms. The gait data's own heel contact and toe-off are the "
        "markers on the joint-angle panel and the `gait_data_events` state timeline.",
        "",
        "## Criteria",
        "",
        "| joint | criterion | result | value | threshold | detail |",
        "|---|---|---|---|---|---|",
    ]
    for c in report.criteria:
        result = {True: "pass", False: "**FAIL**", None: "n/a"}[c.passed]
        threshold = "-" if c.threshold is None else f"{c.relation} {_fmt_value(c.threshold, c.unit)}"
        lines.append(f"| {c.joint} | {c.name} | {result} | {_fmt_value(c.value, c.unit)} | {threshold} | "
                     f"{c.detail} |")
    lines += ["", "## Foot events: MuJoCo contact vs gait data", "",
              "| event | MuJoCo [% stride] | gait data [% stride] | offset [ms] |", "|---|---|---|---|"]
    pct = lambda t: "-" if t is None else f"{100 * t / report.period:.1f}"  # noqa: E731
    for e in report.foot_events:
        offset = "-" if e.offset is None else f"{1e3 * e.offset:+.1f}"
        lines.append(f"| {e.name} | {pct(e.simulated)} | {pct(e.data)} | {offset} |")
    return "\n".join(lines)
