"""What helps a reader of a recording: the colour key, the joint axes, the point the 3D camera follows and
external time markers (e.g. the gait data's own heel contact and toe-off)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

import numpy as np
import rerun as rr

from mjleg.params import LegDesign
from mjleg.sim.gait import Gait
from mjleg.sim.lock import LockState
from mjleg.sim.model import JOINTS, LegModel
from mjleg.sim.trace import StrideTrace

from .channels import CONTACT_COLORS, LOCK_COLORS, Channels
from .compat import RERUN_VERSION, has_play_state
from .foot import GAP_COLOR
from .paths import TIMELINE_FRAME, TIMELINE_PERCENT, TIMELINE_TIME

__all__ = [
    "CONTACT_COLORS",
    "LOCK_COLORS",
    "colour_key_markdown",
    "metadata_markdown",
    "send_follow_point",
    "send_joint_axes",
    "send_markers",
]

_AXIS_COLOR = (20, 20, 20, 255)
#: Gait-data event crosses on the joint-angle panel: amber, visible on the dark and the light theme.
_MARKER_COLOR = (245, 170, 0, 255)
#: Height of the point the 3D camera follows [m] (about knee height, the middle of the leg).
FOLLOW_HEIGHT = 0.48

_LOCK_MEANING = {
    "FREE": "free: the parallel spring is disengaged",
    "ARMED": "armed: the lock waits for its engagement event",
    "LOCKED": "locked: the parallel spring carries load",
    "FIXED": "fixed: the configuration has no lock (a fixed spring, or none)",
}


def _hex(rgba: tuple[int, int, int, int]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*rgba[:3])


def colour_key_markdown(*, level: int = 1) -> str:
    """Markdown colour key of the 3D scene and the state codes, its title a heading of ``level``."""
    h, sub = "#" * level, "#" * (level + 1)
    lines = [
        f"{h} Colour key",
        "",
        f"{sub} 3D scene",
        "",
        "Zig-zag springs and carriage arms take the colour of their joint's lock state (the label behind the "
        "leg names it; the spring gets thicker with its load):",
        "",
        "| colour | lock state | code |",
        "|---|---|---|",
    ]
    for s in LockState:
        lines.append(f"| {_hex(LOCK_COLORS[int(s)])} ({_colour_name(s.name)}) | {_LOCK_MEANING[s.name]} | "
                     f"{int(s)} |")
    lines += [
        "",
        f"Heel and toe points: {_hex(CONTACT_COLORS[True])} (green) where MuJoCo finds them in contact "
        "with the floor, grey off. The magenta arrow is the force plate's measured ground reaction, drawn "
        "from the centre of pressure on the foot over the whole measured stance, whatever the drawn foot's "
        "height: the joint torques come from the gait data, so the arrow is what loads the leg, while the "
        "spheres say where the posed foot touches the floor.",
        f"Orange vertical line under the foot ({_hex(GAP_COLOR)}): the gap between the foot's lowest point "
        "and the floor while the force plate measures stance. With the tabulated kinematics (the paper's "
        "joint angles, `--kinematics tabulated`, replay's default) rigid segments do not keep the foot on "
        "the floor: the 3D view's title gives the largest gap and the share of stance with contact, the "
        "panel *Foot above the floor* the gap over time, the state timeline MuJoCo's contact next to the "
        "force plate's. `--kinematics segments` grounds the foot (segment angles).",
        "Black arrows: the knee and ankle joint axes (positive rotation by the right-hand rule: knee flexion "
        "and ankle dorsiflexion). The dark hubs and adapters at the joints are drawn in the recording only "
        "(massless); the model's masses come from the segment meshes.",
        "",
        f"{sub} State codes",
        "",
        "`plots/state_code` (no panel; the state timeline shows the states by name): lock 0 free, 1 armed, "
        "2 locked, 3 fixed; heel/toe contact 0 off, 1 on.",
        "",
        f"{sub} Time series",
        "",
        "Every series of a panel has its own colour; the legend (in the corner the curves leave freest) "
        "names it, joint first. The gait's own reference (gait angle, gait moment) is a wide, pale line "
        "with the simulated series drawn thin over it in the same hue: where MuJoCo follows the gait, the"
        " thin line runs inside the wide one. Amber crosses on the joint-angle panel (check-lock): the "
        "gait data's own heel contact and toe-off. *Foot above the floor*: each contact sphere's lowest "
        "point during the force plate's stance (blank in swing).",
    ]
    return "\n".join(lines)


def _colour_name(state: str) -> str:
    return {"FREE": "grey", "ARMED": "amber", "LOCKED": "red", "FIXED": "blue"}[state]


def send_joint_axes(recorder: Channels, leg_model: LegModel, *, length: float = 0.16) -> None:
    """Static arrows along the knee and ankle axes, centred on each joint, in its body's frame."""
    m = leg_model.model
    prefix = leg_model.prefix[0]
    for j in JOINTS:
        jid = m.joint(prefix + j).id
        body = m.body(int(m.jnt_bodyid[jid])).name.removeprefix(prefix)
        axis = np.asarray(m.jnt_axis[jid], dtype=float)
        pos = np.asarray(m.jnt_pos[jid], dtype=float)
        recorder.log_static(
            recorder.paths.geom(body, f"{j}_axis"),
            rr.Arrows3D(
                origins=[pos - 0.5 * length * axis],
                vectors=[length * axis],
                colors=[_AXIS_COLOR],
                radii=[0.003],
                labels=[f"{j} axis"],
                show_labels=False,
            ),
        )


