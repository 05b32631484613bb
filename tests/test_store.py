"""The task store and the checkpoints hold data, never code: a pickled entry is never opened, an entry of
other code is refused on ``--resume`` (``--reuse-stale`` reuses it), a run that does not resume never
deletes finished work (``--fresh`` removes mjleg's own entries only), a damaged entry is named and rerun, and
a stored result reads back bit for bit.

Kept small: one knee-only quick study (two optimisations of two particles, one iteration, no supply) is run
once and copied into each test.
"""

from __future__ import annotations

import dataclasses
import io
import json
import logging
import os
import pickle
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from mjleg import __version__
from mjleg.cli import main
from mjleg.errors import StoreError
from mjleg.identity import code_identity
from mjleg.optimise.seeds import SEED_RUN, _seed_task
from mjleg.optimise.swarm import PSOSettings, run_pso
from mjleg.runs.task_store import EntryError, TaskStore, pack, unpack
from mjleg.sim.gait import default_gait, load_gait
from mjleg.study.runner import cases_for, quick_settings
from mjleg.study.tasks import STUDY_CASE, run_task, study_tasks

ROOT = Path(__file__).resolve().parents[1]
TABLES = ("table3_knee.md", "table3_knee.csv", "feasibility.csv")
STUDY = ["study", "--quick", "--seeds", "1", "--compare-limits", "none", "--motor", "EC30-4p", "--swarm", "2",
         "--iterations", "1", "--workers", "1", "--no-progress"]


def knee_gait(folder: Path) -> Path:
    """The embedded stride's knee columns only (a one-joint study: two optimisations, no supply)."""
    sys.path.insert(0, str(Path(__file__).parent))
    from test_one_joint import one_joint_file

    return one_joint_file(folder, "knee")


#: The gait file of every study here (its path is part of the inputs the task keys digest).
GAIT: list[Path] = []


def study_argv(folder: Path, *extra: str) -> list[str]:
    return [*STUDY, "--gait", str(GAIT[0]), "--out", str(folder / "out"), *extra]


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A folder with ``out/``, the finished tiny study."""
    GAIT[:] = [knee_gait(tmp_path_factory.mktemp("gait"))]
    folder = tmp_path_factory.mktemp("finished")
    assert main(study_argv(folder)) == 0
    return folder


@pytest.fixture
def run(finished, tmp_path):
    """A copy of the finished study in ``tmp_path``."""
    shutil.copytree(finished, tmp_path, dirs_exist_ok=True)
    return tmp_path


def entries(folder: Path) -> list[Path]:
    return sorted((folder / "out" / "tasks").glob("*.npz"))


def files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def rewrite(path: Path, *, header=None, result=None) -> None:
    """Rewrite an entry with its header and result JSON changed by the given functions."""
    with np.load(path) as z:
        members = {k: z[k] for k in z.files}
    for name, change in (("header", header), ("result", result)):
        if change is not None:
            data = change(json.loads(bytes(members[name]).decode()))
            members[name] = np.frombuffer(json.dumps(data).encode(), dtype=np.uint8)
    buf = io.BytesIO()
    np.savez(buf, **members)
    path.write_bytes(buf.getvalue())


class _Sentinel:
    """Unpickling this creates ``path`` (what a hostile results folder could do)."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def __reduce__(self):
        return (Path.touch, (self.path,))


# ------------------------------------------------------------------------------------------------ resume
def test_a_pickled_entry_is_never_opened(run, tmp_path):
    control = tmp_path / "control"
    pickle.loads(pickle.dumps(_Sentinel(control)))  # the planted file is live: unpickling it runs code
    assert control.exists()
    sentinel = tmp_path / "sentinel"
    first = entries(run)[0]
    planted = first.with_suffix(".pkl")  # named like the entry mjleg 0.1 wrote for this task
    planted.write_bytes(pickle.dumps({"format": 1, "mjleg": __version__, "key": first.stem,
                                      "result": _Sentinel(sentinel)}))
    first.unlink()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-m", "mjleg", *study_argv(run, "--resume")], env=env,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert not sentinel.exists()
    assert "1 entry in an old format (*.pkl, never opened) is ignored; it will be recomputed" in done.stderr
    assert planted.exists() and first.exists()  # left in place; the task ran again


