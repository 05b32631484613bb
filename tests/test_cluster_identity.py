"""Workers run the client's code, or the run stops: a real ``dask scheduler`` and ``dask worker`` on
127.0.0.1, started with Dask's own command line."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")
pytest.importorskip("pyarrow")

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ["sweep", "--joint", "ankle", "--actuator", "sea", "--bound", "reduction=300:600", "--grid", "2",
         "--chunk", "1", "--no-progress"]


def _mjleg(*argv: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mjleg", *argv], capture_output=True, text=True, cwd=cwd,
                          timeout=300, check=False)


def _wait_for_workers(scheduler_file: Path, n: int) -> None:
    for _ in range(120):
        if scheduler_file.is_file():
            try:
                with distributed.Client(scheduler_file=str(scheduler_file), timeout="5s") as client:
                    client.wait_for_workers(n, timeout=60)
                    return
            except (OSError, TimeoutError, ValueError):
                pass
        time.sleep(0.5)
    raise TimeoutError(f"{n} Dask worker(s) did not start")


@pytest.fixture
def cluster(tmp_path) -> Iterator[tuple[Path, list[subprocess.Popen]]]:
    """A ``dask scheduler`` on 127.0.0.1 (its scheduler file) and the worker processes started on it."""
    file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                               "--port", "0", "--no-dashboard", "--scheduler-file", str(file)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    yield file, procs
    for p in reversed(procs):
        p.terminate()
    for p in procs:
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()


def _worker(file: Path, *, env: dict[str, str] | None = None, cwd: Path | None = None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", "--scheduler-file",
                             str(file), "--nworkers", "1", "--nthreads", "1", "--no-dashboard",
                             "--host", "127.0.0.1"], env=env, cwd=cwd,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _other_checkout(tmp_path: Path) -> Path:
    """A copy of this mjleg (package and models) whose code differs by one comment."""
    copy = tmp_path / "other"
    shutil.copytree(ROOT / "mjleg", copy / "mjleg", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "models", copy / "models")
    shutil.copytree(ROOT / "viz", copy / "viz", ignore=shutil.ignore_patterns("__pycache__"))
    init = copy / "mjleg" / "errors.py"
    init.write_text(init.read_text(encoding="utf-8") + "# one comment more\n", encoding="utf-8")
    return copy


def test_matching_workers_give_the_local_pools_csv_and_other_code_is_refused(cluster, tmp_path):
    file, procs = cluster
    procs.append(_worker(file))
    _wait_for_workers(file, 1)
    address = json.loads(file.read_text())["address"]
    local, dask = tmp_path / "local", tmp_path / "dask"
    assert _mjleg(*SWEEP, "--workers", "2", "--out", str(local), cwd=tmp_path).returncode == 0
    run = _mjleg(*SWEEP, "--scheduler", address, "--out", str(dask), cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert (local / "sweep.csv").read_bytes() == (dask / "sweep.csv").read_bytes()

    env = {**os.environ, "PYTHONPATH": str(_other_checkout(tmp_path))}
    procs.append(_worker(file, env=env, cwd=tmp_path))
    _wait_for_workers(file, 2)
    with distributed.Client(address, timeout="10s") as client:
        versions = client.run(lambda: __import__("mjleg").__file__)
    other = [addr for addr, where in versions.items() if where.startswith(str(tmp_path / "other"))]
    assert len(other) == 1, versions
    refused = tmp_path / "refused"
    run = _mjleg(*SWEEP, "--scheduler", address, "--out", str(refused), cwd=tmp_path)
    assert run.returncode == 2, run.stderr
    assert "run other code than this client" in run.stderr and other[0] in run.stderr
    assert "Traceback" not in run.stderr
    stored = list((refused / "tasks").glob("*.npz")) if (refused / "tasks").is_dir() else []
    assert stored == []  # refused before any task result was stored
    assert not (refused / "sweep.csv").exists()
