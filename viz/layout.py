"""Default Rerun blueprint of an mjleg recording: the 3D leg, one time-series panel per physical quantity,
the state timeline, the event log and the metadata document with the colour key (the ``rerun.blueprint``
API rerun-sdk 0.41 – 0.47 share; differences in :mod:`viz.compat`).

The recording opens at the start of its ``sim_time`` timeline, the first recorded heel contact (0 % of the
stride), **paused** where the blueprint API sets the play state (0.41: ``TimePanel(play_state=...)``; 0.47
has no play state in the blueprint). No release's blueprint sets the time cursor: the viewer places it at
the first time logged. The time panel's selection marks the first stance phase (heel contact to toe-off).
Every time-series panel has its y-range set to its data and its legend in the corner the curves leave
freest (:func:`panel_range`)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import rerun.blueprint as rrb
from rerun.blueprint.components import AbsoluteTimeRange

from .compat import time_panel
from .paths import TIMELINE_TIME, EntityPaths

__all__ = ["LEGEND_CORNERS", "OPENING_PLAY_STATE", "Panel", "default_blueprint", "panel_range"]

#: Play state the recording opens in.
OPENING_PLAY_STATE = "paused"
_TABS = ("Mechanics", "Motor", "Energy", "Supply")
#: Corners a panel's legend can go to (``rerun.blueprint.components.Corner2D``), in order of preference.
LEGEND_CORNERS = ("RightTop", "LeftTop", "RightBottom", "LeftBottom")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Panel:
    """One time-series panel of the blueprint.

    Attributes:
        origin: entity path whose series the panel shows.
        title: panel title with the unit.
        tab: tab of the right-hand side the panel goes into (``"Events"``: the lower-left tabs).
        y_range: (low, high) of the y-axis [unit of the panel].
        legend_corner: where the legend is drawn (one of :data:`LEGEND_CORNERS`).
    """

    origin: str
    title: str
    tab: str
    y_range: tuple[float, float]
    legend_corner: str


def _legend_box(
    corner: str, lo: float, hi: float, m: int, entries: int, chars: int
) -> tuple[slice, float, float]:
    """Samples (columns) and y-band [panel unit] the legend covers in ``corner``: about 0.055 of the height
    per entry plus 0.03, and (30 + 7 × ``chars``) of a panel's ~460 pixels of width (at 1600 × 1000 points,
    two panel columns)."""
    h = min(0.055 * entries + 0.03, 0.6) * (hi - lo)
    w = min((30 + 7 * chars) / 460, 0.9)
    cols = slice(0, max(1, int(w * m))) if corner.startswith("Left") else slice(int((1 - w) * m), m)
    return (cols, hi - h, hi) if corner.endswith("Top") else (cols, lo, lo + h)


def panel_range(
    series: Sequence[np.ndarray], *, margin: float = 0.05, legend_entries: int | None = None,
    label_chars: int = 24,
) -> tuple[tuple[float, float], str]:
    """Y-range of a panel showing ``series`` (each ``(m,)``, the same time grid) and its legend's corner.

    The range is the data's with ``margin`` of its span on each side. The legend goes into the first corner
    (:data:`LEGEND_CORNERS`) where no sample of the curves falls under it; when every corner would cover
    some (a peak in each), the range grows on one side until the legend sits above (or below) the curves, on
    the side that grows least. ``legend_entries`` counts its entries when child entities add some (default:
    one per series); ``label_chars`` is the longest legend label's length.

    Returns:
        ``((low, high), corner)``.
    """
    values = [np.asarray(v, dtype=float) for v in series if np.size(v)]
    finite = np.concatenate([v[np.isfinite(v)] for v in values]) if values else np.zeros(0)
    if finite.size == 0:
        return (-1.0, 1.0), LEGEND_CORNERS[0]
    lo, hi = float(finite.min()), float(finite.max())
    span = hi - lo
    if span <= 1e-12 * max(1.0, abs(hi)):
        pad = max(abs(hi) * 0.1, 0.5)
        return (lo - pad, hi + pad), LEGEND_CORNERS[0]
    lo, hi = lo - margin * span, hi + margin * span
    entries = len(values) if legend_entries is None else max(int(legend_entries), len(values))
    m = values[0].size

    def covered(corner: str) -> int:
        cols, b0, b1 = _legend_box(corner, lo, hi, m, entries, label_chars)
        return sum(int(np.count_nonzero((v[cols] >= b0) & (v[cols] <= b1))) for v in values if v.size == m)

    free = [c for c in LEGEND_CORNERS if covered(c) == 0]
    if free:
        return (lo, hi), free[0]
    frac = min(0.055 * entries + 0.03, 0.6)  # the legend's share of the height (_legend_box)

    def grown(corner: str) -> tuple[float, float]:
        cols = _legend_box(corner, lo, hi, m, entries, label_chars)[0]
        under = np.concatenate([v[cols][np.isfinite(v[cols])] for v in values if v.size == m])
        if corner.endswith("Top"):  # highest sample under the legend at most its lower edge
            return lo, max(hi, (float(under.max()) + margin * span - frac * lo) / (1.0 - frac))
        return min(lo, (float(under.min()) - margin * span - frac * hi) / (1.0 - frac)), hi

    best = min(LEGEND_CORNERS, key=lambda c: grown(c)[1] - grown(c)[0])
    return grown(best), best


def default_blueprint(
    paths: EntityPaths,
    panels: Sequence[Panel],
    *,
    hip_start: tuple[float, float, float],
    other_arrays: bool = False,
    check_document: bool = False,
    track: bool = True,
    stance: tuple[float, float] | None = None,
    scene_caption: str = "",
    active_tab: str = _TABS[0],
) -> rrb.Blueprint:
    """Blueprint sent with the recording as its default layout.

    Args:
        paths: the recording's entity paths.
        panels: the time-series panels (in display order within each tab).
        hip_start: hip position at the first frame [m]; the 3D camera frames the first stance beside it.
        other_arrays: add a panel for the plugin-pipeline arrays outside every plot group.
        check_document: the recording carries a check result (:attr:`EntityPaths.check`); its tab is shown
            first.
        track: the 3D camera tracks :attr:`EntityPaths.follow` (the recorder sends it).
        stance: (start, end) of the first stance phase on ``sim_time`` [s]: the time panel's selection.
        scene_caption: added to the 3D view's title (the kinematics and the foot's gap to the floor).
        active_tab: the time-series tab shown first (one of ``Mechanics``, ``Motor``, ``Energy``,
            ``Supply``).

    Returns:
        The blueprint: left the 3D view above tabs of check result (or colour key) / state timeline /
        events / metadata; right one tab per family of time series (mechanics,
        motor, energy, supply) with a panel per quantity and joint (knee left, ankle right).
    """
    hx = hip_start[0]
    view3d = rrb.Spatial3DView(
        origin=paths.world,
        name="Leg 3D" + (f" · {scene_caption}" if scene_caption else ""),
        background=[245, 245, 248, 255],
        line_grid=rrb.LineGrid3D(visible=False),
        # Side view from the subject's right (−y), slightly from the front and above so the joint axes show.
        # The camera tracks ``paths.follow`` (the hip's steady forward progression at knee height), so it
        # follows the leg over every stride.
        eye_controls=rrb.EyeControls3D(
            position=[hx + 0.45, -0.9, 0.66],
            look_target=[hx + 0.1, 0.0, 0.45],
            eye_up=[0.0, 0.0, 1.0],
            tracking_entity=paths.follow if track else None,
        ),
    )

    def series_view(panel: Panel) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(
            origin=panel.origin,
            name=panel.title,
            axis_y=rrb.ScalarAxis(range=(float(panel.y_range[0]), float(panel.y_range[1]))),
            plot_legend=rrb.PlotLegend(corner=panel.legend_corner, visible=True),
        )

    # The front lower tab explains what is on screen: the check's verdict, or the colour key of the 3D scene.
    lower_tabs = []
    if check_document:
        lower_tabs.append(rrb.TextDocumentView(origin=paths.check, name="Check result"))
    else:
        lower_tabs.append(rrb.TextDocumentView(origin=paths.legend, name="Colour key"))
    lower_tabs += [
        rrb.StateTimelineView(origin=paths.state, name="State timeline"),
        rrb.TextLogView(origin=paths.events, name="Events"),
        rrb.TextDocumentView(origin=paths.meta, name="Recording metadata"),
    ]
    lower = rrb.Tabs(*lower_tabs, active_tab=0)
    left = rrb.Vertical(view3d, lower, row_shares=[3, 2])
    tabs = []
    for tab in _TABS:
        views = [series_view(p) for p in panels if p.tab == tab]
        if len(views) == 3:  # two above, the third across the width: no empty cell
            tabs.append(rrb.Vertical(rrb.Horizontal(*views[:2]), views[2], name=tab))
        elif views:
            tabs.append(rrb.Grid(*views, grid_columns=1 if len(views) <= 2 else 2, name=tab))
    if other_arrays:
        tabs.append(rrb.TimeSeriesView(origin=paths.pipeline, name="Other pipeline arrays (mixed units)"))
    names = [t.name for t in tabs]
    first = names.index(active_tab) if active_tab in names else 0
    right = rrb.Tabs(*tabs, active_tab=first, name="Time series")
    return rrb.Blueprint(
        rrb.Horizontal(left, right, column_shares=[2, 3]),
        time_panel(
            timeline=TIMELINE_TIME,
            state="collapsed",
            play_state=OPENING_PLAY_STATE,
            time_selection=None if stance is None else AbsoluteTimeRange(
                min=int(round(stance[0] * 1e9)), max=int(round(stance[1] * 1e9))
            ),
        ),
        rrb.SelectionPanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        auto_views=False,
    )