def test_resume_refuses_results_of_other_code_unless_reuse_stale(run, finished, capsys):
    old = "0" * 64
    rewrite(entries(run)[0], header=lambda h: {**h, "mjleg": "0.1.0", "code": old})
    capsys.readouterr()
    assert main(study_argv(run, "--resume")) == 2
    err = capsys.readouterr().err
    assert str(run / "out" / "tasks") in err and "mjleg 0.1.0 (code 000000000000)" in err
    assert code_identity().describe() in err and "--fresh" in err and "--reuse-stale" in err
    assert main(study_argv(run, "--resume", "--reuse-stale")) == 0
    data = json.loads((run / "out" / "study.json").read_text())
    assert data["run"]["resumed_cases"] == 2
    reused = data["reused_stale_results"]
    assert [(r["mjleg"], r["code"], r["results"]) for r in reused] == [("0.1.0", old, 1)]
    for name in TABLES:
        assert (run / "out" / name).read_bytes() == (finished / "out" / name).read_bytes(), name
    assert main(study_argv(run, "--reuse-stale")) == 2  # only with --resume


def test_a_second_run_without_resume_is_refused_and_fresh_removes_only_mjleg_entries(run, capsys):
    tasks = run / "out" / "tasks"
    (tasks / "notes.txt").write_text("mine")
    np.savez(tasks / "mine.npz", x=np.arange(3))  # an archive mjleg did not write
    (tasks / "mine.pkl").write_bytes(b"not named like a task")
    before = files(run)
    capsys.readouterr()
    assert main(study_argv(run)) == 2
    err = capsys.readouterr().err
    assert re.search(r"holds 2 finished task result\(s\) of an earlier run \(newest \d{4}-\d\d-\d\d", err)
    assert "--resume" in err and "--fresh" in err
    assert files(run) == before  # nothing deleted, nothing rewritten
    assert main(study_argv(run, "--fresh", "--resume")) == 2
    assert main(study_argv(run, "--fresh")) == 0
    after = files(run)
    for name in ("notes.txt", "mine.npz", "mine.pkl"):
        assert after[f"out/tasks/{name}"] == before[f"out/tasks/{name}"]
    assert len(entries(run)) == 3  # the two entries again, and the user's archive


def _truncated(p: Path) -> None:
    p.write_bytes(p.read_bytes()[:200])


def _text(p: Path) -> None:
    p.write_text("results: none\n")


def _bare_array(p: Path) -> None:
    with p.open("wb") as fh:
        np.save(fh, np.arange(4))


def _object_array(p: Path) -> None:
    buf = io.BytesIO()
    np.savez(buf, header=np.array([{"format": "mjleg-task-store"}], dtype=object))
    p.write_bytes(buf.getvalue())


def _missing_field(p: Path) -> None:
    rewrite(p, result=lambda r: {"dict": {k: v for k, v in r["dict"].items() if k != "attempt_verdicts"}})


def _wrong_type(p: Path) -> None:
    def change(r):
        r["dict"]["result"]["dict"]["cost"] = "low"
        return r

    rewrite(p, result=change)


def _wrong_kind(p: Path) -> None:
    rewrite(p, header=lambda h: {**h, "kind": "seed-run"})


@pytest.mark.parametrize("damage", [_truncated, _text, _bare_array, _object_array, _missing_field,
                                    _wrong_type, _wrong_kind],
                         ids=["truncated", "text", "bare-array", "object-array", "missing-field",
                              "wrong-type", "wrong-kind"])
def test_a_damaged_entry_is_named_and_its_task_reruns(run, finished, damage, caplog):
    entry = entries(run)[1]
    damage(entry)
    with caplog.at_level(logging.WARNING):
        assert main(study_argv(run, "--resume")) == 0
    named = [r.getMessage() for r in caplog.records if str(entry) in r.getMessage()]
    assert len(named) == 1 and "not a usable task result" in named[0] and "\n" not in named[0]
    key = entry.name.removesuffix(".npz")
    assert TaskStore(entry.parent).load(key, STUDY_CASE, _args_of(run, key))[0]  # rewritten, usable
    data = json.loads((run / "out" / "study.json").read_text())
    assert data["run"]["resumed_cases"] == 1
    for name in TABLES:
        assert (run / "out" / name).read_bytes() == (finished / "out" / name).read_bytes(), name


