"""Time series of a recording grouped into panels: one colour per series within a panel (a reference and the
simulated series that follows it share a hue: the reference wide and pale, the simulated thin on top), the
panel's y-range and legend corner from its data (no Rerun import; the recorder sends what this collects)."""

from __future__ import annotations

import dataclasses

import numpy as np

from .channels import REFERENCE_WIDTH, SIMULATED_WIDTH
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


#: One family of hues per owner, so that a joint (or a supply mode) has its colour in every panel of every
#: tab: the knee blues, the ankle reds, the supply with transfer greens, without transfer purples, the
#: foot's points green, brown and olive; a panel's
#: second, third ... series of one owner take the family's next shade. Other owners: :data:`PALETTE`.
FAMILIES: dict[str, tuple[tuple[int, int, int, int], ...]] = {
    "knee": ((31, 119, 180, 255), (23, 190, 207, 255), (40, 60, 150, 255), (120, 170, 230, 255)),
    "ankle": ((214, 39, 40, 255), (255, 127, 14, 255), (140, 20, 30, 255), (240, 130, 140, 255)),
    "with_transfer": ((44, 160, 44, 255), (150, 210, 80, 255), (20, 100, 40, 255)),
    "without_transfer": ((148, 103, 189, 255), (210, 150, 230, 255), (90, 50, 130, 255)),
    "foot": ((44, 160, 44, 255), (140, 86, 75, 255), (188, 189, 34, 255)),  # neither joint's colours
}


@dataclasses.dataclass(frozen=True, kw_only=True)
class Series:
    """One scalar series of a panel: its key (``<joint or mode>/<name>``, an instance of the panel entity),
    the panel entity it belongs to, legend label, colour, line width [UI points] and one stride of values."""

    key: str
    origin: str
    label: str
    color: tuple[int, int, int, int]
    values: np.ndarray
    width: float = SIMULATED_WIDTH


class SeriesBook:
    """Collects series into panels (``plots/<group>/<joint>`` for per-joint groups, else ``plots/<group>``);
    each panel is one entity whose series are its instances, in the order added.

    Args:
        paths: the recording's entity paths.
    """

    def __init__(self, paths: EntityPaths) -> None:
        self.paths = paths
        self.series: list[Series] = []
        self._panels: dict[str, list[Series]] = {}
        self._titles: dict[str, tuple[str, str]] = {}
        self._extra_entries: dict[str, int] = {}

    def reserve_legend(self, origin: str, entries: int) -> None:
        """Legend entries a child entity adds to the panel ``origin`` (e.g. the gait-data markers on the
        joint-angle panel), so its y-range leaves room for them too."""
        self._extra_entries[origin] = self._extra_entries.get(origin, 0) + int(entries)

    def add(
        self, group: str, owner: str, name: str, values: np.ndarray, label: str, *, reference: bool = False
    ) -> Series | None:
        """Add series ``name`` of ``owner`` (a joint or a supply mode) to plot group ``group``.

        A ``reference`` (the gait's own angle or moment) is drawn wide and pale in the hue of the next series
        added to the panel, its simulated counterpart, which is drawn thin over it.

        Returns:
            The series, or ``None`` when that panel already has a series of that key (the first is kept).
        """
        g = plot_group(group)
        origin = f"{self.paths.group(group)}/{owner}" if g.per_joint else self.paths.group(group)
        key = f"{owner}/{name}"
        members = self._panels.setdefault(origin, [])
        if any(s.key == key for s in members):
            return None
        hues = FAMILIES.get(owner, PALETTE)
        own = [s for s in members if s.width == SIMULATED_WIDTH
               and (owner not in FAMILIES or s.key.startswith(f"{owner}/"))]
        color = hues[len(own) % len(hues)]
        if reference:  # a light tint of the hue, opaque, so the thin simulated line shows on it
            color = (*(int(round(0.45 * c + 0.55 * 255)) for c in color[:3]), 255)
        title = f"{owner.capitalize()} {g.title}" if g.per_joint else g.title
        self._titles[origin] = (title, g.tab)
        series = Series(key=key, origin=origin, label=label, color=color,
                        values=np.asarray(values, dtype=float),
                        width=REFERENCE_WIDTH if reference else SIMULATED_WIDTH)
        members.append(series)
        self.series.append(series)
        return series

    def groups(self) -> set[str]:
        """Plot-group keys that hold at least one series."""
        return {s.origin.split("/")[1] for s in self.series}

    def by_panel(self) -> dict[str, list[Series]]:
        """The series of each panel entity, in the order added."""
        return {origin: list(members) for origin, members in self._panels.items()}

    def panels(self, *, strides: int = 1) -> list[Panel]:
        """The panels in plot-group order (knee before ankle), each with its data's y-range (the data laid
        end to end ``strides`` times, as plotted, so the legend corner is judged on what is drawn)."""
        order = {g.key: i for i, g in enumerate(PLOT_GROUPS)}

        def key(origin: str) -> tuple[int, int]:
            parts = origin.split("/")
            joint_rank = {"knee": 0, "ankle": 1}.get(parts[-1], 2)
            return order.get(parts[1], len(order)), joint_rank

        out = []
        for origin in sorted(self._panels, key=key):
            members = self._panels[origin]
            y_range, corner = panel_range([np.tile(s.values, strides) for s in members],
                                           legend_entries=len(members) + self._extra_entries.get(origin, 0),
                                           label_chars=max(len(s.label) for s in members))
            title, tab = self._titles[origin]
            out.append(Panel(origin=origin, title=title, tab=tab, y_range=y_range, legend_corner=corner))
        return out

