"""A dataset source: the dataset's path, its layout and the ``#key=value&...`` selection of its cycles."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from mjleg.errors import GaitError

__all__ = ["LAYOUTS", "DatasetSource", "parse_selector"]

#: Dataset layouts, by the name recorded in the gait's origin.
LAYOUTS: tuple[str, ...] = ("locohub", "camargo")


@dataclasses.dataclass(frozen=True, kw_only=True)
class DatasetSource:
    """A dataset and the selection of its cycles.

    Attributes:
        path: the LocoHub Parquet file or the Camargo subject folder.
        layout: one of :data:`LAYOUTS`.
        selection: the selector's ``(key, value)`` pairs, in the order given.
    """

    path: Path
    layout: str
    selection: tuple[tuple[str, str], ...]

    def text(self) -> str:
        """The source as ``--gait`` takes it (``PATH#key=value&...``)."""
        return f"{self.path}#{self.selector()}" if self.selection else str(self.path)

    def selector(self) -> str:
        """The selector without ``#`` (``task=stair_ascent&subject=AB06``)."""
        return "&".join(f"{k}={v}" for k, v in self.selection)

    def value(self, key: str) -> str | None:
        """The selector's value of ``key`` (``None``: not given)."""
        return dict(self.selection).get(key)

    def check_keys(self, allowed: tuple[str, ...], *, open_ended: bool = False) -> None:
        """Refuse a key not in ``allowed`` (``open_ended``: any other key is allowed too, e.g. a LocoHub
        ``task_info`` key)."""
        if open_ended:
            return
        unknown = [k for k, _ in self.selection if k not in allowed]
        if unknown:
            raise GaitError(f"{self.text()}: unknown selector key(s) {unknown}; a {self.layout} source takes "
                            f"{list(allowed)}")


def parse_selector(raw: str, path: Path) -> tuple[tuple[str, str], ...]:
    """``"task=stair_ascent&subject=AB06"`` → ``(("task", "stair_ascent"), ("subject", "AB06"))``, refusing
    an item that is not ``key=value`` and a key given twice (``path`` is named in the message)."""
    pairs: list[tuple[str, str]] = []
    for item in raw.split("&"):
        key, sep, value = item.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not key or not value:
            raise GaitError(f"{path}#{raw}: selector item {item!r} is not key=value (e.g. "
                            "#task=stair_ascent&subject=AB06)")
        if key in dict(pairs):
            raise GaitError(f"{path}#{raw}: selector key {key!r} is given twice")
        pairs.append((key, value))
    return tuple(pairs)
