"""Every file mjleg reads back is untrusted input: each stored kind (task-store entry, PSO and NSGA-II
checkpoint, result JSON and CSV used as a design) is damaged in each way a careless or hostile hand could
damage it, then read through ``--resume`` or ``--config``. The exit code is 0 (the damaged entry recomputed,
the same answer as the clean run) or 2 (refused, naming the file), never 3; nothing outside the output folder
changes; no message advises ``allow_pickle``."""

from __future__ import annotations

import hashlib
import io
import json
import os
import shutil
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from mjleg.cli import main
from mjleg.reading import MAX_MEMBER_BYTES

TINY = ["--workers", "1", "--no-progress"]
SWEEP = ["sweep", "--joint", "ankle", "--actuator", "sea", "--bound", "reduction=300:600", "--grid", "2",
         "--chunk", "1", *TINY]
OPTIMIZE = ["optimize", "--joint", "ankle", "--actuator", "lps", "--swarm", "4", "--iterations", "2", *TINY]
PARETO = ["pareto", "--joint", "ankle", "--actuator", "lps", "--population", "4", "--generations", "2", *TINY]


# ----------------------------------------------------------------------------------- archive mutations
def _members(path: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as zf:
        return {n: zf.read(n) for n in zf.namelist()}


def _write(path: Path, members: dict[str, bytes]) -> None:
    path.unlink()
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)


def _npy(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a)
    return buf.getvalue()


def _arrays(members: dict[str, bytes]) -> dict[str, np.ndarray]:
    return {n: np.load(io.BytesIO(b)) for n, b in members.items()}


def truncate(path: Path, outside: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 3])


def symlink(path: Path, outside: Path) -> None:
    shutil.copy(path, outside / "planted.npz")
    path.unlink()
    path.symlink_to(outside / "planted.npz")


def dtype_change(path: Path, outside: Path) -> None:
    m = _members(path)
    name = next(n for n, a in _arrays(m).items() if a.dtype == np.float64)
    m[name] = _npy(_arrays(m)[name].astype(np.float32))
    _write(path, m)


def dropped_field(path: Path, outside: Path) -> None:
    m = _members(path)
    name = next(n for n, a in _arrays(m).items() if a.dtype == np.float64)
    del m[name]
    _write(path, m)


def extra_member(path: Path, outside: Path) -> None:
    m = _members(path)
    m["extra.npy"] = _npy(np.zeros(3))
    _write(path, m)


