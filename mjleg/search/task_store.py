"""The task result store: each finished task's result in a folder, keyed by a digest of its inputs.

A task's key names its inputs through :func:`digest`, so a stored result is exactly what rerunning the task
would give, and an interrupted run resumes by loading the stored tasks and running only the rest. Each file
is written atomically by the process that collects the results (a cluster needs no shared file system).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import pickle  # noqa: S403 - the store holds this program's own results, see TaskStore
from pathlib import Path
from typing import Any

import numpy as np

from mjleg.files import atomic_write_bytes

__all__ = ["TaskStore", "digest"]

log = logging.getLogger(__name__)


def digest(*parts: Any) -> str:
    """Short stable hash of JSON-able parts, NumPy arrays and dataclasses (a task's inputs)."""
    h = hashlib.sha256()

    def feed(obj: Any) -> None:
        if isinstance(obj, np.ndarray):
            h.update(f"nd{obj.dtype.str}{obj.shape}".encode())
            h.update(np.ascontiguousarray(obj).tobytes())
        elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
            h.update(type(obj).__qualname__.encode())
            for f in dataclasses.fields(obj):
                if not f.name.startswith("_"):
                    h.update(f.name.encode())
                    feed(getattr(obj, f.name))
        elif isinstance(obj, dict):
            for k in sorted(obj, key=str):
                h.update(repr(k).encode())
                feed(obj[k])
        elif isinstance(obj, list | tuple):
            h.update(b"[")
            for v in obj:
                feed(v)
            h.update(b"]")
        else:
            h.update(json.dumps(obj, default=str).encode())

    for p in parts:
        feed(p)
    return h.hexdigest()[:16]


class TaskStore:
    """Finished tasks' results, one file per task key (``<folder>/<key>.pkl``), each written atomically.

    The files are Python pickles of mjleg's own result objects (with the mjleg version that wrote them): load
    a store only from a folder you or your runs wrote. A file that cannot be read, or written by another mjleg
    version, counts as missing and the task runs again.
    """

    FORMAT = 1

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)

    def path(self, key: str) -> Path:
        return self.folder / f"{key}.pkl"

    def keys(self) -> set[str]:
        """Keys of the stored results."""
        if not self.folder.is_dir():
            return set()
        return {p.stem for p in self.folder.glob("*.pkl")}

    def load(self, key: str) -> tuple[bool, Any]:
        """``(True, result)`` if ``key`` is stored and readable, else ``(False, None)``."""
        from mjleg import __version__

        p = self.path(key)
        if not p.is_file():
            return False, None
        try:
            payload = pickle.loads(p.read_bytes())  # noqa: S301 - written by save() below
        except Exception as exc:  # noqa: BLE001 - an unreadable file is a task to redo
            log.warning("task result %s is unreadable (%s); the task runs again", p, exc)
            return False, None
        if not isinstance(payload, dict) or payload.get("format") != self.FORMAT or payload.get(
            "mjleg"
        ) != __version__ or payload.get("key") != key:
            log.warning("task result %s was written by another mjleg version; the task runs again", p)
            return False, None
        return True, payload["result"]

    def save(self, key: str, result: Any) -> Path:
        from mjleg import __version__

        data = {"format": self.FORMAT, "mjleg": __version__, "key": key, "result": result}
        return atomic_write_bytes(self.path(key), pickle.dumps(data, protocol=pickle.HIGHEST_PROTOCOL))

    def clear(self) -> None:
        """Delete every stored result (the start of a fresh, non-resumed run)."""
        for p in self.folder.glob("*.pkl") if self.folder.is_dir() else ():
            p.unlink()
