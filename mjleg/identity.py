"""Which code this is: mjleg's version and a digest of the files that make up the program.

The version alone cannot tell two builds apart (it changes at releases only), so every stored result and
``mjleg --version`` also carry :func:`code_identity`'s digest: SHA-256 over the package's Python files, its
data files (``mjleg/data``) and the MuJoCo models (every ``models/*.xml``: the leg, the units and the
actuation they share), each under its path inside the package, so a source checkout and the wheel built from
it have the same digest. It is computed once per process.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
from collections.abc import Iterator
from pathlib import Path

from mjleg import __version__
from mjleg.errors import StoreError

__all__ = ["CodeIdentity", "code_identity", "other_code_error", "runtime_identity", "describe_runtime"]

#: Characters of the digest shown to people (``--version``, messages); files keep the whole digest.
SHORT = 12


@dataclasses.dataclass(frozen=True, kw_only=True)
class CodeIdentity:
    """The program that produced a result.

    Attributes:
        version: mjleg's version (``mjleg.__version__``).
        digest: SHA-256 (hex, 64 characters) of the package's code, data and model files.
    """

    version: str
    digest: str

    @property
    def short(self) -> str:
        """The digest's first :data:`SHORT` characters."""
        return self.digest[:SHORT]

    def describe(self) -> str:
        """``mjleg 0.2.0 (code 1a2b3c4d5e6f)``."""
        return f"mjleg {self.version} (code {self.short})"


def _program_files(package: Path) -> Iterator[tuple[str, Path]]:
    """``(name, path)`` of every file the digest covers, ``name`` as inside the wheel."""
    for path in package.rglob("*.py"):
        rel = path.relative_to(package)
        if rel.parts[0] not in ("viz", "_models"):  # the viewer draws results, it does not make them
            yield f"mjleg/{rel.as_posix()}", path
    for path in (package / "data").iterdir():
        if path.is_file():
            yield f"mjleg/data/{path.name}", path
    checkout, wheel = package.parent / "models", package / "_models"
    models = checkout if (checkout / "leg.xml").is_file() else wheel
    if models.is_dir():
        for path in models.glob("*.xml"):
            yield f"models/{path.name}", path


@functools.cache
def code_identity() -> CodeIdentity:
    """This process's :class:`CodeIdentity` (computed on the first call, a few milliseconds)."""
    h = hashlib.sha256()
    for name, path in sorted(_program_files(Path(__file__).resolve().parent)):
        data = path.read_bytes()
        h.update(f"{name}\0{len(data)}\0".encode())
        h.update(data)
    return CodeIdentity(version=__version__, digest=h.hexdigest())


def other_code_error(where: str, what: str, found: str, *, redo: str) -> StoreError:
    """The refusal of ``--resume`` on ``what`` in ``where`` written by other code (``found``: by whom), with
    the two ways on: ``redo`` (e.g. "rerun with --fresh instead of --resume to recompute them") or
    ``--reuse-stale``."""
    today = code_identity().describe()
    return StoreError(f"{where}: {what} written by other code ({found}); this is {today}. "
                      f"{redo[0].upper()}{redo[1:]}, or add --reuse-stale to reuse the stored work anyway "
                      "(recorded in the result files)")


def runtime_identity() -> dict[str, str]:
    """What makes this process's numbers: mjleg's version and code digest, and the MuJoCo and NumPy
    versions (compared between a Dask client and its workers)."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"mjleg": __version__, "code": code_identity().digest}
    for name in ("mujoco", "numpy"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:  # pragma: no cover - core dependencies
            out[name] = "absent"
    return out


def describe_runtime(identity: dict[str, str]) -> str:
    """``mjleg 0.2.0 (code 1a2b3c4d5e6f), mujoco 3.3.0, numpy 2.2.0`` of :func:`runtime_identity`."""
    code = str(identity.get("code", "?"))[:SHORT]
    return (f"mjleg {identity.get('mjleg', '?')} (code {code}), mujoco {identity.get('mujoco', '?')}, "
            f"numpy {identity.get('numpy', '?')}")
