"""``mjleg plot``: a PNG of one replayed stride (no Rerun needed): angles, torques, motor and power, knee left
and ankle right, lock states shaded."""

from __future__ import annotations

import argparse
import io
import warnings
from typing import Any

import numpy as np

from mjleg.cli.config_flags import add_config_args, resolve_config
from mjleg.cli.design_flags import add_design_args
from mjleg.cli.gait_flags import add_gait_args
from mjleg.cli.output_flags import bounded_int, claimed_outputs, inputs_of, output_file

#: Lock-state shading (state code → colour, label), the recording's colours.
_LOCK_SHADES = {1: ("#f0aa1e", "armed"), 2: ("#d72828", "locked")}
_SERIES = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e")


def add_parser(sub: Any) -> None:
    """Register ``mjleg plot`` on the subparsers ``sub``."""
    p = sub.add_parser("plot", help="PNG plot of one replayed stride (angles, torques, motor, power; "
                                    "no Rerun needed)")
    add_design_args(p)
    add_config_args(p)
    add_gait_args(p)
    p.add_argument("--out", type=output_file, required=True, help="PNG file to write")
    p.add_argument("--dpi", type=bounded_int(10, 1200), default=150,
                   help="resolution [dots per inch], 10 to 1200 (default 150)")
    p.set_defaults(func=run)


def _shade_locks(ax: Any, pct: np.ndarray, code: np.ndarray) -> None:
    for value, (color, _) in _LOCK_SHADES.items():
        on = np.asarray(code) == value
        edges = np.flatnonzero(np.diff(np.r_[0, on.astype(int), 0]))
        for start, stop in zip(edges[::2], edges[1::2], strict=True):
            ax.axvspan(pct[start], pct[min(stop, pct.size - 1)], color=color, alpha=0.12, lw=0)


def stride_figure(trace: Any, design: Any, electrical: Any) -> Any:
    """The matplotlib figure of one stride (4 rows × one column per simulated joint)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    pct = trace.percent_stride
    joints = [j for j in ("knee", "ankle") if getattr(trace, j) is not None]
    fig, axes = plt.subplots(4, len(joints), figsize=(6 * len(joints), 11), sharex=True, layout="constrained",
                             squeeze=False)
    for col, joint in enumerate(joints):
        jt = trace.joint(joint)
        p = design.joint(joint)
        rows = [
            ("angle [deg]", [("gait reference", np.degrees(jt.reference_angle)),
                             ("simulated", np.degrees(jt.angle))]),
            ("torque [N·m]", [("gait moment", jt.gait_torque), ("delivered", jt.delivered_torque),
                              ("series spring τ_ss", jt.series_torque),
                              ("parallel spring τ_ps", jt.parallel_torque), ("end stop", jt.limit_torque)]),
            ("motor: τ_mot [N·m] × N_red", [("τ_mot·N_red", jt.motor_torque * jt.reduction)]),
            ("power [W]", [("joint τ_gait·ω", jt.gait_torque * jt.velocity)]),
        ]
        if electrical is not None:
            rows[3][1].append(("electrical p_e", electrical["motor"].joint(joint).electrical_power))
            rows[3][1].append(("motor shaft p_m", electrical["drivetrain"].joint(joint).mechanical_power))
        for row, (ylabel, series) in enumerate(rows):
            ax = axes[row, col]
            _shade_locks(ax, pct, jt.lock_state)
            for i, (label, values) in enumerate(series):
                if label in ("end stop", "parallel spring τ_ps") and not np.any(values):
                    continue
                ax.plot(pct, values, color="k" if i == 0 else _SERIES[(i - 1) % len(_SERIES)],
                        lw=1.8 if i == 0 else 1.2, label=label)
            ax.set_ylabel(ylabel)
            ax.grid(alpha=0.3)
            ax.axhline(0.0, color="0.6", lw=0.6)
            ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
        axes[0, col].set_title(f"{joint}: {p.config.value}, {p.motor}, N_red {p.reduction:g}, K_s "
                               f"{p.series_stiffness:g} N·m/rad")
        axes[-1, col].set_xlabel("stride [%] (0: heel contact)")
        axes[-1, col].set_xlim(0.0, 100.0)
    handles = [Patch(color=c, alpha=0.25, label=f"lock {name}") for c, name in _LOCK_SHADES.values()]
    fig.legend(handles=handles, loc="outside lower center", ncol=2, fontsize=8, frameon=False)
    fig.suptitle(f"mjleg stride replay: period {trace.period:.3f} s, timestep {1e3 * trace.timestep:g} ms")
    return fig


def run(args: argparse.Namespace) -> int:
    # checked and locked before the gait or a rollout
    with claimed_outputs({"--out": args.out}, inputs=inputs_of(args)):
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    from mjleg.electrical.energy import run_electrical
    from mjleg.files import atomic_write_bytes
    from mjleg.sim.rollout import simulate_design

    config = resolve_config(args, "replay")
    gait, design = config.load_gait(), config.design
    catalogue = config.catalogue()
    trace = simulate_design(design, gait, timestep=config.rollout.timestep, catalogue=catalogue)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        electrical = run_electrical(trace, design, stages=("drivetrain", "motor"), motors=catalogue)
    fig = stride_figure(trace, design, electrical)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=args.dpi)
    import matplotlib.pyplot as plt

    plt.close(fig)
    atomic_write_bytes(args.out, buf.getvalue())
    print(f"plot written to {args.out}")
    return 0