def _args_of(folder: Path, key: str) -> tuple:
    """``run_task``'s arguments of the study task ``key`` of the tiny study."""
    settings = quick_settings(workers=1, motors=("EC30-4p",), swarm_size=2, iterations=1, seeds=1,
                              compare_limits=())
    (task,) = [t for t in study_tasks(settings, cases=cases_for(("knee",)))
               if key.startswith(f"{t.joint}-{t.config}-")]
    return task, load_gait(GAIT[0]), settings


# --------------------------------------------------------------------------------------------- entries
def same(a, b, where="result"):
    """``a`` and ``b`` equal field by field, of the same types, arrays bit for bit."""
    assert type(a) is type(b), where
    if dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, dict):
        assert list(a) == list(b), where
        for k in a:
            same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), where
    else:
        assert a == b or (a != a and b != b), where  # NaN is NaN


def test_stored_results_read_back_bit_for_bit(tmp_path):
    gait = default_gait()
    settings = quick_settings(workers=1, motors=("EC30-4p",), swarm_size=2, iterations=1, seeds=1,
                              compare_limits=())
    task = study_tasks(settings)[0]
    case = run_task(task, gait, settings)
    assert case.result.trace is not None
    store = TaskStore(tmp_path)
    store.save("case", case, STUDY_CASE)
    ok, back = store.load("case", STUDY_CASE, (task, gait, settings))
    assert ok
    same(case, back)
    seed_args = ((case.result.problem,), gait, PSOSettings(swarm_size=2, iterations=1, seed=4))
    seed_run = _seed_task(*seed_args)
    store.save("seed", seed_run, SEED_RUN)
    ok, back = store.load("seed", SEED_RUN, seed_args)
    assert ok
    same(seed_run, back)
    plain = {"x": np.array([0.1, np.nan, -np.inf]), "n": (1, 2.5, True, None, "s"), "f": np.float32(1 / 3),
             "m": np.arange(6, dtype=np.int16).reshape(2, 3), "l": [0.1 + 0.2, {"k": ()}]}
    store.save("plain", plain)
    same(store.load("plain")[1], plain)
    header = json.loads(bytes(np.load(store.path("seed"))["header"]).decode())
    assert header["inputs"] is None and header["kind"] == "seed-run"
    assert (header["mjleg"], header["code"]) == (__version__, code_identity().digest)


def test_only_plain_data_goes_in_and_comes_out():
    arrays: dict = {}
    for bad in (object(), np.array([object()], dtype=object), {1: "int key"}, Path("x"), {"s"}):
        with pytest.raises(TypeError, match="plain data"):
            pack(bad, arrays)
    for bad in ({"tuple": 1}, {"array": "a9"}, {"numpy": "O", "value": 1}, {"numpy": "bogus", "value": 1},
                {"call": "os.system"}):
        with pytest.raises(EntryError, match="not a stored value"):
            unpack(bad, {})


def test_version_shows_the_code_digest_the_store_records(finished, capsys):
    with pytest.raises(SystemExit):
        main(["--version"])
    out = capsys.readouterr().out
    assert out.startswith(f"mjleg {__version__} (code {code_identity().short};")
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert pyproject["project"]["version"] == __version__
    assert f"({__version__})" in (ROOT / "README.md").read_text()
    for p in entries(finished):
        header = json.loads(bytes(np.load(p)["header"]).decode())
        assert (header["mjleg"], header["code"], header["key"]) == (__version__, code_identity().digest,
                                                                     p.stem)
        assert p.stem.endswith(f"-{header['inputs']}")


def test_the_package_never_unpickles():
    found = subprocess.run(["grep", "-rnE", r"pickle\.loads?\(|allow_pickle=True|import pickle|"
                            r"(joblib|dill|cloudpickle)\.load", "mjleg", "viz"], cwd=ROOT,
                           capture_output=True, text=True)
    assert found.returncode == 1, found.stdout
    loads = subprocess.run(["grep", "-rn", "np.load(", "mjleg", "viz"], cwd=ROOT, capture_output=True,
                           text=True).stdout.splitlines()
    assert loads and all("allow_pickle=False" in line for line in loads), loads


# ------------------------------------------------------------------------------------------ checkpoints
def _sphere(x):
    return np.sum((x - 0.3) ** 2, axis=1)


class _Stop(Exception):
    pass


def _stop_at(n):
    def stop(rec):
        if rec.iteration == n:
            raise _Stop

    return stop


