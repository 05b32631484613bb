"""``--activities MIX``: a design judged on a day of activities (replay) and the per-activity verdicts of a
design optimised on the mix (optimize).

Each activity is its own stride (its gait, processed as ``[gait]`` says): its electrical energy per joint,
its battery energy per stride, its peaks and its verdict, with the strides that cannot be trusted flagged (a
lock that does not repeat, a torque the drivetrain does not deliver). The day's totals weight the activities'
strides by their shares (:func:`mjleg.electrical.autonomy.day_totals`). Transitions between activities are
not modelled, and every report says so.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
from typing import Any

from mjleg.errors import MjlegError

__all__ = ["replay_day", "activity_record", "format_day", "optimised_activities"]

#: Validity flags that make an activity's stride untrustworthy, and how a report names them.
HONEST_FLAGS = {"lock_not_periodic": "lock does not repeat", "torque_delivery": "torque not delivered"}


def _flags(validity: dict[str, Any]) -> list[str]:
    """The activity's :data:`HONEST_FLAGS`, as ``"knee: lock does not repeat"``."""
    return [f"{f['where']}: {HONEST_FLAGS[f['quantity']]}" for f in validity["flags"]
            if f["quantity"] in HONEST_FLAGS]


def activity_record(name: str, share: float, summary: dict[str, Any]) -> dict[str, Any]:
    """One activity of a day from its replay summary: share, gait, energies [J], peaks, verdicts, flags."""
    energy = summary["electrical"]["energy"]
    joints = summary["joints_simulated"]
    autonomy = summary["autonomy"]["with_transfer"]
    return {
        "name": name, "share": share, "gait": summary["gait"],
        "period_s": summary["period_s"],
        "electrical_energy_J": {j: energy[j]["electrical_energy"] for j in joints},
        "mechanical_energy_J": {j: energy[j]["mechanical_energy"] for j in joints},
        "peak_electrical_power_W": {j: energy[j]["peak_electrical_power"] for j in joints},
        "peak_gait_torque_Nm": {j: summary["joints"][j]["peak_gait_torque_Nm"] for j in joints},
        "battery_energy_per_stride_J": autonomy["energy_per_stride"],
        "verdict": {j: summary["feasibility"][j]["verdict"] for j in joints},
        "feasible": all(summary["feasibility"][j]["feasible"] for j in joints),
        "flags": _flags(summary["validity"]),
    }


def _day(records: list[dict[str, Any]], summary: dict[str, Any], strides: float) -> dict[str, Any]:
    """The day's totals (with transfer) of the activity ``records``; ``summary``: any activity's replay
    summary (battery, standby and usage are the run's)."""
    from mjleg.electrical.autonomy import day_totals

    a = summary["autonomy"]
    day = day_totals(strides_per_day=strides, shares=[r["share"] for r in records],
                     periods_s=[r["period_s"] for r in records],
                     energies_per_stride_J=[r["battery_energy_per_stride_J"] for r in records],
                     standby_power_W=a["standby_power"],
                     worn_hours=a["options"]["usage"]["worn_hours_per_day"],
                     usable_energy_J=a["usable_energy"])
    return {"supply_mode": "with_transfer", "strides_per_day": day.strides,
            "walking_hours": day.walking_hours,
            "idle_hours": day.idle_hours, "walking_energy_J": day.walking_energy,
            "idle_energy_J": day.idle_energy, "battery_energy_per_day_J": day.day_energy,
            "battery_energy_per_day_Wh": day.day_energy_Wh,
            "autonomy_days": None if not math.isfinite(day.days) else day.days,
            "usage_consistent": day.usage_consistent}


