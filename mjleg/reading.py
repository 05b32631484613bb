"""Reading files mjleg did not just write: every one is untrusted input.

One reader for text (configurations, designs, gaits, motor files, result JSON and CSV) and one for the
archives mjleg reads back (task-store entries, optimiser checkpoints). Both take regular files only, within
a size cap, and turn whatever goes wrong into one line naming the file (the caller's error class, exit 2),
never a traceback and never NumPy's advice to load with ``allow_pickle``:

* text: at most :data:`MAX_TEXT_BYTES` (64 MiB: the largest real result, a study JSON, is a few MB), read as
  UTF-8 (a byte-order mark dropped); a device or a FIFO (``--config /dev/zero``) is refused before reading;
  TOML and JSON nested deeper than :data:`MAX_NESTING` levels are refused.
* archives (``.npz``): a regular file, never a symbolic link (``lstat``, so a link planted in a store cannot
  point a read or a write outside it), at most :data:`MAX_ARCHIVE_BYTES` on disk; every member a ``.npy``
  array whose *declared* uncompressed size is at most :data:`MAX_MEMBER_BYTES` and all members together at
  most :data:`MAX_UNPACKED_BYTES`, checked before anything is decompressed (a compressed bomb is refused
  unread). Arrays are read with ``allow_pickle=False``.
"""

from __future__ import annotations

import json
import os
import stat
import tomllib
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["MAX_TEXT_BYTES", "MAX_ARCHIVE_BYTES", "MAX_MEMBER_BYTES", "MAX_UNPACKED_BYTES", "MAX_NESTING",
           "regular_file", "read_text", "parse_toml", "parse_json", "open_archive", "archive_array",
           "archive_json",
           "ArchiveError"]

#: Largest text file read [bytes].
MAX_TEXT_BYTES = 64 * 2**20
#: Largest archive on disk [bytes].
MAX_ARCHIVE_BYTES = 256 * 2**20
#: Largest declared uncompressed size of one archive member [bytes].
MAX_MEMBER_BYTES = 256 * 2**20
#: Largest declared uncompressed size of all members of an archive together [bytes].
MAX_UNPACKED_BYTES = 512 * 2**20
#: Deepest nesting of tables and arrays read from TOML or JSON.
MAX_NESTING = 32


class ArchiveError(ValueError):
    """A stored archive that cannot be read as one (the message says why, without naming the file)."""


def _regular_size(p: Path, what: str, *, follow: bool) -> int:
    """The size of the regular file ``p`` [bytes]; raises :class:`ArchiveError` for anything else."""
    try:
        st = os.stat(p) if follow else os.lstat(p)
    except OSError as exc:
        raise ArchiveError(f"cannot read {what} ({exc.strerror})") from None
    if stat.S_ISLNK(st.st_mode):
        raise ArchiveError(f"a symbolic link, not a {what} (links are not followed)")
    if not stat.S_ISREG(st.st_mode):
        raise ArchiveError(f"not a regular file, so not a {what}")
    return st.st_size


def regular_file(path: str | Path, *, what: str, error: type[Exception], limit: int | None = None) -> int:
    """The size [bytes] of the regular file ``path`` (a link followed), at most ``limit`` bytes; else
    ``error`` naming the path and ``what`` it should have been (a missing file, a directory, a device)."""
    p = Path(path)
    try:
        size = _regular_size(p, what, follow=True)
    except ArchiveError as exc:
        raise error(f"{p}: {exc}") from None
    if limit is not None and size > limit:
        raise error(f"{p}: {size / 2**20:.0f} MiB, larger than any {what} (limit {limit // 2**20} MiB)")
    return size


def read_text(path: str | Path, *, what: str, error: type[Exception]) -> str:
    """The UTF-8 text of the regular file ``path`` (a leading byte-order mark dropped), at most
    :data:`MAX_TEXT_BYTES`; else ``error`` naming the path and ``what`` it should have been."""
    p = Path(path)
    regular_file(p, what=what, error=error, limit=MAX_TEXT_BYTES)
    try:
        with open(p, "rb") as fh:
            data = fh.read(MAX_TEXT_BYTES + 1)
    except OSError as exc:
        raise error(f"{p}: cannot read {what} ({exc.strerror})") from None
    if len(data) > MAX_TEXT_BYTES:
        raise error(f"{p}: larger than any {what} (limit {MAX_TEXT_BYTES // 2**20} MiB)")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise error(f"{p}: line {line}: not UTF-8 text (byte {data[exc.start]:#04x}); is this a {what}?"
                    ) from None