def test_checkpoints_refuse_other_code_and_keep_unfinished_runs(tmp_path):
    ckpt = tmp_path / "run.ckpt.npz"
    s = PSOSettings(swarm_size=4, iterations=6, seed=1)
    straight = run_pso(_sphere, [0, 0], [1, 1], settings=s)
    with pytest.raises(_Stop):
        run_pso(_sphere, [0, 0], [1, 1], settings=s, checkpoint=ckpt, on_iteration=_stop_at(3))
    kept = ckpt.read_bytes()
    with pytest.raises(StoreError, match=r"unfinished run \(3 of 6 iterations.*--resume.*--fresh"):
        run_pso(_sphere, [0, 0], [1, 1], settings=s, checkpoint=ckpt)
    assert ckpt.read_bytes() == kept
    rewrite(ckpt, header=lambda h: {**h, "code": "f" * 64})
    with pytest.raises(StoreError, match=r"other code \(mjleg .* \(code ffffffffffff\)\).*--reuse-stale"):
        run_pso(_sphere, [0, 0], [1, 1], settings=s, checkpoint=ckpt, resume=True)
    resumed = run_pso(_sphere, [0, 0], [1, 1], settings=s, checkpoint=ckpt, resume=True, reuse_stale=True)
    assert resumed.resumed_from == 3 and resumed.best_position.tobytes() == straight.best_position.tobytes()
    run_pso(_sphere, [0, 0], [1, 1], settings=s, checkpoint=ckpt)  # a finished run's checkpoint: rerun freely
    with pytest.raises(_Stop):
        run_pso(_sphere, [0, 0], [1, 1], settings=s, checkpoint=ckpt, on_iteration=_stop_at(2))
    assert run_pso(_sphere, [0, 0], [1, 1], settings=s, checkpoint=ckpt, fresh=True).resumed_from == 0


@pytest.mark.parametrize("command", [
    ["optimize", "--joint", "knee", "--actuator", "lps", "--swarm", "2", "--iterations", "1", "--seeds", "2",
     "--workers", "1", "--timestep", "2e-3", "--no-progress", "--out", "{out}/knee.json"],
    ["sweep", "--joint", "ankle", "--actuator", "sea", "--bound", "reduction=300:900", "--grid", "2",
     "--chunk", "1", "--timestep", "2e-3", "--workers", "1", "--no-progress", "--out", "{out}/sweep"],
], ids=["optimize-seeds", "sweep"])
def test_sweep_and_optimize_seeds_keep_finished_tasks_too(tmp_path, command, capsys):
    argv = [a.format(out=tmp_path) for a in command]
    assert main(argv) in (0, 1)
    stored = sorted(p for p in tmp_path.rglob("*.npz"))
    assert len(stored) == 2
    before = files(tmp_path)
    capsys.readouterr()
    assert main(argv) == 2
    assert "holds 2 finished task result(s)" in capsys.readouterr().err and files(tmp_path) == before
    assert main([*argv, "--resume"]) in (0, 1)
    assert main([*argv, "--fresh"]) in (0, 1)


def test_a_resumed_study_resumes_its_sensitivity_table_too(tmp_path, monkeypatch):
    """The sensitivity variants' optimisations go into the study's task store under keys of their own inputs
    (the CLI passes the study's store and --resume): a resumed run loads every one, runs none, and gives the
    same rows. Kept small: the baseline, one optimised variant and one re-measured one, 2 particles x 1."""
    import mjleg.study.sensitivity as sens
    import mjleg.study.tasks as study_tasks

    keep = ("baseline", "weights_energy_only", "peak_window_20ms")
    monkeypatch.setattr(sens, "VARIANTS", tuple(v for v in sens.VARIANTS if v.key in keep))
    settings = sens.sensitivity_settings(quick_settings(), swarm_size=2, iterations=1)
    settings = dataclasses.replace(settings, workers=1)
    first = sens.run_sensitivity(default_gait(), settings, store=TaskStore(tmp_path / "tasks"))
    stored = len(list((tmp_path / "tasks").glob("*.npz")))
    assert first.resumed_cases == 0 and stored > 0

    def refuse(*args, **kwargs):
        raise AssertionError("a resumed sensitivity ran an optimisation")

    monkeypatch.setattr(study_tasks, "run_task", refuse)
    again = sens.run_sensitivity(default_gait(), settings, store=TaskStore(tmp_path / "tasks"), resume=True)
    assert again.resumed_cases == stored  # both optimised variants' cases, every one from the store
    assert again.rows == first.rows
