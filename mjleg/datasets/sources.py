"""Gait sources: a stride CSV path, or a dataset path with a ``#key=value&key=value`` selector.

:func:`dataset_source` tells them apart (a ``.parquet`` file is LocoHub's layout, a folder with a selector, or
one that looks like a Camargo subject folder, is Camargo's); :func:`open_gait_source` gives what
:func:`mjleg.sim.gait.load_gait` reads (a path, or a dataset's mean stride as a
:class:`~mjleg.sim.gait_format.StrideTable`); :func:`resolve_source` makes the path part absolute (the
selector kept), :func:`source_label` names a source in a gait set and :func:`source_file` is the file or
folder it reads (for the restore checks and the input digests).
"""

from __future__ import annotations

from pathlib import Path

from mjleg.datasets.selection import LAYOUTS, DatasetSource, parse_selector
from mjleg.errors import GaitError
from mjleg.sim.gait_format import StrideTable

__all__ = ["DatasetSource", "LAYOUTS", "dataset_source", "open_gait_source", "resolve_source", "source_file",
           "source_label"]

def _looks_like_camargo(folder: Path) -> bool:
    """A subject folder of Camargo et al. (2021): ``SESSION/MODE/ik`` below it, or ``SubjectInfo.mat`` in its
    parent."""
    return (folder.parent / "SubjectInfo.mat").is_file() or any(folder.glob("*/*/ik"))


def dataset_source(text: str | Path) -> DatasetSource | None:
    """The dataset a gait source names, or ``None`` for a stride CSV (or a folder of them).

    A name that exists as given is a path (even with a ``#``); else ``PATH#SELECTOR``. A ``.parquet`` path is
    LocoHub's layout (with or without a selector: the reader lists the tasks), a folder with a selector or a
    Camargo-looking folder is Camargo's.

    Raises:
        GaitError: a selector on a path that is neither (a CSV takes none), or a malformed selector.
    """
    raw = str(text)
    path_text, sep, selector = raw.partition("#")
    if Path(raw).exists() or not sep:
        path_text, selector = raw, ""
    path = Path(path_text)
    pairs = parse_selector(selector, path) if selector else ()
    if path.suffix.lower() == ".parquet":
        return DatasetSource(path=path, layout="locohub", selection=pairs)
    if path.is_dir() and (pairs or _looks_like_camargo(path)):
        return DatasetSource(path=path, layout="camargo", selection=pairs)
    if pairs:
        raise GaitError(f"{raw}: a #selector goes after a LocoHub .parquet file or a Camargo subject folder; "
                        f"{path} is neither" + ("" if path.exists() else " (it does not exist)"))
    return None


def open_gait_source(text: str | Path | None) -> str | Path | StrideTable | None:
    """What :func:`mjleg.sim.gait.load_gait` reads for a gait source: ``None`` (the embedded stride), the CSV
    path as given, or a dataset's mean stride.

    Raises:
        GaitError: the dataset cannot be read or the selection is empty or malformed (one line naming the
            file, the column or key and what is allowed).
    """
    if text is None:
        return None
    source = dataset_source(text)
    if source is None:
        return text
    if source.layout == "locohub":
        from mjleg.datasets.locohub import read_locohub

        return read_locohub(source)
    from mjleg.datasets.camargo import read_camargo

    return read_camargo(source)


def resolve_source(text: str | Path, base_dir: Path | None = None) -> str:
    """``text`` with its path part made absolute (relative to ``base_dir``, default the working folder) and
    its selector kept (the path need not exist yet: it is read later)."""
    base = base_dir or Path.cwd()
    raw = str(text)
    whole = Path(raw) if Path(raw).is_absolute() else base / raw
    path_text, sep, selector = raw.partition("#")
    if whole.exists() or not sep:
        return str(whole.resolve())
    path = Path(path_text)
    return f"{(path if path.is_absolute() else base / path).resolve()}#{selector}"


def source_file(text: str | Path) -> Path:
    """The file or folder a gait source reads (the path without its selector)."""
    source = dataset_source(text)
    return Path(text) if source is None else source.path


def source_label(text: str | Path) -> str:
    """A short name for a gait source in a gait set: a CSV's stem; a dataset's stem and selector values
    (``gtech_2021_phase:stair_ascent,AB06``)."""
    source = dataset_source(text)
    if source is None:
        return Path(text).stem
    return f"{source.path.stem}:{','.join(v for _, v in source.selection)}" if source.selection \
        else source.path.stem
