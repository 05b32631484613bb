"""The study's figures: the content of the paper's Fig. 8–11 (PNG, matplotlib on the Agg backend).

* Fig. 8 (ankle) and Fig. 9 (knee): torque and power over one stride, one row per configuration (LPS on top,
  the SEA reference at the bottom, as in the paper), torques in the left column and powers in the right; each
  column shares its y-scale so the configurations compare by eye.
* Fig. 10: the current flows of the supply electronics over one stride at the bus (battery i_d, the
  ultracapacitor's boost converter i_bc = i_bus − i_d, the motor bus i_bus; eq. 26), LPS on top and SEA at the
  bottom, one shared y-scale; unfiltered, so the peaks are the supply table's.
* Fig. 11: battery energy per stride and battery RMS current of each combination, with and without energy
  transfer.

* Fig. 12 and 13 are mjleg's additions (the paper has Fig. 1–11): autonomy per charge and the passive fallback
  (:mod:`mjleg.study.power`).

Every configuration has one colour in every figure, Fig. 8–13 (:data:`CONFIG_COLORS`); with/without transfer
is told apart by hatching or line style, never by colour. A figure showing an infeasible design says so in
red (:func:`infeasible_designs`). The motor-side curves of Fig. 8–9 are the 10 ms periodic running mean the
tables use (:func:`mjleg.optimise.objective.peak_filtered`), so the peaks in the figures equal those in the
tables (:func:`joint_figure_series` is what the figures and the tests read). Legends sit below the panels,
outside the data. PNGs are written at :data:`DPI` dots per inch.
"""

from __future__ import annotations

import dataclasses
import io
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mjleg.files import atomic_write_bytes
from mjleg.optimise.objective import PEAK_POWER_WINDOW_S
from mjleg.sim.signals import periodic_running_mean
from mjleg.study.figure_style import (
    CONFIG_COLORS,
    FLAG_COLOR,
    figure_motor,
    flag_text,
    infeasible_designs,
    paper_name,
    relax_text,
)
from mjleg.study.runner import FIGURE_MOTOR, StudyResult

__all__ = [
    "CONFIG_COLORS",
    "DPI",
    "FIGURES",
    "JointFigureSeries",
    "joint_figure_series",
    "write_figures",
    "infeasible_designs",
    "flag_text",
]

#: Resolution of every PNG [dots per inch].
DPI = 200
#: File names of Fig. 8–11 (in this order).
FIGURES = ("fig8_ankle.png", "fig9_knee.png", "fig10_battery_current.png", "fig11_total_energy.png")
#: Autonomy per charge and the passive fallback (:mod:`mjleg.study.power`).
POWER_FIGURES = ("fig12_autonomy.png", "fig13_fallback.png")
_COMBINATION_CONFIG = {"SEA": "sea", "FSS": "fss", "LPS": "lps"}
_COMBINATION_TEXT = {
    "SEA": "SEA\n(ankle SEA,\nknee SEA+FSS)",
    "FSS": "FSS\n(ankle FSS+SEA,\nknee SEA+FSS)",
    "LPS": "LPS\n(LPS+SEA at\nboth joints)",
}
#: Rows of Fig. 8 and Fig. 9, top to bottom: (config, paper's label).
ANKLE_ROWS = (("lps", "LPS+SEA"), ("fss", "FSS+SEA"), ("sea", "SEA"))
KNEE_ROWS = (("lps", "LPS+SEA"), ("sea", "SEA+FSS"))


@dataclasses.dataclass(frozen=True, kw_only=True)
class JointFigureSeries:
    """The curves of one configuration's row in Fig. 8/9, after the 10 ms periodic running mean.

    Attributes:
        percent: percent of stride [%].
        gait_torque, reflected_motor_torque (τ_mot·N_red), series_torque, parallel_torque,
            limit_torque: [N·m].
        electrical_power, mechanical_power (motor shaft), joint_power (τ_gait·ω): [W].
        peak_reflected_torque: max |reflected_motor_torque| [N·m] (the comparison table's peak torque).
        peak_electrical_power: max |electrical_power| [W] (the tables' peak P_e).
        window: samples of the running mean.
        window_s: its length [s].
    """

    percent: np.ndarray
    gait_torque: np.ndarray
    reflected_motor_torque: np.ndarray
    series_torque: np.ndarray
    parallel_torque: np.ndarray
    limit_torque: np.ndarray
    electrical_power: np.ndarray
    mechanical_power: np.ndarray
    joint_power: np.ndarray
    peak_reflected_torque: float
    peak_electrical_power: float
    window: int
    window_s: float


