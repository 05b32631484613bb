"""The task result store: each finished task's result in a folder, keyed by a digest of its inputs.

A task's key names its inputs through :func:`digest`, so a stored result is exactly what rerunning the task
would give, and an interrupted run resumes by loading the stored tasks and running only the rest. Each file
is written atomically by the process that collects the results (a cluster needs no shared file system).

An entry is data, never code: ``<key>.npz``, a NumPy archive read with ``allow_pickle=False`` holding

* ``header``: UTF-8 JSON ``{"format": "mjleg-task-store", "layout": 3, "key", "kind", "mjleg", "code",
  "inputs"}``: what the entry is, the mjleg version and code digest (:func:`mjleg.identity.code_identity`)
  that wrote it and the input digest of its key;
* ``result``: UTF-8 JSON of the result as plain values: numbers, strings, booleans, ``null``, lists, and the
  tagged forms ``{"tuple": [...]}``, ``{"dict": {...}}``, ``{"numpy": dtype, "value": v}`` and
  ``{"array": name, "dtype": dtype, "shape": [...]}`` (the archive's array ``name``, checked on load against
  the dtype and shape recorded here);
* the arrays (numbers and booleans only).

JSON writes a float as the shortest text that reads back to the same bits, and the arrays are stored as
they are, so a loaded result equals the stored one bit for bit. A :class:`ResultCodec` turns a task's result
into plain values and back, checking every field (:class:`Fields`); a file that fails any check is a
damaged entry: one warning naming it, and the task runs again.
"""

from __future__ import annotations

import dataclasses
import datetime
import hashlib
import io
import json
import logging
import os
import re
from collections import Counter
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from mjleg.errors import MjlegError, StoreError
from mjleg.files import atomic_write_bytes
from mjleg.identity import CodeIdentity, code_identity, other_code_error
from mjleg.reading import archive_array, archive_json, open_archive

__all__ = ["PLAIN", "EntryError", "Fields", "ResultCodec", "TaskStore", "digest", "pack", "unpack"]

log = logging.getLogger(__name__)

#: ``header["format"]`` of every entry, and the layout version of this module's entries.
FORMAT, LAYOUT = "mjleg-task-store", 3
#: An entry of the pickled layout of mjleg 0.1 (``<key>.pkl``, key ending in an input digest): never opened.
_LEGACY = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*-[0-9a-f]{16}\.pkl$")
_INPUTS = re.compile(r"-([0-9a-f]{16})$")
#: Archive members that are not arrays of the result.
_MEMBERS = ("header", "result")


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


# ------------------------------------------------------------------------------------------ plain values
class EntryError(MjlegError, ValueError):
    """A stored entry that is not what it should be (the store warns, naming the file; the task reruns)."""


def pack(value: Any, arrays: dict[str, np.ndarray]) -> Any:
    """``value`` as JSON-able plain data; its arrays go to ``arrays`` (named ``a0``, ``a1``, ...).

    Takes ``None``, ``bool``, ``int``, ``float``, ``str`` (exact types: an enum is not a string here),
    lists, tuples, dicts with string keys, NumPy scalars and arrays of numbers or booleans.

    Raises:
        TypeError: any other type (a result type needs a :class:`ResultCodec`).
    """
    if value is None or type(value) in (bool, int, float, str):
        return value
    if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
        name = f"a{len(arrays)}"
        arrays[name] = value
        return {"array": name, "dtype": value.dtype.str, "shape": list(value.shape)}
    if isinstance(value, np.generic) and value.dtype.kind in "biuf":
        return {"numpy": value.dtype.str, "value": value.item()}
    if type(value) is list:
        return [pack(v, arrays) for v in value]
    if type(value) is tuple:
        return {"tuple": [pack(v, arrays) for v in value]}
    if type(value) is dict and all(type(k) is str for k in value):
        return {"dict": {k: pack(v, arrays) for k, v in value.items()}}
    raise TypeError(f"the task store holds plain data only, not a {type(value).__name__} ({value!r:.60})")