def compressed_bomb(path: Path, outside: Path) -> None:
    m = _members(path)
    _write(path, m)
    zeros = b"\0" * 2**20
    with zipfile.ZipFile(path, "a", compression=zipfile.ZIP_DEFLATED) as zf, \
            zf.open("bomb.npy", "w", force_zip64=True) as fh:
        for _ in range(MAX_MEMBER_BYTES // len(zeros) + 8):
            fh.write(zeros)


def wrong_key(path: Path, outside: Path) -> None:
    m = _members(path)
    header = json.loads(np.load(io.BytesIO(m["header.npy"])).tobytes())
    for k in ("key", "fingerprint"):
        if k in header:
            header[k] = "someone-else"
    m["header.npy"] = _npy(np.frombuffer(json.dumps(header).encode(), dtype=np.uint8))
    _write(path, m)


def text_in_numbers(path: Path, outside: Path) -> None:
    m = _members(path)
    name = next(n for n, a in _arrays(m).items() if a.dtype == np.float64)
    m[name] = _npy(np.array(["abc"] * _arrays(m)[name].size))
    _write(path, m)


def pickled(path: Path, outside: Path) -> None:
    m = _members(path)
    name = next(n for n, a in _arrays(m).items() if a.dtype == np.float64)
    buf = io.BytesIO()
    np.save(buf, np.array([object()] * 2, dtype=object), allow_pickle=True)
    m[name] = buf.getvalue()
    _write(path, m)


ARCHIVE_MUTATIONS: dict[str, Callable[[Path, Path], None]] = {
    f.__name__: f for f in (truncate, symlink, dtype_change, dropped_field, extra_member, compressed_bomb,
                            wrong_key, text_in_numbers, pickled)}


def _tree_digest(folder: Path, skip: Path) -> dict[str, str]:
    """SHA-256 of every file under ``folder`` outside ``skip`` (links by their target name)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if skip in p.parents or p == skip or p.is_dir():
            continue
        out[str(p)] = (f"-> {os.readlink(p)}" if p.is_symlink()
                       else hashlib.sha256(p.read_bytes()).hexdigest())
    return out


def _run(argv: list[str], capsys: pytest.CaptureFixture) -> tuple[int, str]:
    code = main(argv)
    err = capsys.readouterr().err
    assert code in (0, 1, 2), (argv, err)  # 1: an optimisation that found nothing feasible
    assert "allow_pickle" not in err and "Traceback" not in err
    return code, err


# ------------------------------------------------------------------------------------------- the store
@pytest.mark.parametrize("mutation", list(ARCHIVE_MUTATIONS))
def test_a_damaged_store_entry_is_recomputed(mutation, tmp_path, capsys, caplog):
    out, outside = tmp_path / "out", tmp_path / "outside"
    outside.mkdir()
    (outside / "keep.txt").write_text("not mjleg's")
    assert main([*SWEEP, "--out", str(out)]) == 0
    clean = (out / "sweep.csv").read_bytes()
    entry = sorted((out / "tasks").glob("*.npz"))[0]
    ARCHIVE_MUTATIONS[mutation](entry, outside)
    before = _tree_digest(tmp_path, out)
    code, err = _run([*SWEEP, "--out", str(out), "--resume"], capsys)
    assert code == 0, err
    assert entry.name in err + caplog.text  # the damaged entry is named (a warning)
    assert "allow_pickle" not in caplog.text
    assert (out / "sweep.csv").read_bytes() == clean  # recomputed: the clean answer
    assert not entry.is_symlink()
    assert _tree_digest(tmp_path, out) == before  # nothing outside the output folder changed


# --------------------------------------------------------------------------------------- checkpoints
@pytest.mark.parametrize("mutation", list(ARCHIVE_MUTATIONS))
@pytest.mark.parametrize("command", ["optimize", "pareto"])
def test_a_damaged_checkpoint_is_refused_and_fresh_replaces_it(command, mutation, tmp_path, capsys):
    argv = OPTIMIZE if command == "optimize" else PARETO
    out, outside = tmp_path / "out" / "r.json", tmp_path / "outside"
    outside.mkdir()
    out.parent.mkdir()
    assert main([*argv, "--out", str(out)]) in (0, 1)
    ckpt = next(out.parent.glob("*.ckpt.npz"))
    ARCHIVE_MUTATIONS[mutation](ckpt, outside)
    before = _tree_digest(tmp_path, out.parent)
    code, err = _run([*argv, "--out", str(out), "--resume"], capsys)
    if code == 2:
        assert str(ckpt) in err and "--fresh" in err, err
    code, err = _run([*argv, "--out", str(out), "--fresh"], capsys)
    assert code in (0, 1), err
    assert _tree_digest(tmp_path, out.parent) == before


# ------------------------------------------------------------------------------ results used as designs
def _edit_json(edit: Callable[[dict], None]) -> Callable[[Path], None]:
    def apply(path: Path) -> None:
        data = json.loads(path.read_text())
        edit(data)
        path.write_text(json.dumps(data))
    return apply


def _csv_cell(column: str, value: str) -> Callable[[Path], None]:
    def apply(path: Path) -> None:
        lines = path.read_text().splitlines()
        header = lines[0].split(",")
        cells = lines[2].split(",")
        cells[header.index(column)] = value
        lines[2] = ",".join(cells)
        path.write_text("\n".join(lines) + "\n")
    return apply


def _drop_csv_column(column: str) -> Callable[[Path], None]:
    def apply(path: Path) -> None:
        rows = [line.split(",") for line in path.read_text().splitlines()]
        i = rows[0].index(column)
        path.write_text("\n".join(",".join(r[:i] + r[i + 1:]) for r in rows) + "\n")
    return apply


RESULT_MUTATIONS: dict[str, tuple[str, Callable[[Path], None]]] = {
    "replay: truncated": ("replay.json", lambda p: p.write_text(p.read_text()[:200])),
    "replay: text in a number": ("replay.json", _edit_json(
        lambda d: d["configuration"]["ankle"].update(series_stiffness="abc"))),
    "replay: dropped configuration": ("replay.json", _edit_json(lambda d: d.pop("configuration"))),
    "replay: deep nesting": ("replay.json", lambda p: p.write_text("[" * 5000 + "]" * 5000)),
    "optimize: null design field": ("opt.json", _edit_json(
        lambda d: d["design"]["ankle"].update(reduction=None))),
    "optimize: wrong key": ("opt.json", _edit_json(lambda d: d.update(desing=d.pop("design")))),
    "sweep: text in a cell": ("sweep/sweep.csv#row=1", _csv_cell("reduction", "abc")),
    "sweep: dropped column": ("sweep/sweep.csv#row=1", _drop_csv_column("reduction")),
    "sweep: infinite cell": ("sweep/sweep.csv#row=1", _csv_cell("reduction", "inf")),
}


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("results")
    assert main(["replay", "--json", str(d / "replay.json"), "--no-fallback"]) == 0
    assert main([*OPTIMIZE, "--out", str(d / "opt.json")]) in (0, 1)
    assert main([*SWEEP, "--out", str(d / "sweep")]) == 0
    return d


@pytest.mark.parametrize("case", list(RESULT_MUTATIONS))
def test_a_damaged_result_used_as_a_design_is_refused_naming_it(case, results, tmp_path, capsys):
    target, mutate = RESULT_MUTATIONS[case]
    work = tmp_path / "r"
    shutil.copytree(results, work)
    name, _, selector = target.partition("#")
    mutate(work / name)
    given = str(work / name) + (f"#{selector}" if selector else "")
    before = _tree_digest(tmp_path, tmp_path / "none")
    for argv in (["replay", given, "--no-fallback"], ["replay", "--config", given, "--no-fallback"]):
        code, err = _run(argv, capsys)
        assert code == 2, (case, err)
        assert str(work / name).split("/")[-1] in err, err
    assert _tree_digest(tmp_path, tmp_path / "none") == before


# ------------------------------------------------------------------------------------------ code identity
MODELS = sorted(p.name for p in (Path(__file__).resolve().parents[1] / "models").glob("*.xml"))


@pytest.mark.parametrize("model", MODELS)
def test_editing_any_model_file_changes_the_code_digest(model, tmp_path):
    """A copy of the package and its models: one comment more in ``models/<model>`` moves the digest."""
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    for name in ("mjleg", "models", "viz"):
        shutil.copytree(root / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))

    def digest() -> str:
        code = "from mjleg.identity import code_identity; print(code_identity().digest)"
        return subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                              env={**os.environ, "PYTHONPATH": str(tmp_path)}, check=True).stdout.strip()

    before = digest()
    path = tmp_path / "models" / model
    path.write_text(path.read_text(encoding="utf-8") + "<!-- an edit -->\n", encoding="utf-8")
    assert digest() != before


# ------------------------------------------------------------------------------------------------ compare
def test_compare_names_the_assumptions_two_results_differ_in(results, tmp_path, capsys):
    other = tmp_path / "other.json"
    assert main(["replay", "--json", str(other), "--no-fallback", "--timestep", "0.002", "--period", "1.2",
                 "--motor-data", "datasheet", "--limits", "strict"]) == 0
    capsys.readouterr()
    assert main(["compare", str(results / "replay.json"), str(other)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[2].startswith("NOT LIKE FOR LIKE")
    said = "\n".join(lines[3:8])
    for words in ("gait: period_s", "timestep: 0.001 (A) vs 0.002 (B)",
                  "motor data: table1 (A) vs datasheet (B)", "limit set: paper (A) vs strict (B)"):
        assert words in said, said
    assert main(["compare", str(results / "replay.json"), str(results / "replay.json")]) == 0
    assert "NOT LIKE FOR LIKE" not in capsys.readouterr().out
