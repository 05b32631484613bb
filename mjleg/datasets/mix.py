"""An activity mix: the conditions of a day and their share of its strides (``--activities MIX.toml``).

The file::

    shares_source = "ASSUMPTION: ..."     # where the shares come from (required: a citation or ASSUMPTION)
    strides_per_day = 1500                 # optional; default: [usage] steps_per_day / 2 of power.toml

    [[activity]]
    name = "level walking"                 # unique
    gait = "gtech_2021_phase_clean.parquet#task=level_walking"   # any --gait source
    share = 0.85                           # of the day's strides; the shares sum to 1

A relative ``gait`` path is taken from the mix file's folder. Transitions between activities (the strides
from one to the next) are not modelled: every stride of the day is one of the activities' mean strides.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

from mjleg.datasets.sources import resolve_source, source_label
from mjleg.errors import GaitError
from mjleg.params import read_text_file
from mjleg.reading import parse_toml

__all__ = ["Activity", "ActivityMix", "load_mix", "TRANSITIONS_NOTE", "SHARE_TOLERANCE"]

#: What every activity report says about the strides between activities.
TRANSITIONS_NOTE = ("transitions between activities (the strides from one to the next) are not modelled: "
                    "every stride of the day is one activity's mean stride")
#: How far the shares may sum from 1.
SHARE_TOLERANCE = 1e-6
_TOP_KEYS = ("shares_source", "strides_per_day", "activity")
_ACTIVITY_KEYS = ("name", "gait", "share")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Activity:
    """One condition of the day.

    Attributes:
        name: the activity's label (unique in its mix).
        gait: its gait source, the path absolute (``--gait`` syntax: a CSV or a dataset with a selector).
        share: its fraction of the day's strides, in (0, 1].
    """

    name: str
    gait: str
    share: float


@dataclasses.dataclass(frozen=True, kw_only=True)
class ActivityMix:
    """The activities of a day.

    Attributes:
        source: the mix file.
        activities: the activities, in file order (shares summing to 1).
        shares_source: where the shares come from, in words (a citation, or an ASSUMPTION).
        strides_per_day: strides in a day [-]; ``None``: the usage profile's (``power.toml`` ``[usage]``).
    """

    source: str
    activities: tuple[Activity, ...]
    shares_source: str
    strides_per_day: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON form, with :data:`TRANSITIONS_NOTE`."""
        return {"source": self.source, "shares_source": self.shares_source,
                "strides_per_day": self.strides_per_day, "transitions": TRANSITIONS_NOTE,
                "activities": [{"name": a.name, "gait": a.gait, "share": a.share} for a in self.activities]}


def _number(where: str, key: str, value: Any, *, low: float, high: float) -> float:  # noqa: ANN401
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) \
            or not low < value <= high:
        raise GaitError(f"{where}: {key} = {value!r} must be a number in ({low:g}, {high:g}]")
    return float(value)


def _activity(path: Path, i: int, table: Any) -> Activity:  # noqa: ANN401 - parsed TOML
    where = f"{path}: [[activity]] {i + 1}"
    if not isinstance(table, dict):
        raise GaitError(f"{where}: must be a table with keys {list(_ACTIVITY_KEYS)}")
    unknown = sorted(set(table) - set(_ACTIVITY_KEYS))
    missing = [k for k in _ACTIVITY_KEYS if k not in table]
    if unknown or missing:
        what = f"unknown key(s) {unknown}" if unknown else f"missing key(s) {missing}"
        raise GaitError(f"{where}: {what}; an activity has {list(_ACTIVITY_KEYS)}")
    for key in ("name", "gait"):
        if not isinstance(table[key], str) or not table[key].strip():
            raise GaitError(f"{where}: {key} must be a non-empty string, got {table[key]!r}")
    gait = resolve_source(table["gait"], path.resolve().parent)
    source_label(gait)  # a malformed selector is refused here, naming the activity
    return Activity(name=table["name"].strip(), gait=gait,
                    share=_number(where, "share", table["share"], low=0.0, high=1.0))


def load_mix(path: str | Path) -> ActivityMix:
    """Read an activity mix (see the module docstring).

    Raises:
        GaitError: an unreadable file, an unknown or missing key, a share outside (0, 1], shares that do not
            sum to 1, a name given twice or no activity (one line naming the file and the key).
    """
    p = Path(path)
    data = parse_toml(read_text_file(p, what="activity mix", error=GaitError), source=str(p), error=GaitError)
    unknown = sorted(set(data) - set(_TOP_KEYS))
    if unknown:
        raise GaitError(f"{p}: unknown key(s) {unknown}; an activity mix has {list(_TOP_KEYS)}")
    source = data.get("shares_source")
    if not isinstance(source, str) or not source.strip():
        raise GaitError(f"{p}: shares_source must say where the shares come from (a citation, or "
                        "'ASSUMPTION: ...')")
    tables = data.get("activity")
    if not isinstance(tables, list) or not tables:
        raise GaitError(f"{p}: no [[activity]] table; a mix names at least one activity")
    activities = tuple(_activity(p, i, t) for i, t in enumerate(tables))
    names = [a.name for a in activities]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise GaitError(f"{p}: activity name(s) {twice} given twice")
    total = sum(a.share for a in activities)
    if abs(total - 1.0) > SHARE_TOLERANCE:
        raise GaitError(f"{p}: the shares sum to {total:.6g}; they are fractions of a day's strides and sum "
                        "to 1")
    strides = data.get("strides_per_day")
    if strides is not None:
        strides = _number(str(p), "strides_per_day", strides, low=0.0, high=1e6)
    return ActivityMix(source=str(p), activities=activities, shares_source=source.strip(),
                       strides_per_day=strides)