def unpack(tree: Any, arrays: Mapping[str, np.ndarray], where: str = "result") -> Any:
    """The value :func:`pack` turned into ``tree``.

    Raises:
        EntryError: ``tree`` is not of :func:`pack`'s form (naming the place, e.g. ``result.metrics``).
    """
    if tree is None or type(tree) in (bool, int, float, str):
        return tree
    if type(tree) is list:
        return [unpack(v, arrays, f"{where}[{i}]") for i, v in enumerate(tree)]
    if type(tree) is dict and len(tree) == 1 and "tuple" in tree and type(tree["tuple"]) is list:
        return tuple(unpack(v, arrays, f"{where}[{i}]") for i, v in enumerate(tree["tuple"]))
    if type(tree) is dict and len(tree) == 1 and "dict" in tree and type(tree["dict"]) is dict:
        return {k: unpack(v, arrays, f"{where}.{k}") for k, v in tree["dict"].items()}
    if type(tree) is dict and set(tree) == {"array", "dtype", "shape"} and tree["array"] in arrays:
        a = arrays[tree["array"]]
        if a.dtype.str != tree["dtype"] or list(a.shape) != tree["shape"]:
            raise EntryError(f"{where}: array {tree['array']} is {a.dtype.str} {list(a.shape)}, the entry "
                             f"says {tree['dtype']} {tree['shape']}")
        return a
    if type(tree) is dict and set(tree) == {"numpy", "value"} and type(tree["numpy"]) is str:
        try:
            dtype = np.dtype(tree["numpy"])
        except TypeError:
            dtype = np.dtype("O")
        if dtype.kind in "biuf" and type(tree["value"]) in (bool, int, float):
            return dtype.type(tree["value"])
    raise EntryError(f"{where}: not a stored value ({json.dumps(tree)[:60]}); expected a number, string, "
                     "list or one of the tagged forms tuple, dict, numpy, array")


#: What :class:`Fields` accepts for each field type (``float`` fields take ints too, kept as ints).
_KINDS: dict[str, tuple[type, ...]] = {
    "float": (float, int), "int": (int,), "bool": (bool,), "str": (str,), "dict": (dict,), "tuple": (tuple,),
    "list": (list,), "array": (np.ndarray,),
}


class Fields:
    """A stored mapping read field by field: every read checks the type and names the field if it is wrong.

    ``Fields(data, "result.verdict").get("limits", "str")``; :meth:`close` refuses fields nobody read.
    """

    def __init__(self, data: Any, where: str) -> None:
        if type(data) is not dict:
            raise EntryError(f"{where}: expected a mapping, got {type(data).__name__}")
        self._data, self._where, self._read = data, where, set()

    def get(self, name: str, kind: str, *, optional: bool = False) -> Any:
        """Field ``name``, one of :data:`_KINDS` (``optional``: ``None`` allowed)."""
        self._read.add(name)
        if name not in self._data:
            raise EntryError(f"{self._where}.{name}: missing")
        value = self._data[name]
        if value is None and optional:
            return None
        types = _KINDS[kind]
        if not isinstance(value, types) or (kind in ("float", "int") and isinstance(value, bool)):
            raise EntryError(f"{self._where}.{name}: expected {kind}, got {type(value).__name__}")
        return value

    def sub(self, name: str) -> Fields:
        """Field ``name`` as :class:`Fields` of its own."""
        return Fields(self.get(name, "dict"), f"{self._where}.{name}")

    def records(self, name: str, cls: type) -> tuple[Any, ...]:
        """Field ``name``, a tuple of flat records of type ``cls`` (:func:`record`)."""
        items = self.get(name, "tuple")
        return tuple(record(cls, v, f"{self._where}.{name}[{i}]") for i, v in enumerate(items))

    def floats(self, name: str) -> dict[str, float]:
        """Field ``name``, a mapping of names to numbers."""
        value = self.get(name, "dict")
        if not all(isinstance(v, float | int) and not isinstance(v, bool) for v in value.values()):
            raise EntryError(f"{self._where}.{name}: expected numbers only")
        return value

    def close(self) -> None:
        """Refuse a field no :meth:`get` read (an entry of another layout)."""
        extra = sorted(set(self._data) - self._read)
        if extra:
            raise EntryError(f"{self._where}: unknown field(s) {extra}")


