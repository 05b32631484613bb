"""The study's power-budget sections: autonomy per charge, lock actuation energy and passive fallback for
every supply combination (SEA, FSS, LPS), with and without energy transfer.

Tables are returned as ``(header, rows)`` and figures as matplotlib figures; :mod:`mjleg.study.report`
writes them (``autonomy.{md,csv}``, ``fallback.{md,csv}``, ``fig12_autonomy.png``, ``fig13_fallback.png``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mjleg.sim.fallback import stance_mask
from mjleg.study.figure_style import CONFIG_COLORS, FLAG_COLOR, flag_text, infeasible_designs
from mjleg.study.runner import StudyResult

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
    """Fig. 12 (mjleg's addition): bars of energy per stride, distance and days of use per charge for every
    combination, coloured by configuration as in Fig. 8–11; without transfer hatched."""
    from matplotlib.patches import Patch

    fig, axes = plt.subplots(1, 3, figsize=(13, 4.4), layout="constrained")
    cases = [s for s in result.supply if s.summary.get("autonomy")]
    names = [s.name for s in cases]
    colors = [CONFIG_COLORS[n.lower()] if n.lower() in CONFIG_COLORS else "0.5" for n in names]
    x = np.arange(len(names))
    for ax, key, label in ((axes[0], "energy_per_stride", "energy per stride at the pack [J]"),
                           (axes[1], "distance_km", "distance per charge [km]"),
                           (axes[2], "days", "days of use per charge")):
        for off, (mode, _) in zip((0.2, -0.2), _MODES, strict=True):  # without transfer left, as Fig. 11
            vals = [c.summary["autonomy"][mode][key] for c in cases]
            hatch = None if mode == "with_transfer" else "//"
            ax.bar(x + off, [np.nan if v is None else v for v in vals], 0.4, color=colors, hatch=hatch,
                   alpha=1.0 if hatch is None else 0.45, edgecolor="0.25")
        ax.set_xticks(x, [n + flag_text(result, n, sep="\n").replace(": ", ":\n") for n in names], fontsize=8)
        for tick, n in zip(ax.get_xticklabels(), names, strict=True):
            if infeasible_designs(result, n):
                tick.set_color(FLAG_COLOR)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, axis="y")
    fig.legend(handles=[Patch(facecolor="0.6", alpha=0.45, hatch="//", edgecolor="0.25",
                              label="without energy transfer"),
                        Patch(facecolor="0.6", edgecolor="0.25", label="with energy transfer")],
               loc="outside lower center", ncol=2, fontsize=9, frameon=False)
    title = ("Fig. 12 (mjleg's addition, not in the paper): autonomy per charge; energy per stride at the "
             "pack = the motors' battery energy (Fig. 11) + lock solenoid + standby")
    if cases:
        a = cases[0].summary["autonomy"]
        u = a["options"]["usage"]
        title += (f"\n{a['usable_energy_Wh']:.1f} Wh usable, standby {a['standby_power']:.2f} W, "
                  f"{u['steps_per_day']:g} steps/day, {u['worn_hours_per_day']:g} h worn (battery, standby, "
                  "solenoid: ESTIMATES, mjleg/data/power-sources.md)")
    fig.suptitle(title, fontsize=10)
    return fig


def plot_fallback(result: StudyResult, plt: Any) -> Any:
    """Fig. 13 (mjleg's addition): torque the passive device gives (open and shorted winding) against the
    gait's, per combination and joint, on a symmetric-log torque axis (the shorted winding's swing braking
    reaches far beyond the gait's torques; nothing is clipped)."""
    from matplotlib.lines import Line2D

    cases = [s for s in result.supply if s.fallback is not None]
    ncol = max(len(cases), 1)
    fig, axes = plt.subplots(2, ncol, figsize=(4.8 * ncol, 7.4), sharex=True, squeeze=False,
                             layout="constrained")
    for col, s in enumerate(cases):
        fb = s.fallback
        for row, j in enumerate(("knee", "ankle")):
            ax = axes[row, col]
            tr = fb.open.trace
            pct = tr.percent_stride
            config = s.design.joint(j).config.value
            color = CONFIG_COLORS.get(config, "0.4")
            opened, shorted = fb.open.joint(j), fb.shorted.joint(j)
            ax.plot(pct, opened.gait_torque, "k", lw=2)
            ax.plot(pct, opened.delivered_torque, color=color, lw=1.5)
            ax.plot(pct, shorted.delivered_torque, color=color, lw=1.2, ls="--")
            ax.fill_between(pct, 0, 1, where=stance_mask(tr), transform=ax.get_xaxis_transform(),
                            color="0.92", zorder=0)
            ax.set_yscale("symlog", linthresh=20.0)
            flag = flag_text(result, s.name, sep=" (") + (")" if flag_text(result, s.name) else "")
            ax.set_title(f"{s.name}{flag}: {j} {config}\nstance support open "
                         f"{100 * opened.stance_support:.0f} %, shorted {100 * shorted.stance_support:.0f} %",
                         fontsize=9, loc="left", color=FLAG_COLOR if flag else color)
            ax.set_ylabel("torque [N·m] (symlog, linear within ±20)")
            ax.grid(alpha=0.3)
        axes[1, col].set_xlabel("stride [%] (grey: stance)")
    fig.legend(handles=[Line2D([], [], color="k", lw=2, label="gait asks"),
                        Line2D([], [], color="0.3", lw=1.5, label="open winding (config colour)"),
                        Line2D([], [], color="0.3", lw=1.2, ls="--", label="shorted winding")],
               loc="outside lower center", ncol=3, fontsize=9, frameon=False)
    fig.suptitle("Fig. 13 (mjleg's addition, not in the paper): passive fallback, drivers off (battery "
                 "empty)", fontsize=10)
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
