"""The executor seam (local pool / Dask cluster), the task store and resume, ``optimize --seeds`` and
``mjleg sweep``: same answers whichever executor, a killed worker's task retried, interrupted runs resumed.

Kept small (tiny swarms and sweeps at a 2 ms timestep, one motor); every Dask cluster is shut down by the test
that starts it and no worker process may outlive it.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import signal
import threading
import time

import numpy as np
import pytest

from mjleg.cli import main
from mjleg.errors import MjlegError, OptimiseError
from mjleg.optimise.objective import CONSTRAINTS, make_problem
from mjleg.optimise.seeds import optimise_seeds
from mjleg.optimise.swarm import PSOSettings
from mjleg.optimise.sweep import SweepSpec, run_sweep, sweep_designs, sweep_problem, sweep_tasks
from mjleg.runs.executors import (
    ExecutorSpec,
    Task,
    dask_client,
    parse_cluster,
    run_tasks,
)
from mjleg.runs.task_store import TaskStore, digest
from mjleg.sim.gait import default_gait
from mjleg.study.report import TABLES, write_report
from mjleg.study.runner import quick_settings, run_study, study_inputs, study_tasks, task_key

distributed = pytest.importorskip("distributed")
psutil = pytest.importorskip("psutil")

#: The tiny study of these tests (one motor: its five optimisations).
STUDY = dict(motors=("EC30-4p",), swarm_size=4, iterations=2, seeds=2, compare_limits=())
STUDY_ARGS = ["--quick", "--seeds", "2", "--compare-limits", "none", "--motor", "EC30-4p", "--swarm", "4",
              "--iterations", "2", "--no-progress"]
SWEEP_ARGS = [
    "sweep",
    "--joint",
    "ankle",
    "--config",
    "sea",
    "--bound",
    "series_stiffness=300:2000",
    "--bound",
    "reduction=300:900",
    "--grid",
    "3",
    "--timestep",
    "2e-3",
    "--relax",
    "rms_torque=1.5",
    "--no-progress",
]
TIMING = {"wall_time_s", "elapsed_s", "run"}


def no_children_left(timeout: float = 10.0) -> bool:
    """True once this process has no child processes (cluster workers, nannies, pool workers) other than
    multiprocessing's resource tracker (started with the first spawned process, it lives as long as we do)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        left = []
        for p in psutil.Process().children(recursive=True):
            with contextlib.suppress(psutil.Error):
                if p.status() != psutil.STATUS_ZOMBIE and "resource_tracker" not in " ".join(p.cmdline()):
                    left.append(p)
        if not left:
            return True
        time.sleep(0.2)
    return False


def without_timing(obj):
    """``obj`` (parsed JSON) without the timing and run-provenance fields."""
    if isinstance(obj, dict):
        return {k: without_timing(v) for k, v in obj.items() if k not in TIMING}
    if isinstance(obj, list):
        return [without_timing(v) for v in obj]
    return obj


def report_files(folder):
    """Tables (bytes), report.md without its wall-time line, study.json without timing fields."""
    out = {f"{t}.{ext}": (folder / f"{t}.{ext}").read_bytes() for t in TABLES for ext in ("md", "csv")}
    out["report.md"] = [
        line for line in (folder / "report.md").read_text().splitlines() if "wall time" not in line
    ]
    data = without_timing(json.loads((folder / "study.json").read_text()))
    data["settings"].pop("workers")  # the local pool's size: where it ran, not what it found
    # the CLI's provenance (the reference is written from Python, without it)
    for key in ("configuration", "versions", "input_sha256", "motor_data"):
        data.pop(key, None)
    out["study.json"] = data
    return out


@pytest.fixture(scope="module")
def local_study(tmp_path_factory):
    """The tiny study on the local process pool (2 workers), the reference for the other executors."""
    out = tmp_path_factory.mktemp("study-local")
    result = run_study(
        default_gait(), settings=quick_settings(workers=2, **STUDY), store=TaskStore(out / "tasks")
    )
    write_report(result, out)
    return result, out


