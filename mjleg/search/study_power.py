"""The study's power-budget sections: autonomy per charge, lock actuation energy and passive fallback for
every supply combination (SEA, FSS, LPS), with and without energy transfer.

Tables are returned as ``(header, rows)`` and figures as matplotlib figures; :mod:`mjleg.search.study_report`
writes them (``autonomy.{md,csv}``, ``fallback.{md,csv}``, ``fig12_autonomy.png``, ``fig13_fallback.png``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mjleg.search.study import StudyResult
from mjleg.sim.fallback import stance_mask

__all__ = ["autonomy_rows", "fallback_rows", "plot_autonomy", "plot_fallback", "power_notes"]

_MODES = (("with_transfer", "with transfer"), ("without_transfer", "without transfer"))


def _f(v: Any, spec: str) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return format(v, spec)


def autonomy_rows(result: StudyResult) -> tuple[list[str], list[list[str]]]:
    """Per combination and supply mode: energy per stride at the battery, lock share, strides, distance,
    walking hours and days of use per charge."""
    header = ["combination", "mode", "E/stride J", "motors J", "lock J", "standby J", "lock toggles",
              "lock % of stride", "strides", "km", "walking h", "days"]
    rows = []
    for s in result.supply:
        a, lock = s.summary.get("autonomy"), s.summary.get("lock_actuation")
        if a is None or lock is None:
            continue
        for key, label in _MODES:
            m = a[key]
            rows.append([s.name, label, _f(m["energy_per_stride"], ".2f"), _f(m["motor_energy"], ".2f"),
                         _f(m["lock_energy"], ".3f"), _f(m["standby_energy"], ".2f"),
                         str(lock["total_toggles"]),
                         _f(None if m["lock_fraction"] is None else 100 * m["lock_fraction"], ".2f"),
                         _f(m["strides"], ".0f"), _f(m["distance_km"], ".2f"), _f(m["walking_hours"], ".2f"),
                         _f(m["days"], ".2f")])
    return header, rows


def fallback_rows(result: StudyResult) -> tuple[list[str], list[list[str]]]:
    """Per combination, winding state and joint: stance support, RMS/peak deficit, knee holding."""
    header = ["combination", "winding", "joint", "config", "stance support %", "stance RMS deficit N·m",
              "RMS deficit N·m", "peak deficit N·m", "early stance %", "knee holds"]
    rows = []
    for s in result.supply:
        if s.fallback is None:
            continue
        for mode in (s.fallback.open, s.fallback.shorted):
            for j in ("knee", "ankle"):
                fj = mode.joint(j)
                rows.append([s.name, mode.winding.value, j, s.design.joint(j).config.value,
                             _f(100 * fj.stance_support, ".0f"), _f(fj.stance_rms_deficit, ".1f"),
                             _f(fj.rms_deficit, ".1f"), _f(fj.peak_deficit, ".1f"),
                             _f(100 * fj.early_stance_support, ".0f") if j == "knee" else "-",
                             ("yes" if fj.holds else "NO") if j == "knee" else "-"])
    return header, rows


def plot_autonomy(result: StudyResult, plt: Any) -> Any:
    """Bars of distance and days of use per charge for every combination, with and without transfer."""
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    names = [s.name for s in result.supply if s.summary.get("autonomy")]
    x = np.arange(len(names))
    cases = [s for s in result.supply if s.summary.get("autonomy")]
    for ax, key, label in ((axes[0], "energy_per_stride", "battery energy per stride [J]"),
                           (axes[1], "distance_km", "distance per charge [km]"),
                           (axes[2], "days", "days of use per charge")):
        for off, (mode, mlabel) in zip((-0.2, 0.2), _MODES, strict=True):
            vals = [c.summary["autonomy"][mode][key] for c in cases]
            ax.bar(x + off, [np.nan if v is None else v for v in vals], 0.4, label=mlabel)
        ax.set_xticks(x, names)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, axis="y")
    axes[0].legend(fontsize=8)
    if cases:
        a = cases[0].summary["autonomy"]
        u = a["options"]["usage"]
        fig.suptitle(f"autonomy per charge: {a['usable_energy_Wh']:.1f} Wh usable, standby "
                     f"{a['standby_power']:.2f} W, {u['steps_per_day']:g} steps/day, "
                     f"{u['worn_hours_per_day']:g} h "
                     "worn (battery, standby, solenoid: ESTIMATES, mjleg/data/power-sources.md)", fontsize=9)
    fig.tight_layout()
    return fig


def plot_fallback(result: StudyResult, plt: Any) -> Any:
    """Torque the passive device gives (open and shorted winding) against the gait's, per combination and
    joint."""
    cases = [s for s in result.supply if s.fallback is not None]
    fig, axes = plt.subplots(2, max(len(cases), 1), figsize=(4.8 * max(len(cases), 1), 7), sharex=True,
                             squeeze=False)
    for col, s in enumerate(cases):
        fb = s.fallback
        for row, j in enumerate(("knee", "ankle")):
            ax = axes[row, col]
            tr = fb.open.trace
            pct = tr.percent_stride
            ax.plot(pct, fb.open.joint(j).gait_torque, "k", lw=2, label="gait asks")
            opened = fb.open.joint(j)
            ax.plot(pct, opened.delivered_torque, label=f"open ({100 * opened.stance_support:.0f} %)")
            shorted = fb.shorted.joint(j)
            ax.plot(pct, np.clip(shorted.delivered_torque, -300, 300), "--",
                    label=f"shorted ({100 * shorted.stance_support:.0f} %, clipped ±300)")
            stance = stance_mask(tr)
            ax.fill_between(pct, 0, 1, where=stance, transform=ax.get_xaxis_transform(), color="0.9",
                            zorder=0)
            ax.set_title(f"{s.name}: {j} {s.design.joint(j).config.value}, drivers off", fontsize=9)
            ax.set_ylabel("torque [N·m]")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
        axes[1, col].set_xlabel("stride [%] (grey: stance)")
    fig.tight_layout()
    return fig


def power_notes() -> str:
    """Markdown notes for the report's power sections."""
    return (
        "Energy per stride at the battery = the supply's battery energy + the lock solenoid pulses and the "
        "electronics standby power through their converter. The battery capacity, standby power, solenoid "
        "pulse and usage profile are ESTIMATES (mjleg/data/power-sources.md); the ratios between "
        "combinations depend on them much less than the absolute distances and days.\n\n"
        "Passive fallback: drivers off, the joints on the gait's kinematics (an open-loop estimate), springs "
        "and lock acting. Stance support = share of the stance torque impulse the device still gives in the "
        "demanded direction. A shorted winding is a damper (K²/R)·N² on the rotor: with these reductions it "
        "brakes the swing far beyond what the gait asks (large deficits outside stance).\n"
    )