def _number(value: float | None) -> float:
    """A summary figure for plotting: ``None`` (not computed, e.g. a depleted capacitor) is NaN (no bar)."""
    return np.nan if value is None else float(value)


def _text(value: float | None, spec: str = ".2f") -> str:
    return "not computed" if value is None else format(value, spec)


def joint_figure_series(result: StudyResult, joint: str, config: str, motor: str) -> JointFigureSeries | None:
    """Curves of ``joint``/``config``/``motor`` as Fig. 8/9 draw them (``None`` when no trace was kept)."""
    from mjleg.electrical.energy import run_electrical

    r = result.case(joint, config, motor).result
    tr = r.trace
    if tr is None:
        return None
    jt = tr.joint(joint)
    dt = tr.period / tr.time.size
    width = max(1, int(round(PEAK_POWER_WINDOW_S / dt)))

    def smooth(values: np.ndarray) -> np.ndarray:
        return periodic_running_mean(np.asarray(values, dtype=float), width)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        el = run_electrical(tr, r.design, stages=("drivetrain", "motor"), motors=result.settings.catalogue)
    torque = smooth(jt.motor_torque * jt.reduction)
    p_e = smooth(el["motor"].joint(joint).electrical_power)
    return JointFigureSeries(
        percent=tr.percent_stride,
        gait_torque=smooth(jt.gait_torque),
        reflected_motor_torque=torque,
        series_torque=smooth(jt.series_torque),
        parallel_torque=smooth(jt.parallel_torque),
        limit_torque=smooth(jt.limit_torque),
        electrical_power=p_e,
        mechanical_power=smooth(el["drivetrain"].joint(joint).mechanical_power),
        joint_power=smooth(jt.gait_torque * jt.velocity),
        peak_reflected_torque=float(np.max(np.abs(torque))),
        peak_electrical_power=float(np.max(np.abs(p_e))),
        window=width,
        window_s=width * dt,
    )


# ------------------------------------------------------------------------------------------------ drawing
def _pyplot() -> Any:
    """``matplotlib.pyplot`` on the non-interactive Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> Path:
    """Write ``fig`` as a PNG at :data:`DPI`. Every study figure uses constrained layout, which keeps titles
    and the outside legends inside the figure, so it is drawn once (a tight bounding box drew it twice)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    _pyplot().close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def _legend_below(fig: Any, handles: Sequence[Any], *, ncol: int) -> None:
    fig.legend(handles=list(handles), loc="outside lower center", ncol=ncol, fontsize=8, frameon=False)