def record(cls: type, data: Any, where: str) -> Any:
    """A flat frozen dataclass (fields of :data:`_KINDS`' scalar types or ``tuple[str | float, ...]``)
    from the mapping of its fields, every field type-checked."""
    fields = Fields(data, where)
    values = {}
    for f in dataclasses.fields(cls):
        kind = str(f.type).partition("[")[0]
        values[f.name] = fields.get(f.name, kind)
        if kind == "tuple":
            inner = str(f.type)[len("tuple["):].partition(",")[0]
            if not all(isinstance(v, _KINDS[inner]) and not isinstance(v, bool) for v in values[f.name]):
                raise EntryError(f"{where}.{f.name}: expected a tuple of {inner}")
    fields.close()
    return cls(**values)


def record_data(obj: Any) -> dict[str, Any]:
    """The fields of a flat dataclass by name (the inverse of :func:`record`)."""
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}


@dataclasses.dataclass(frozen=True, kw_only=True)
class ResultCodec:
    """How one kind of task result is kept: ``encode(result)`` gives plain values (:func:`pack`'s types),
    ``decode(value, args)`` builds the result again from them and the task's arguments (e.g. the problem it
    optimised), checking every field (:class:`Fields`; raises :class:`EntryError`)."""

    kind: str
    encode: Callable[[Any], Any]
    decode: Callable[[Any, tuple[Any, ...]], Any]


def _same(value: Any, _: tuple[Any, ...] = ()) -> Any:
    return value


#: Results that are plain values already (a sweep chunk's columns, a number, a tuple).
PLAIN = ResultCodec(kind="plain", encode=_same, decode=_same)


# ----------------------------------------------------------------------------------------------- files
def _referenced(tree: Any) -> set[str]:  # noqa: ANN401 - a packed result
    """The array names a packed result refers to (``{"array": name}``), found without recursion."""
    out, todo = set(), [tree]
    while todo:
        item = todo.pop()
        if type(item) is dict:
            if set(item) == {"array", "dtype", "shape"} and type(item["array"]) is str:
                out.add(item["array"])
            else:
                todo.extend(item.values())
        elif type(item) is list:
            todo.extend(item)
    return out


def _arrays(z: Any, tree: Any) -> dict[str, np.ndarray]:  # noqa: ANN401 - an open NpzFile, a packed result
    """The arrays ``tree`` refers to (numbers or booleans); a member it does not refer to, or one it refers to
    that is missing, makes the entry damaged (nothing unused is decompressed). :func:`unpack` checks each
    against the dtype and shape the entry records for it."""
    members = set(z.files) - set(_MEMBERS)
    wanted = _referenced(tree)
    if members - wanted or wanted - members:
        raise EntryError(f"arrays: unknown member(s) {sorted(members - wanted)}, missing "
                         f"{sorted(wanted - members)}")
    out = {}
    for name in sorted(wanted):
        a = archive_array(z, name)
        if a.dtype.kind not in "biuf":
            raise EntryError(f"array {name}: dtype {a.dtype}, expected numbers or booleans")
        out[name] = a
    return out


def _json_array(obj: Any) -> np.ndarray:
    return np.frombuffer(json.dumps(obj).encode("utf-8"), dtype=np.uint8)


def _read_header(path: Path) -> dict[str, Any]:
    """The checked header of an entry (raises on anything else: unreadable, not an archive, other format)."""
    with open_archive(path, what="task-store entry") as z:
        return _checked_header(z)