# ------------------------------------------------------------------------------------------------- seam
def test_executor_spec_and_cluster_syntax_refuse_bad_input():
    assert parse_cluster("local:3") == 3
    for bad in ("local", "local:0", "local:x", "slurm:4"):
        with pytest.raises(OptimiseError, match="expected local:N"):
            parse_cluster(bad)
    with pytest.raises(OptimiseError, match="not both"):
        ExecutorSpec(scheduler="tcp://x:8786", cluster_workers=2)
    with pytest.raises(OptimiseError, match="workers"):
        ExecutorSpec(workers=0)
    assert ExecutorSpec(cluster_workers=2).kind == "dask" and ExecutorSpec(workers=4).kind == "local"
    with pytest.raises(MjlegError, match="task key"):
        Task(key="a/b", fn=print)


def test_digest_names_inputs_not_objects():
    g1, g2 = default_gait(), default_gait()
    assert digest(g1) == digest(g2)
    assert digest(g1) != digest(default_gait(subject_mass_kg=80.0))
    assert digest({"a": 1, "b": np.arange(3)}) == digest({"b": np.arange(3), "a": 1})
    assert digest(np.arange(3)) != digest(np.arange(3.0))


def test_task_store_is_atomic_and_refuses_foreign_files(tmp_path):
    store = TaskStore(tmp_path / "tasks")
    store.save("one", {"x": np.arange(3)})
    assert store.keys() == {"one"} and not list((tmp_path / "tasks").glob("*.tmp"))
    ok, value = store.load("one")
    assert ok and np.array_equal(value["x"], np.arange(3))
    (tmp_path / "tasks" / "two.npz").write_bytes(b"truncated")  # e.g. written by something else
    assert store.load("two") == (False, None)


def test_run_tasks_resumes_only_unfinished_tasks(tmp_path):
    store = TaskStore(tmp_path)
    tasks = [Task(key=f"t{i}", fn=divmod, args=(17, i + 1)) for i in range(4)]
    first = run_tasks(tasks[:2], store=store)
    assert first.ran == ("t0", "t1") and store.keys() == {"t0", "t1"}
    again = run_tasks(tasks, store=store, resume=True, executor=ExecutorSpec(workers=2))
    assert again.loaded == ("t0", "t1") and set(again.ran) == {"t2", "t3"}
    assert list(again.results.values()) == [divmod(17, i + 1) for i in range(4)]
    fresh = run_tasks(tasks, store=store)  # without resume everything reruns (and overwrites)
    assert fresh.loaded == () and len(fresh.ran) == 4 and store.keys() == {f"t{i}" for i in range(4)}
    with pytest.raises(MjlegError, match="unique"):
        run_tasks(tasks + tasks[:1])


def _second_step(key: str, value: tuple[int, int]) -> list[Task]:
    """Follow-ups of the tests below: each ``t<i>`` leads to one ``f<i>`` fed with its quotient."""
    if key.startswith("t"):
        return [Task(key=f"f{key[1:]}", fn=divmod, args=(value[0] + 100, 7), priority=1)]
    return []