def _depth(obj: Any) -> int:  # noqa: ANN401 - parsed TOML or JSON
    """Nesting depth of ``obj``, counted without recursion (1 for a flat table or list)."""
    deepest, todo = 0, [(obj, 1)]
    while todo:
        item, level = todo.pop()
        if isinstance(item, dict | list):
            deepest = max(deepest, level)
            if level <= MAX_NESTING:
                todo.extend((v, level + 1) for v in (item.values() if isinstance(item, dict) else item))
    return deepest


def _parsed(loads: Callable[[str], Any], text: str, kind: str, source: str, error: type[Exception]) -> Any:  # noqa: ANN401
    try:
        data = loads(text)
    except RecursionError:
        raise error(f"{source}: not valid {kind}: nested deeper than {MAX_NESTING} levels") from None
    except (ValueError, tomllib.TOMLDecodeError) as exc:
        raise error(f"{source}: not valid {kind}: {exc}") from None
    if _depth(data) > MAX_NESTING:
        raise error(f"{source}: {kind} nested deeper than {MAX_NESTING} levels; no mjleg file is")
    return data


def parse_toml(text: str, *, source: str, error: type[Exception]) -> dict[str, Any]:
    """``text`` parsed as TOML (at most :data:`MAX_NESTING` levels), or ``error`` naming ``source``."""
    return _parsed(tomllib.loads, text, "TOML", source, error)


def parse_json(text: str, *, source: str, error: type[Exception]) -> Any:  # noqa: ANN401 - parsed JSON
    """``text`` parsed as JSON (at most :data:`MAX_NESTING` levels), or ``error`` naming ``source``."""
    return _parsed(json.loads, text, "JSON", source, error)


def open_archive(path: str | Path, *, what: str) -> Any:  # noqa: ANN401 - numpy's NpzFile
    """The stored archive ``path`` opened for reading (a context manager), after the checks of the module
    docstring.

    Raises:
        ArchiveError: a link, not a regular file, too large, not a zip of ``.npy`` members, a member too large
            unpacked; the message names neither the file nor ``allow_pickle``.
    """
    p = Path(path)
    size = _regular_size(p, what, follow=False)
    if size > MAX_ARCHIVE_BYTES:
        raise ArchiveError(f"{size / 2**20:.0f} MiB on disk, larger than any {what} "
                           f"(limit {MAX_ARCHIVE_BYTES // 2**20} MiB)")
    try:
        with zipfile.ZipFile(p) as zf:
            infos = zf.infolist()
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise ArchiveError(f"not a NumPy archive (a zip of .npy arrays): {exc}") from None
    total = 0
    for info in infos:
        if not info.filename.endswith(".npy"):
            raise ArchiveError(f"member {info.filename!r} is not an array of a {what}")
        if info.file_size > MAX_MEMBER_BYTES:
            raise ArchiveError(f"member {info.filename!r} unpacks to {info.file_size / 2**20:.0f} MiB "
                               f"(limit {MAX_MEMBER_BYTES // 2**20} MiB per member)")
        total += info.file_size
    if total > MAX_UNPACKED_BYTES:
        raise ArchiveError(f"members unpack to {total / 2**20:.0f} MiB "
                           f"(limit {MAX_UNPACKED_BYTES // 2**20} MiB)")
    try:
        return np.load(p, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ArchiveError(f"not a NumPy archive ({type(exc).__name__})") from None


def archive_array(z: Any, name: str) -> np.ndarray:  # noqa: ANN401 - an open NpzFile
    """Member ``name`` of the open archive ``z``: a NumPy array of numbers, booleans or bytes (an object
    array, which only a pickle could hold, a truncated or corrupt member: :class:`ArchiveError`)."""
    if name not in z.files:
        raise ArchiveError(f"member {name!r}: missing")
    try:
        value = z[name]
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        reason = "holds Python objects, not data" if "pickle" in str(exc) else type(exc).__name__
        raise ArchiveError(f"member {name!r}: {reason}") from None
    if not isinstance(value, np.ndarray) or value.dtype.kind not in "biufS":
        raise ArchiveError(f"member {name!r}: not an array of numbers")
    return value


def archive_json(z: Any, name: str) -> Any:  # noqa: ANN401 - an open NpzFile; parsed JSON
    """Member ``name`` of the open archive ``z`` read as UTF-8 JSON bytes (a 1-D ``uint8`` array, as the
    writers store headers), or :class:`ArchiveError` saying what it is instead."""
    raw = archive_array(z, name)
    if raw.dtype != np.uint8 or raw.ndim != 1:
        raise ArchiveError(f"member {name!r}: not UTF-8 JSON bytes")
    try:
        text = raw.tobytes().decode("utf-8")
    except UnicodeDecodeError:
        raise ArchiveError(f"member {name!r}: not UTF-8 text") from None
    return parse_json(text, source=f"member {name!r}", error=ArchiveError)