def format_day(records: list[dict[str, Any]], day: dict[str, Any], mix: Any) -> str:  # noqa: ANN401
    """The activity table and the day's totals, as text."""
    from mjleg.datasets.mix import TRANSITIONS_NOTE

    joints = list(records[0]["electrical_energy_J"])
    head = (f"{'activity':20s} {'share':>6s} {'T s':>6s} "
            + " ".join(f"{'E_' + j + ' J':>9s}" for j in joints)
            + f" {'E_batt J':>9s} " + " ".join(f"{'peak P_' + j + ' W':>13s}" for j in joints) + "  verdict")
    lines = [f"Activities of {mix.source} (shares: {mix.shares_source})", head]
    for r in records:
        verdict = "; ".join(f"{j} {v}" for j, v in r["verdict"].items())
        flags = f"  [{'; '.join(r['flags'])}]" if r["flags"] else ""
        lines.append(f"{r['name'][:20]:20s} {r['share']:6.3f} {r['period_s']:6.3f} "
                     + " ".join(f"{r['electrical_energy_J'][j]:9.2f}" for j in joints)
                     + f" {r['battery_energy_per_stride_J']:9.2f} "
                     + " ".join(f"{r['peak_electrical_power_W'][j]:13.1f}" for j in joints)
                     + f"  {verdict}{flags}")
    days = "inf" if day["autonomy_days"] is None else f"{day['autonomy_days']:.2f}"
    lines += ["", f"Day ({day['strides_per_day']:g} strides, {day['walking_hours']:.2f} h walking, supply "
                  f"with transfer): battery energy {day['battery_energy_per_day_J'] / 1e3:.2f} kJ "
                  f"({day['battery_energy_per_day_Wh']:.1f} Wh) per day (walking "
                  f"{day['walking_energy_J'] / 1e3:.2f} kJ, standby while idle "
                  f"{day['idle_energy_J'] / 1e3:.2f} kJ); autonomy {days} days per charge",
              f"  note: {TRANSITIONS_NOTE}"]
    if not all(r["feasible"] for r in records):
        bad = [r["name"] for r in records if not r["feasible"]]
        lines.append(f"  the design is INFEASIBLE on {', '.join(bad)}")
    flagged = [r["name"] for r in records if r["flags"]]
    if flagged:
        lines.append(f"  the energies of {', '.join(flagged)} are not those of steady walking (flags above)")
    if not day["usage_consistent"]:
        lines.append("  NOTE: the day's strides take longer than the hours worn")
    return "\n".join(lines)


def _strides_per_day(mix: Any, summary: dict[str, Any]) -> float:  # noqa: ANN401 - ActivityMix
    if mix.strides_per_day is not None:
        return float(mix.strides_per_day)
    return 0.5 * float(summary["autonomy"]["options"]["usage"]["steps_per_day"])


def replay_day(args: argparse.Namespace, config: Any, evaluate_gait: Callable[..., Any]) -> int:  # noqa: ANN401
    """``mjleg replay --activities MIX``: every activity replayed by ``evaluate_gait`` (replay's, which gives
    ``(summary, tables, trace, electrical)``), the table and the day's totals."""
    from mjleg.config import provenance
    from mjleg.datasets.mix import load_mix
    from mjleg.files import atomic_write_text

    if args.gait is not None:
        raise MjlegError("--activities names the gaits; leave out --gait")
    for flag in ("out", "csv", "rrd"):
        if getattr(args, flag) is not None:
            raise MjlegError(f"--{flag} records one stride; with --activities, --json records every activity")
    mix = load_mix(args.activities)
    records, summary = [], None
    for a in mix.activities:
        gait = config.with_values("gait", file=a.gait).load_gait()
        summary, _, _, _ = evaluate_gait(args, config, gait)
        records.append(activity_record(a.name, a.share, summary))
    if summary is None:  # load_mix refuses an empty mix
        raise MjlegError(f"{mix.source}: no activity")
    day = _day(records, summary, _strides_per_day(mix, summary))
    out = {"activities": records, "day": day, "mix": mix.to_dict(), "design": summary.get("design"),
           "limits": summary["limits"], **provenance(config)}
    if args.json is not None:
        atomic_write_text(args.json, json.dumps(out, indent=2))
    print(format_day(records, day, mix))
    if args.json is not None:
        print(f"summary written to {args.json}")
    return 0


def optimised_activities(problem: Any, x: Any, gaits: Any, evaluator: Any) -> list[dict[str, Any]]:  # noqa: ANN401
    """The optimised design ``x`` on each activity of ``gaits`` (a gait set; ``evaluator`` its
    :class:`~mjleg.optimise.gaits.MultiGaitEvaluator`): energy, peak power, verdict and the flags of a stride
    that cannot be trusted (a lock that does not repeat, a torque not delivered)."""
    from mjleg.electrical.validity import stride_flags
    from mjleg.optimise.objective import constraint_reports

    out = []
    evaluators = getattr(evaluator, "evaluators", [evaluator])  # one activity: a RolloutEvaluator
    for name, weight, ev in zip(gaits.names, gaits.weights, evaluators, strict=True):
        metrics, trace = ev.evaluate_one(x)
        violated = [c.name for c in constraint_reports(problem, metrics) if not c.satisfied]
        flags = [f"{f.where}: {HONEST_FLAGS[f.quantity]}" for f in stride_flags(trace)
                 if f.quantity in HONEST_FLAGS and f.where == problem.joint]
        out.append({"name": name, "share": weight, "electrical_energy_J": metrics["electrical_energy"],
                    "peak_electrical_power_W": metrics["peak_electrical_power"],
                    "feasible": not violated, "violated": violated, "flags": flags,
                    "verdict": "FEASIBLE" if not violated else "INFEASIBLE: " + ", ".join(violated)})
    return out
