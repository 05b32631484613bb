"""A run restored from a result file: what the result recorded about its inputs and code, checked against
today's files, and the settings a command-line flag changed from the result's.

:func:`mjleg.config.load_config` marks a configuration read from a result with :class:`Restored`; the
command line asks :func:`restore_warnings` (a gait or motor file that is gone is refused, one that changed is
named) and :func:`override_notes` (each setting a flag changed from the result's) and prints them.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from mjleg.datasets import source_file
from mjleg.errors import ConfigError
from mjleg.identity import SHORT, code_identity

__all__ = ["Restored", "restore_warnings", "override_notes"]

#: The flag that chooses another file in place of a result's (named when the result's file is gone).
_FILE_FLAGS = {"gait": "--gait", "motors": "--motors"}


@dataclasses.dataclass(frozen=True, kw_only=True)
class Restored:
    """What a configuration restored from a result carries about that result.

    Attributes:
        source: the result file as given (with its ``#`` selector).
        kind: the result's kind (:attr:`mjleg.config.held_design.HeldDesign.kind`).
        configuration: the restored configuration, ``{section: {key: value}}`` (before any flag).
        inputs: SHA-256 of the input files the result recorded, by section (``gait``, ``motors``).
        code: the code digest of the mjleg that made the result, ``None`` if it recorded none.
    """

    source: str
    kind: str
    configuration: Mapping[str, Mapping[str, Any]]
    inputs: Mapping[str, str] = dataclasses.field(default_factory=dict)
    code: str | None = None


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def restore_warnings(restored: Restored | None, files: Mapping[str, str | None]) -> list[str]:
    """One-line warnings about what of ``restored`` differs from today: an input file that changed since the
    result was made, a result of other mjleg code. ``files``: the run's files by section (``gait``,
    ``motors``); a file a flag replaced is not checked.

    Raises:
        ConfigError: an input file the result names is gone (the result cannot be restored); the message
            names the file and the flag that chooses another.
    """
    if restored is None:
        return []
    out = []
    for name, flag in _FILE_FLAGS.items():
        recorded = restored.configuration.get(name, {}).get("file")
        if recorded is None or files.get(name) != recorded:
            continue
        path = source_file(recorded) if name == "gait" else Path(recorded)
        if not (path.is_file() or (path.is_dir() and name == "gait")):
            raise ConfigError(f"{restored.source}: its {name} file {path} is gone, so the result cannot "
                              f"be repeated; give {flag} FILE to run it on another")
        if path.is_dir():
            continue  # a dataset folder (Camargo): no digest recorded
        digest, now = restored.inputs.get(name), _sha256(path)
        if digest and digest != now:
            out.append(f"{restored.source}: its {name} file {recorded} changed since the result was made "
                       f"(sha256 {digest[:SHORT]} -> {now[:SHORT]}): the numbers may differ from the "
                       "result's")
    today = code_identity()
    if restored.code and restored.code != today.digest:
        out.append(f"{restored.source}: made by other mjleg code (code {restored.code[:SHORT]}); this is "
                   f"{today.describe()}: the numbers may differ from the result's")
    return out


def override_notes(restored: Restored | None, configuration: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """``[section] key: RESULT_VALUE -> VALUE`` for each setting of ``configuration`` (the run's, after the
    flags) that differs from the restored result's."""
    if restored is None:
        return []
    out = []
    for section, table in configuration.items():
        before = restored.configuration.get(section, {})
        for key in sorted(set(table) | set(before)):
            if table.get(key) != before.get(key):
                out.append(f"[{section}] {key}: {_shown(before.get(key))} in the result, "
                           f"{_shown(table.get(key))} here")
    return out


def _shown(value: Any) -> str:  # noqa: ANN401 - a configuration value
    return "unset" if value is None else repr(value) if isinstance(value, str) else str(value)
