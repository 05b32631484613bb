"""Time series of a recording grouped into panels: one colour per series within a panel, the panel's y-range
and legend corner from its data (no Rerun import; the recorder sends what this collects)."""

from __future__ import annotations

import dataclasses

import numpy as np

from .layout import Panel, panel_range
from .paths import PLOT_GROUPS, EntityPaths, plot_group

__all__ = ["PALETTE", "Series", "SeriesBook"]

#: Distinct series colours (RGBA), assigned in turn within each panel (Tableau 10 order, without grey).
PALETTE: tuple[tuple[int, int, int, int], ...] = (
    (31, 119, 180, 255),
    (214, 39, 40, 255),
    (44, 160, 44, 255),
    (148, 103, 189, 255),
    (255, 127, 14, 255),
    (140, 86, 75, 255),
    (23, 190, 207, 255),
    (227, 119, 194, 255),
)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Series:
    """One scalar series: entity path, legend label, colour and one stride of values."""

    path: str
    label: str
    color: tuple[int, int, int, int]
    values: np.ndarray


class SeriesBook:
    """Collects series into panels (``plots/<group>/<joint>`` for per-joint groups, else ``plots/<group>``).

    Args:
        paths: the recording's entity paths.
    """

    def __init__(self, paths: EntityPaths) -> None:
        self.paths = paths
        self.series: list[Series] = []
        self._panels: dict[str, list[Series]] = {}
        self._titles: dict[str, tuple[str, str]] = {}

    def add(self, group: str, owner: str, name: str, values: np.ndarray, label: str) -> Series | None:
        """Add series ``name`` of ``owner`` (a joint or a supply mode) to plot group ``group``.

        Returns:
            The series, or ``None`` when that entity path is already taken (the first one is kept).
        """
        path = self.paths.series(group, owner, name)
        if any(s.path == path for s in self.series):
            return None
        g = plot_group(group)
        origin = f"{self.paths.group(group)}/{owner}" if g.per_joint else self.paths.group(group)
        members = self._panels.setdefault(origin, [])
        color = PALETTE[len(members) % len(PALETTE)]
        title = f"{owner.capitalize()} {g.title}" if g.per_joint else g.title
        self._titles[origin] = (title, g.tab)
        series = Series(path=path, label=label, color=color, values=np.asarray(values, dtype=float))
        members.append(series)
        self.series.append(series)
        return series

    def groups(self) -> set[str]:
        """Plot-group keys that hold at least one series."""
        return {s.path.split("/")[1] for s in self.series}

    def panels(self) -> list[Panel]:
        """The panels in plot-group order (knee before ankle), each with its data's y-range."""
        order = {g.key: i for i, g in enumerate(PLOT_GROUPS)}

        def key(origin: str) -> tuple[int, int]:
            parts = origin.split("/")
            joint_rank = {"knee": 0, "ankle": 1}.get(parts[-1], 2)
            return order.get(parts[1], len(order)), joint_rank

        out = []
        for origin in sorted(self._panels, key=key):
            members = self._panels[origin]
            y_range, corner = panel_range([s.values for s in members])
            title, tab = self._titles[origin]
            out.append(Panel(origin=origin, title=title, tab=tab, y_range=y_range, legend_corner=corner))
        return out

