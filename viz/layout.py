"""Default Rerun blueprint of an mjleg recording: the 3D leg, one time-series panel per physical group, the
state timeline, the event log and the metadata document (rerun-sdk 0.41 ``rerun.blueprint`` API)."""

from __future__ import annotations

from collections.abc import Iterable

import rerun.blueprint as rrb

from .paths import PLOT_GROUPS, TIMELINE_TIME, EntityPaths

__all__ = ["default_blueprint"]

_TABS = ("Mechanics", "Motor", "Energy")


def default_blueprint(
    paths: EntityPaths, groups: Iterable[str], *, hip_start: tuple[float, float, float]
) -> rrb.Blueprint:
    """Blueprint sent with the recording as its default layout.

    Args:
        paths: the recording's entity paths.
        groups: plot-group keys that hold data (empty groups get no panel).
        hip_start: hip position at the first frame [m]; the 3D camera frames the first stance beside it.

    Returns:
        The blueprint: left the 3D view above a tab of state timeline / events / metadata, right one tab per
        group family (mechanics, motor, energy) with one time-series panel per group.
    """
    present = set(groups)
    hx = hip_start[0]
    view3d = rrb.Spatial3DView(
        origin=paths.world,
        name="Leg (3D)",
        background=[245, 245, 248, 255],
        line_grid=rrb.LineGrid3D(visible=False),
        # Side view from the subject's right (−y), framing the first stride's stance; the camera does not
        # follow the leg (orbit or double-click an entity in the viewer to re-frame later strides).
        eye_controls=rrb.EyeControls3D(
            position=[hx + 0.55, -1.5, 0.62],
            look_target=[hx + 0.55, 0.0, 0.5],
            eye_up=[0.0, 0.0, 1.0],
        ),
    )
    lower = rrb.Tabs(
        rrb.StateTimelineView(origin=paths.state, name="State timeline"),
        rrb.TextLogView(origin=paths.events, name="Events"),
        rrb.TimeSeriesView(origin=paths.group("state_code"), name="State codes"),
        rrb.TextDocumentView(origin=paths.meta, name="Recording metadata"),
        active_tab=0,
    )
    left = rrb.Vertical(view3d, lower, row_shares=[3, 2])
    tabs = []
    for tab in _TABS:
        views = [
            rrb.TimeSeriesView(origin=paths.group(g.key), name=g.title)
            for g in PLOT_GROUPS
            if g.tab == tab and g.key in present
        ]
        if views:
            tabs.append(rrb.Grid(*views, grid_columns=1 if len(views) <= 3 else 2, name=tab))
    if paths.pipeline in present:
        tabs.append(rrb.TimeSeriesView(origin=paths.pipeline, name="Other pipeline arrays"))
    right = rrb.Tabs(*tabs, active_tab=0, name="Time series")
    return rrb.Blueprint(
        rrb.Horizontal(left, right, column_shares=[2, 3]),
        rrb.TimePanel(timeline=TIMELINE_TIME, state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        auto_views=False,
    )