@pytest.mark.parametrize(
    "spec", [ExecutorSpec(), ExecutorSpec(workers=2), ExecutorSpec(cluster_workers=2)],
    ids=["serial", "pool", "dask"],
)
def test_follow_up_tasks_run_on_every_executor_and_resume_from_the_store(spec, tmp_path):
    store = TaskStore(tmp_path)
    tasks = [Task(key=f"t{i}", fn=divmod, args=(17, i + 1)) for i in range(3)]
    expected = {f"t{i}": divmod(17, i + 1) for i in range(3)}
    expected |= {f"f{i}": divmod(17 // (i + 1) + 100, 7) for i in range(3)}
    progress = []
    run = run_tasks(tasks, executor=spec, store=store, follow=_second_step,
                    on_done=lambda key, _, done, total: progress.append((done, total)))
    assert run.results == expected and list(run.results)[:3] == ["t0", "t1", "t2"]
    assert store.keys() == set(expected)
    # the total grows with the follow-ups, so done == total only once, at the end
    assert [d for d, _ in progress] == list(range(1, 7)) and progress[-1] == (6, 6)
    assert all(d < t for d, t in progress[:-1])
    if spec.kind == "local" and spec.workers == 1:  # a follow-up overtakes the tasks still waiting
        assert run.ran == ("t0", "f0", "t1", "f1", "t2", "f2")
    store.path("f1").unlink()
    again = run_tasks(tasks, executor=spec, store=store, follow=_second_step, resume=True)
    assert again.results == expected and again.ran == ("f1",) and len(again.loaded) == 5
    with pytest.raises(MjlegError, match="unique"):
        run_tasks(tasks, executor=spec, follow=lambda key, _: [Task(key="t0", fn=divmod, args=(1, 1))])


# ------------------------------------------------------------------------------------------------ study
def test_study_on_a_local_cluster_equals_the_local_pool(local_study, tmp_path):
    """``mjleg study --cluster local:2`` gives byte-identical tables and the same study.json (timing aside)
    as the local process pool; the cluster's processes are gone afterwards."""
    _, ref = local_study
    out = tmp_path / "dask"
    assert main(["study", *STUDY_ARGS, "--cluster", "local:2", "--out", str(out)]) == 0
    assert no_children_left()
    a, b = report_files(ref), report_files(out)
    assert a.keys() == b.keys()
    for name in a:
        assert a[name] == b[name], name
    meta = json.loads((out / "study.json").read_text())["run"]
    assert meta == {"executor": "dask LocalCluster of 2 worker processes", "resumed_cases": 0}


def task_keys(gait, settings):
    """Task-store keys of a study's optimisations."""
    inputs = study_inputs(gait, settings)
    return {task_key(t, inputs) for t in study_tasks(settings)}


def test_interrupted_study_resumes_only_unfinished_optimisations(local_study, tmp_path):
    result_ref, ref = local_study
    store = TaskStore(tmp_path / "tasks")
    settings = quick_settings(workers=1, **STUDY)

    def stop_after_two(case, done, total):
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_study(default_gait(), settings=settings, store=store, on_case=stop_after_two)
    assert len(store.keys()) == 2  # each finished optimisation was stored as it finished
    seen = []
    resumed = run_study(
        default_gait(),
        settings=settings,
        store=store,
        resume=True,
        on_case=lambda case, done, total: seen.append(case.key),
    )
    n = len(task_keys(default_gait(), settings))
    assert resumed.resumed_cases == 2 and len(seen) == n and len(store.keys()) == n
    write_report(resumed, tmp_path)
    a, b = report_files(ref), report_files(tmp_path)
    for name in a:
        if name != "report.md":
            assert a[name] == b[name], name
    # Other inputs (another seed, another gait) have other task keys: the stored optimisations are not reused.
    keys = task_keys(default_gait(), settings)
    assert keys == store.keys()
    assert not keys & task_keys(default_gait(), quick_settings(workers=1, **{**STUDY, "seed": 7}))
    assert not keys & task_keys(default_gait(period_s=1.2), settings)
    assert keys == task_keys(default_gait(), quick_settings(workers=2, **STUDY))


# ------------------------------------------------------------------------------------------------ seeds
def test_optimize_seeds_on_pool_and_cluster_agree_with_single_runs(tmp_path, capsys):
    problem = make_problem("knee", "lps", "EC30-4p", timestep=2e-3)
    settings = PSOSettings(swarm_size=4, iterations=2)
    multi = optimise_seeds(
        [problem], default_gait(), settings=settings, seeds=[3, 4], executor=ExecutorSpec(workers=2)
    )
    from mjleg.optimise.optimiser import optimise

    for run in multi.runs:
        single = optimise(
            problem, default_gait(), settings=PSOSettings(swarm_size=4, iterations=2, seed=run.seed)
        )
        assert single.cost == run.result.cost and single.parameters == run.result.parameters
    best = min(multi.runs, key=lambda r: (not r.result.feasible, r.result.cost))
    assert multi.best.seed == best.seed
    argv = [
        "optimize",
        "--joint",
        "knee",
        "--config",
        "lps",
        "--swarm",
        "4",
        "--iterations",
        "2",
        "--seed",
        "3",
        "--seeds",
        "2",
        "--timestep",
        "2e-3",
        "--no-progress",
    ]
    codes = [
        main([*argv, "--workers", "2", "--out", str(tmp_path / "pool.json")]),
        main([*argv, "--cluster", "local:2", "--out", str(tmp_path / "dask.json")]),
    ]
    assert no_children_left()
    assert codes[0] == codes[1] == (0 if multi.best.result.feasible else 1)
    pool, dask = (without_timing(json.loads((tmp_path / f).read_text())) for f in ("pool.json", "dask.json"))
    pool["seeds"].pop("executor"), dask["seeds"].pop("executor")
    assert pool == dask
    assert pool["seeds"]["winning_seed"] == multi.best.seed and pool["seed"] == multi.best.seed
    assert [s["seed"] for s in pool["seeds"]["seeds"]] == [3, 4]
    assert "winning seed" in capsys.readouterr().out


# ------------------------------------------------------------------------------------------------ sweep
def test_sweep_rows_are_the_optimisers_verdict_and_do_not_depend_on_chunks(tmp_path):
    problem = sweep_problem(
        "ankle",
        "lps",
        "EC30-4p",
        bounds={"series_stiffness": (300.0, 2000.0), "ankle.parallel_stiffness": (50.0, 800.0)},
        fixed={"reduction": 600.0},
        timestep=2e-3,
    )
    assert problem.space.names == ("series_stiffness", "parallel_stiffness")
    assert problem.space.base.reduction == 600.0
    spec = SweepSpec(problem=problem, method="lhs", points=7, seed=5, chunk=3)
    x = sweep_designs(spec)
    assert x.shape == (7, 2) and np.array_equal(x, sweep_designs(spec))  # seeded
    lo, hi = problem.space.lower, problem.space.upper
    strata = np.floor((x - lo) / (hi - lo) * 7)  # Latin hypercube: one design per stratum and axis
    assert all(sorted(strata[:, j]) == list(range(7)) for j in range(2))
    a = run_sweep(spec, default_gait())
    b = run_sweep(
        SweepSpec(problem=problem, method="lhs", points=7, seed=5, chunk=7),
        default_gait(),
        executor=ExecutorSpec(workers=2),
    )
    for k in a.columns:
        assert np.array_equal(a.columns[k], b.columns[k]), k
    c = a.columns
    ok = np.ones(7, dtype=bool)
    names = [k.removesuffix("_value") for k in c if k.endswith("_value")]
    assert names and set(names) <= set(CONSTRAINTS)
    for name in names:
        np.testing.assert_allclose(c[f"{name}_margin"], c[f"{name}_limit"] - c[f"{name}_value"])
        assert np.array_equal(c[f"{name}_satisfied"], c[f"{name}_value"] <= c[f"{name}_limit"])
        ok &= c[f"{name}_satisfied"]
    assert np.array_equal(c["feasible"], ok)
    assert np.array_equal(c["reduction"], np.full(7, 600.0))  # the fixed parameter, as the metrics see it
    grid = SweepSpec(problem=problem, method="grid", points=3)
    assert grid.size == 9 and len(sweep_tasks(grid, default_gait(), sweep_designs(grid))) == 1
    with pytest.raises(OptimiseError, match="both swept"):
        sweep_problem(
            "ankle", "lps", "EC30-4p", bounds={"reduction": (200.0, 900.0)}, fixed={"reduction": 300}
        )
    with pytest.raises(OptimiseError, match="not optimised"):
        sweep_problem("ankle", "sea", "EC30-4p", bounds={"limit_stiffness": (10.0, 20.0)})
    with pytest.raises(OptimiseError, match="method"):
        SweepSpec(problem=problem, method="random")


def test_cli_sweep_on_a_cluster_equals_the_local_pool_and_resumes(tmp_path, capsys):
    pq = pytest.importorskip("pyarrow.parquet")
    local, dask = tmp_path / "local", tmp_path / "dask"
    assert main([*SWEEP_ARGS, "--chunk", "4", "--workers", "2", "--out", str(local)]) == 0
    assert main([*SWEEP_ARGS, "--chunk", "2", "--cluster", "local:2", "--out", str(dask)]) == 0
    assert no_children_left()
    assert (local / "sweep.csv").read_bytes() == (dask / "sweep.csv").read_bytes()
    ta, tb = pq.read_table(local / "sweep.parquet"), pq.read_table(dask / "sweep.parquet")
    assert ta.to_pydict() == tb.to_pydict() and ta.num_rows == 9
    with (local / "sweep.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert {
        "series_stiffness",
        "reduction",
        "electrical_energy",
        "peak_electrical_power",
        "feasible",
        "voltage_value",
        "voltage_margin",
        "rms_torque_limit",
    } <= set(rows[0])
    meta = json.loads((local / "sweep.json").read_text())
    assert meta["designs"] == 9 and meta["feasible_designs"] == sum(r["feasible"] == "True" for r in rows)
    assert json.loads(ta.schema.metadata[b"mjleg.sweep"])["fingerprint"] == meta["fingerprint"]
    png = (local / "landscape.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    # Resume: one chunk lost (interrupted before it finished): only that chunk runs again.
    chunks = sorted((local / "tasks").glob("*.npz"))
    assert len(chunks) == 3
    chunks[1].unlink()
    capsys.readouterr()
    assert main([*SWEEP_ARGS, "--chunk", "4", "--workers", "1", "--out", str(local), "--resume"]) == 0
    assert "2 chunks resumed" in capsys.readouterr().out
    assert (local / "sweep.csv").read_bytes() == (dask / "sweep.csv").read_bytes()
    assert main([*SWEEP_ARGS, "--plot", "bogus", "--out", str(tmp_path / "x")]) == 2
    assert "not a swept parameter" in capsys.readouterr().err


def test_a_worker_killed_mid_task_is_retried_with_the_same_result():
    """SIGKILL the worker process running a sweep chunk: the scheduler reruns the chunk on a worker and every
    chunk's result equals the in-process run; so do the results through ``--scheduler ADDRESS``."""
    problem = sweep_problem(
        "ankle",
        "sea",
        "EC30-4p",
        bounds={"series_stiffness": (300.0, 2000.0), "reduction": (300.0, 900.0)},
        timestep=2e-3,
    )
    spec = SweepSpec(problem=problem, method="grid", points=4, chunk=4)
    tasks = sweep_tasks(spec, default_gait(), sweep_designs(spec))
    reference = run_tasks(tasks).results
    killed: dict[str, object] = {}
    with dask_client(ExecutorSpec(cluster_workers=2)) as client:
        pids = client.run(os.getpid)

        def kill_a_busy_worker() -> None:
            end = time.monotonic() + 120
            while time.monotonic() < end and not killed:
                for addr, keys in client.processing().items():
                    if keys and addr in pids:
                        time.sleep(0.3)  # well inside the task (a chunk takes ~1 s)
                        killed.update(addr=addr, keys=list(keys), pid=pids[addr])
                        os.kill(pids[addr], signal.SIGKILL)
                        return
                time.sleep(0.05)

        killer = threading.Thread(target=kill_a_busy_worker)
        killer.start()
        run = run_tasks(tasks, executor=ExecutorSpec(cluster_workers=2), client=client)
        killer.join()
        assert killed, "no worker was busy long enough to be killed"
        assert killed["pid"] not in client.run(os.getpid).values()  # the nanny started a new worker
        # The same tasks through --scheduler ADDRESS (a second client of this running cluster).
        via_address = run_tasks(tasks, executor=ExecutorSpec(scheduler=client.scheduler.address)).results
    assert no_children_left()
    assert set(run.results) == set(reference)
    for key, value in reference.items():
        for col in value:
            assert np.array_equal(run.results[key][col], value[col]), (key, col)
            assert np.array_equal(via_address[key][col], value[col]), (key, col)