def _checked_header(z: Any) -> dict[str, Any]:  # noqa: ANN401 - an open NpzFile
    """The header member of the open entry ``z``, checked (raises on another format or a missing field)."""
    header = archive_json(z, "header")
    h = Fields(header, "header")
    if h.get("format", "str") != FORMAT or h.get("layout", "int") != LAYOUT:
        raise EntryError(f"not a {FORMAT} entry of layout {LAYOUT}")
    for name in ("key", "kind", "mjleg", "code"):
        h.get(name, "str")
    h.get("inputs", "str", optional=True)
    h.close()
    return header


def _producer(header: Mapping[str, Any]) -> CodeIdentity:
    return CodeIdentity(version=header["mjleg"], digest=header["code"])


def _reason(exc: Exception) -> str:
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return f"{type(exc).__name__}: {text}" if not isinstance(exc, EntryError) else text


class TaskStore:
    """Finished tasks' results, one data-only file per task key (``<folder>/<key>.npz``), each written
    atomically, with the code that wrote it.

    Args:
        folder: the store's folder (created by the first :meth:`save`).
        fresh: a run that does not resume may discard the finished entries the folder holds
            (:meth:`begin`; without it such a run is refused).
        reuse_stale: a resumed run may reuse entries written by other code (another version or code
            digest); they are counted in :meth:`provenance`.
    """

    def __init__(self, folder: str | Path, *, fresh: bool = False, reuse_stale: bool = False) -> None:
        self.folder = Path(folder)
        self.fresh, self.reuse_stale = fresh, reuse_stale
        self._begun = False
        self._skip: set[str] = set()  # keys the resume scan found damaged (warned once)
        self._stale: Counter[CodeIdentity] = Counter()  # entries of other code loaded (reuse_stale)

    def path(self, key: str) -> Path:
        return self.folder / f"{key}.npz"

    def keys(self) -> set[str]:
        """Keys of the entry files (not opened)."""
        if not self.folder.is_dir():
            return set()
        return {p.name.removesuffix(".npz") for p in self.folder.glob("*.npz")}

    def _scan(self) -> tuple[dict[Path, dict[str, Any]], dict[Path, str], list[Path]]:
        """``(entries, damaged, legacy)``: the readable entries' headers, the reason of each entry file that
        is not one, and the legacy pickled entries (never opened)."""
        entries: dict[Path, dict[str, Any]] = {}
        damaged: dict[Path, str] = {}
        if not self.folder.is_dir():
            return entries, damaged, []
        for p in sorted(self.folder.glob("*.npz")):
            try:
                entries[p] = _read_header(p)
            except Exception as exc:  # noqa: BLE001 - whatever a file holds, it is only not an entry
                damaged[p] = _reason(exc)
        legacy = sorted(p for p in self.folder.glob("*.pkl") if _LEGACY.match(p.name))
        return entries, damaged, legacy

    def begin(self, *, resume: bool) -> None:
        """Start a run on this store (the front doors call it before any task; a later call on the same
        store does nothing, so the parts of one run, a study and its sensitivity variants, share it).

        ``resume``: warn of the entries that will not be used (an old format, damaged) and refuse entries
        of other code unless ``reuse_stale``. Otherwise refuse a folder holding finished entries unless
        ``fresh``, which removes them (mjleg's own entry files only: other files are left alone).

        Raises:
            StoreError: entries of other code on resume; finished entries without resume nor fresh.
        """
        if self._begun:
            return
        self._begun = True
        entries, damaged, legacy = self._scan()
        if resume:
            self._check_resume(entries, damaged, legacy)
            return
        finished = [*entries, *legacy]
        if finished and not self.fresh:
            newest = max(p.stat().st_mtime for p in finished)
            when = datetime.datetime.fromtimestamp(newest).strftime("%Y-%m-%d %H:%M")
            raise StoreError(
                f"{self.folder} holds {len(finished)} finished task result(s) of an earlier run (newest "
                f"{when}); add --resume to reuse them, or --fresh to discard them (only mjleg's own "
                "entries are removed)")
        for p in finished:
            p.unlink()
        if finished:
            log.info("%s: --fresh: removed %d finished task result(s)", self.folder, len(finished))

    def _check_resume(self, entries: Mapping[Path, Mapping[str, Any]], damaged: Mapping[Path, str],
                      legacy: list[Path]) -> None:
        if legacy:
            n = len(legacy)
            log.warning("%s: %s in an old format (*.pkl, never opened) %s ignored; %s will be recomputed "
                        "(the files are left in place)", self.folder, f"{n} entr{'y' if n == 1 else 'ies'}",
                        "is" if n == 1 else "are", "it" if n == 1 else "they")
        for p, reason in damaged.items():
            log.warning("%s: not a usable task result (%s); the task runs again", p, reason)
            self._skip.add(p.name.removesuffix(".npz"))
        today = code_identity()
        stale = Counter(_producer(h) for h in entries.values() if _producer(h) != today)
        if not stale:
            return
        found = "; ".join(f"{n} by {who.describe()}" for who, n in stale.most_common())
        if not self.reuse_stale:
            raise other_code_error(str(self.folder), f"{sum(stale.values())} stored task result(s)", found,
                                   redo="rerun with --fresh instead of --resume to recompute them")
        log.warning("%s: --reuse-stale: reusing results written by other code (%s); this is %s",
                    self.folder, found, today.describe())

    def load(self, key: str, codec: ResultCodec = PLAIN, args: tuple[Any, ...] = ()) -> tuple[bool, Any]:
        """``(True, result)`` if ``key`` holds a usable entry of ``codec``'s kind, else ``(False, None)``
        (a damaged entry or one of other code, unless ``reuse_stale``, is a warning naming the file)."""
        p = self.path(key)
        if key in self._skip or not os.path.lexists(p):
            return False, None
        try:
            with open_archive(p, what="task-store entry") as z:
                header = _checked_header(z)
                if header["key"] != key or header["kind"] != codec.kind:
                    raise EntryError(f"holds {header['kind']!r} result {header['key']!r}, expected "
                                     f"{codec.kind!r} result {key!r}")
                who = _producer(header)
                if who != code_identity() and not self.reuse_stale:
                    log.warning("%s: written by %s, this is %s; the task runs again", p, who.describe(),
                                code_identity().describe())
                    return False, None
                tree = archive_json(z, "result")
                arrays = _arrays(z, tree)
            value = codec.decode(unpack(tree, arrays), args)
        except Exception as exc:  # noqa: BLE001 - a damaged or foreign entry is a task to redo, never a crash
            log.warning("%s: not a usable task result (%s); the task runs again", p, _reason(exc))
            return False, None
        if who != code_identity():
            self._stale[who] += 1
        return True, value

    def save(self, key: str, result: Any, codec: ResultCodec = PLAIN) -> Path:
        """Write ``result`` as ``key``'s entry (atomically)."""
        me = code_identity()
        found = _INPUTS.search(key)
        header = {"format": FORMAT, "layout": LAYOUT, "key": key, "kind": codec.kind, "mjleg": me.version,
                  "code": me.digest, "inputs": found.group(1) if found else None}
        arrays: dict[str, np.ndarray] = {}
        tree = pack(codec.encode(result), arrays)
        buf = io.BytesIO()
        np.savez(buf, header=_json_array(header), result=_json_array(tree), **arrays)
        path = self.path(key)
        if path.is_symlink():  # a link planted in the store is replaced, never written through
            path.unlink()
        return atomic_write_bytes(path, buf.getvalue())

    def provenance(self) -> dict[str, Any]:
        """``{"reused_stale_results": [...]}`` when entries of other code were loaded (``reuse_stale``), with
        each producer's version, code digest and count; else ``{}``."""
        if not self._stale:
            return {}
        return {"reused_stale_results": [
            {"folder": str(self.folder), "mjleg": who.version, "code": who.digest, "results": n}
            for who, n in self._stale.most_common()]}