def _plot_joint(path: Path, result: StudyResult, joint: str, rows: Sequence[tuple[str, str]]) -> Path:
    plt = _pyplot()
    from matplotlib.lines import Line2D

    motor = figure_motor(result)
    fig, axes = plt.subplots(
        len(rows), 2, figsize=(11, 2.7 * len(rows) + 1.0), sharex=True, sharey="col", squeeze=False,
        layout="constrained",
    )
    window_ms = None
    has_parallel = has_limit = False
    for row, (config, label) in enumerate(rows):
        ax_t, ax_p = axes[row]
        s = joint_figure_series(result, joint, config, motor)
        if s is None:
            ax_t.set_title(f"{label}: no trace kept")
            continue
        window_ms = 1e3 * s.window_s
        color = CONFIG_COLORS[config]
        case = result.case(joint, config, motor).result
        feasible = case.feasible
        relax = dict(case.problem.relax)
        flag = (" (INFEASIBLE: least-violating design)" if not feasible
                else f" (feasible with {relax_text(relax)})" if relax else "")
        ax_t.plot(s.percent, s.gait_torque, color="k", lw=2.0)
        ax_t.plot(s.percent, s.reflected_motor_torque, color=color, lw=1.6)
        ax_t.plot(s.percent, s.series_torque, color=color, lw=1.2, ls="--")
        if np.any(s.parallel_torque):
            has_parallel = True
            ax_t.plot(s.percent, s.parallel_torque, color="0.45", lw=1.2, ls="-.")
        if np.any(s.limit_torque):
            has_limit = True
            ax_t.plot(s.percent, s.limit_torque, color="0.45", lw=1.2, ls=":")
        ax_t.set_title(f"{joint} {label}{flag}: peak |τ_mot·N_red| {s.peak_reflected_torque:.0f} N·m",
                       fontsize=9, color=color if feasible else "firebrick", loc="left")
        ax_t.set_ylabel("torque [N·m]")
        ax_p.plot(s.percent, s.joint_power, color="k", lw=1.0)
        ax_p.plot(s.percent, s.electrical_power, color=color, lw=1.6)
        ax_p.plot(s.percent, s.mechanical_power, color=color, lw=1.2, ls="--")
        ax_p.set_title(f"{label}: peak |P_e| {s.peak_electrical_power:.0f} W", fontsize=9, color=color,
                       loc="left")
        ax_p.set_ylabel("power [W]")
        for ax in (ax_t, ax_p):
            ax.grid(alpha=0.3)
            ax.axhline(0.0, color="0.6", lw=0.6)
    for ax in axes[-1]:
        ax.set_xlabel("stride [%] (0: heel contact)")
        ax.set_xlim(0.0, 100.0)
    handles = [
        Line2D([], [], color="k", lw=2.0, label="gait torque τ_gait"),
        Line2D([], [], color="0.3", lw=1.6, label="motor torque × N_red (config colour)"),
        Line2D([], [], color="0.3", lw=1.2, ls="--", label="series spring τ_ss"),
    ]
    if has_parallel:
        handles.append(Line2D([], [], color="0.45", lw=1.2, ls="-.", label="parallel spring τ_ps"))
    if has_limit:
        handles.append(Line2D([], [], color="0.45", lw=1.2, ls=":", label="knee stop (K_p2)"))
    handles += [
        Line2D([], [], color="k", lw=1.0, label="joint power τ_gait·ω"),
        Line2D([], [], color="0.3", lw=1.6, label="electrical power P_e (config colour)"),
        Line2D([], [], color="0.3", lw=1.2, ls="--", label="motor mechanical power P_m"),
    ]
    _legend_below(fig, handles, ncol=4)
    fig_no = 8 if joint == "ankle" else 9
    fig.suptitle(
        f"Fig. {fig_no}: {joint} torque and power over one stride ({paper_name(motor)}; "
        f"{window_ms or 10:.0f} ms running mean, as the tables)",
        fontsize=11,
    )
    return _save(fig, path)


def _plot_currents(path: Path, result: StudyResult) -> Path:
    plt = _pyplot()
    from matplotlib.lines import Line2D

    order = [n for n in ("LPS", "FSS", "SEA") if any(s.name == n for s in result.supply)]
    fig, axes = plt.subplots(len(order), 1, figsize=(9, 2.5 * len(order) + 1.0), sharex=True, sharey=True,
                             squeeze=False, layout="constrained")
    for ax, name in zip(axes[:, 0], order, strict=True):
        s = result.supply_case(name)
        color = CONFIG_COLORS[_COMBINATION_CONFIG[name]]
        pct = s.trace.percent_stride
        sup = s.summary["supply"]
        ax.plot(pct, s.battery_current["with_transfer"], color=color, lw=1.8)
        if "with_transfer" in s.bus_current:
            i_bus = s.bus_current["with_transfer"]
            ax.plot(pct, i_bus - s.battery_current["with_transfer"], color="0.35", lw=1.2, ls="--")
            ax.plot(pct, i_bus, color="k", lw=0.9)
        ax.plot(pct, s.battery_current["without_transfer"], color=color, lw=1.0, ls=":", alpha=0.8)
        ax.axhline(0.0, color="0.6", lw=0.6)
        flag = flag_text(result, name, sep=" (") + (")" if infeasible_designs(result, name) else "")
        ax.set_title(
            f"{name}{flag}: battery RMS {_text(sup['with_transfer']['battery_rms_current'])} A with "
            "transfer, "
            f"{_text(sup['without_transfer']['battery_rms_current'])} A without; peak "
            f"{_text(sup['with_transfer']['battery_peak_current'])} A",
            fontsize=9, color=FLAG_COLOR if flag else color, loc="left",
        )
        ax.set_ylabel("current [A]")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("stride [%] (0: heel contact)")
    axes[-1, 0].set_xlim(0.0, 100.0)
    handles = [
        Line2D([], [], color="0.3", lw=1.8, label="battery i_d, with transfer (config colour)"),
        Line2D([], [], color="0.35", lw=1.2, ls="--",
               label="ultracapacitor via boost converter i_bc = i_bus − i_d (+: feeds the bus)"),
        Line2D([], [], color="k", lw=0.9, label="motor bus i_bus (+: drawn by the drivers)"),
        Line2D([], [], color="0.3", lw=1.0, ls=":", label="battery, without transfer"),
    ]
    _legend_below(fig, handles, ncol=2)
    fig.suptitle(f"Fig. 10: current flows in the supply electronics over one stride "
                 f"({paper_name(FIGURE_MOTOR)} at both joints, steady state)", fontsize=11)
    return _save(fig, path)