def send_follow_point(
    recorder: Channels, hip: np.ndarray, *, period: float, stride_length: float
) -> None:
    """The point the 3D camera tracks: the hip's mean forward progression (a steady ``stride_length`` per
    ``period``, so the camera glides instead of bobbing with the hip), at :data:`FOLLOW_HEIGHT`."""
    x0 = float(np.mean(hip[:, 0] - stride_length * recorder.time / period))
    x = x0 + stride_length * recorder.time[recorder.kept] / period
    translation = np.stack([x, np.zeros_like(x), np.full_like(x, FOLLOW_HEIGHT)], axis=1)
    path = recorder.paths.follow
    # An invisible box the size of the leg: the camera frames what it tracks by the tracked entity's bounds.
    recorder.log_static(
        path,
        rr.Boxes3D(half_sizes=[[0.32, 0.12, 0.48]], colors=[(0, 0, 0, 0)], fill_mode="solid"),
    )
    recorder.send(path, rr.Transform3D.columns(translation=translation))


def send_markers(recorder: Channels, trace: StrideTrace, markers: Sequence[Any], strides: int) -> None:
    """External time markers (``time`` since the start of the stride [s], ``label``) in every stride: a state
    timeline whose state is the last marker passed and a cross on each joint-angle panel (the event log
    already lists the gait data's force-plate events)."""
    if not markers:
        return
    n = trace.time.size
    p = recorder.paths
    sample = lambda t: min(max(int(round(float(t) / trace.period * n)), 0), n - 1)  # noqa: E731
    items = sorted(((sample(mk.time), str(mk.label)) for mk in markers), key=lambda item: item[0])
    frames = np.array([s * n + k for s in range(strides) for k, _ in items], dtype=np.int64)
    labels = [label for _ in range(strides) for _, label in items]
    recorder.log_static(
        p.markers,
        rr.StateConfiguration(values=sorted(set(labels)), labels=sorted(set(labels))),
    )
    recorder.send(p.markers, rr.StateChange.columns(state=labels), frames=frames)
    angles = np.column_stack([np.degrees(trace.joint(j).angle)[frames % n] for j in JOINTS])
    recorder.log_static(p.angle_markers, rr.SeriesPoints(
        names=[f"{j}: gait-data event" for j in JOINTS], colors=[_MARKER_COLOR] * len(JOINTS),
        markers=["cross"] * len(JOINTS), marker_sizes=[6.0] * len(JOINTS)))
    recorder.send(p.angle_markers, rr.Scalars.columns(scalars=angles), frames=frames)


def _opening_text() -> str:
    """How the recording opens on the installed rerun-sdk (:func:`viz.compat.has_play_state`): paused at
    ``sim_time`` = 0 where the blueprint sets the play state, else in the viewer's own state (0.47 plays the
    file once and stops on its last frame)."""
    where = (f"Opens paused at `{TIMELINE_TIME}` = 0 s: the first recorded heel contact (0 % of the stride)"
             if has_play_state() else
             f"The viewer of rerun-sdk {RERUN_VERSION} plays the file once when it opens and stops on its "
             "last frame (its blueprint API cannot set the play state); drag the time cursor, or press ⏮, "
             f"to go to `{TIMELINE_TIME}` = 0 s, the first recorded heel contact (0 % of the stride)")
    return (f"{where}. The time panel's selection marks the first stance phase (heel contact to toe-off). "
            "The 3D camera follows the leg over the strides.")


def metadata_markdown(
    trace: StrideTrace,
    design: LegDesign,
    gait: Gait,
    motors: dict[str, Any],
    strides: int,
    versions: dict[str, str],
    series: Sequence[str],
    *,
    title: str,
    sample_step: int = 1,
    foot: str = "",
) -> str:
    """The recording's metadata document: how it opens, the colour key, strides, gait and its kinematics
    (``foot``: :meth:`viz.foot.FootSummary.caption`), versions, timelines, units, design, motors and the list
    of series."""
    lines = [
        f"# {title}",
        "",
        _opening_text(),
        "",
        colour_key_markdown(level=2),
        "",
        f"* strides recorded: **{strides}** × {trace.time.size} samples (Δt = {trace.timestep * 1e3:.3f} ms, "
        f"period {trace.period:.3f} s; 3D poses and time series every {sample_step} sample(s) and at every "
        f"state change, events at their exact samples); rollout reached the periodic state after "
        f"{trace.strides_run} strides (residual {trace.periodicity_residual:.2e} N·m)",
        f"* gait source: `{gait.source}` (stride length {gait.stride_length:.3f} m); the leg is posed by "
        f"{foot or gait.kinematics + ' kinematics'}; torques from `{gait.torques}`",
        "* versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()),
        f"* timelines: `{TIMELINE_TIME}` (s, continuous over the strides), "
        f"`{TIMELINE_FRAME}` (sample index), "
        f"`{TIMELINE_PERCENT}` (percent of stride × 100, cumulative: 10000 = one stride)",
        "* units: SI, angles in degrees in the plots; signs as in `mjleg.sim.trace` (knee flexion / ankle "
        "dorsiflexion positive, torques along the positive joint angle)",
        "",
        "## Design",
        "",
        "```json",
        json.dumps(design.to_dict(), indent=2),
        "```",
        "",
        "## Motors",
        "",
        "```json",
        json.dumps(motors, indent=2, default=str),
        "```",
        "",
        "## Time series in this recording",
        "",
        *(f"* `{s}`" for s in series),
    ]
    return "\n".join(lines)