def _plot_energy(path: Path, result: StudyResult) -> Path:
    plt = _pyplot()
    from matplotlib.patches import Patch

    names = [s.name for s in result.supply]
    colors = [CONFIG_COLORS[_COMBINATION_CONFIG.get(n, "sea")] for n in names]
    x = np.arange(len(names))
    fig, (ax_e, ax_i) = plt.subplots(1, 2, figsize=(10, 4.2), layout="constrained")
    for ax, key, unit, fmt in (
        (ax_e, "battery_energy", "battery energy per stride, motors only [J]", "{:.1f}"),
        (ax_i, "battery_rms_current", "battery RMS current [A]", "{:.2f}"),
    ):
        without = [_number(s.summary["supply"]["without_transfer"][key]) for s in result.supply]
        with_t = [_number(s.summary["supply"]["with_transfer"][key]) for s in result.supply]
        b0 = ax.bar(x - 0.2, without, 0.4, color=colors, alpha=0.45, hatch="//", edgecolor="0.25")
        b1 = ax.bar(x + 0.2, with_t, 0.4, color=colors, edgecolor="0.25")
        for bars, values in ((b0, without), (b1, with_t)):
            labels = [fmt.format(v) if np.isfinite(v) else "not computed" for v in values]
            ax.bar_label(bars, labels=labels, fontsize=8, padding=2)
        ax.set_xticks(x, [_COMBINATION_TEXT.get(n, n) + flag_text(result, n, sep="\n") for n in names],
                      fontsize=8)
        for tick, n in zip(ax.get_xticklabels(), names, strict=True):
            if infeasible_designs(result, n):
                tick.set_color(FLAG_COLOR)
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3, axis="y")
        ax.margins(y=0.15)
    minimum = sum(result.net_work.values())
    line = ax_e.axhline(minimum, color="k", ls="--", lw=1)
    ax_e.set_title("energy drawn from the battery", fontsize=9, loc="left")
    ax_i.set_title("battery RMS current", fontsize=9, loc="left")
    handles = [
        Patch(facecolor="0.6", alpha=0.45, hatch="//", edgecolor="0.25", label="without energy transfer"),
        Patch(facecolor="0.6", edgecolor="0.25", label="with energy transfer (ultracapacitor)"),
        line,
    ]
    line.set_label(f"net joint work of the gait {minimum:.1f} J (lossless minimum)")
    _legend_below(fig, handles, ncol=3)
    fig.suptitle("Fig. 11: the motors' energy from the battery and its current per configuration\n"
                 "(colours as in Fig. 8–13; red: a design of the combination is infeasible; \"relaxed\": "
                 "feasible only with a relaxed limit)", fontsize=11)
    return _save(fig, path)


def write_figures(result: StudyResult, out_dir: Path) -> dict[str, Path]:
    """Write Fig. 8–13 into ``out_dir``; returns ``{file name: path}``. A one-joint study draws its joint's
    figure only (Fig. 10–13 need the supply, which needs both joints)."""
    from mjleg.study import power as study_power

    written = {}
    if "ankle" in result.joints:
        written[FIGURES[0]] = _plot_joint(out_dir / FIGURES[0], result, "ankle", ANKLE_ROWS)
    if "knee" in result.joints:
        written[FIGURES[1]] = _plot_joint(out_dir / FIGURES[1], result, "knee", KNEE_ROWS)
    if result.supply:
        written[FIGURES[2]] = _plot_currents(out_dir / FIGURES[2], result)
        written[FIGURES[3]] = _plot_energy(out_dir / FIGURES[3], result)
        autonomy, fallback = POWER_FIGURES
        written[autonomy] = _save(study_power.plot_autonomy(result, _pyplot()), out_dir / autonomy)
        written[fallback] = _save(study_power.plot_fallback(result, _pyplot()), out_dir / fallback)
    return written
