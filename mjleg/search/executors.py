"""Where coarse tasks run (this process, a local process pool or a Dask cluster), and the task result store.

A *task* is a whole optimisation or a chunk of a design sweep (seconds to minutes), never a single rollout.
The study, ``optimize --seeds`` and ``sweep`` hand their tasks to :func:`run_tasks` with an
:class:`ExecutorSpec`:

* ``local`` (default): ``workers`` processes of a :class:`~concurrent.futures.ProcessPoolExecutor` (forked,
  one BLAS thread each); ``workers = 1`` runs the tasks in this process, one after the other.
* ``dask``: a Dask ``distributed`` cluster, either an existing one (``scheduler`` address, e.g. one started
  with ``dask scheduler`` / ``dask worker`` or dask-jobqueue on SLURM) or a ``LocalCluster`` of
  ``cluster_workers`` worker processes (one thread each) started and stopped here. Needs ``mjleg[cluster]``.

Every task runs with one BLAS thread and the rollout's RuntimeWarnings silenced whichever executor runs it,
and a task's answer depends only on its arguments, so the executors give bit-identical answers. A worker that
dies mid-task (killed, out of memory, node lost) is Dask's business: the scheduler reruns the task on another
worker (``distributed.scheduler.allowed-failures``, default 3 deaths per task).

:class:`TaskStore` keeps each finished task's result in a folder, one file per task written atomically by the
process that collects the results (so the cluster needs no shared file system). A task's key names its inputs
through :func:`digest`, so a stored result is exactly what rerunning the task would give, and an interrupted
run resumes by loading the stored tasks and running only the rest.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import json
import logging
import pickle  # noqa: S403 - the task store holds this program's own results, see TaskStore
import re
import uuid
import warnings
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from mjleg.errors import MjlegError, OptimiseError
from mjleg.files import atomic_write_bytes

__all__ = [
    "ExecutorSpec",
    "Task",
    "TaskRun",
    "TaskStore",
    "digest",
    "parse_cluster",
    "run_tasks",
]

log = logging.getLogger(__name__)

_KEY = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Task:
    """One coarse unit of work.

    Attributes:
        key: unique name, usable as a file name (letters, digits, ``_ . + -``); include :func:`digest` of the
            inputs so a stored result is never reused for other inputs.
        fn: a module-level function (it is pickled to the worker by reference).
        args: its positional arguments (pickled to the worker).
    """

    key: str
    fn: Callable[..., Any]
    args: tuple[Any, ...] = ()

    def __post_init__(self) -> None:
        if not _KEY.match(self.key):
            raise MjlegError(f"task key {self.key!r} must be letters, digits and _ . + - only")


@dataclasses.dataclass(frozen=True, kw_only=True)
class ExecutorSpec:
    """Which executor runs the tasks.

    Attributes:
        workers: processes of the local pool (``kind = "local"``), ≥ 1.
        scheduler: address of an existing Dask scheduler (``tcp://host:8786``), or ``None``.
        cluster_workers: worker processes of a Dask ``LocalCluster`` started for the run, or ``None``.
    """

    workers: int = 1
    scheduler: str | None = None
    cluster_workers: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.workers, int) or isinstance(self.workers, bool) or self.workers < 1:
            raise OptimiseError(f"workers must be an int ≥ 1, got {self.workers!r}")
        if self.scheduler is not None and self.cluster_workers is not None:
            raise OptimiseError("give either --scheduler ADDRESS or --cluster local:N, not both")
        if self.cluster_workers is not None and (
            not isinstance(self.cluster_workers, int) or self.cluster_workers < 1
        ):
            raise OptimiseError(f"cluster workers must be an int ≥ 1, got {self.cluster_workers!r}")

    @property
    def kind(self) -> str:
        """``"dask"`` or ``"local"``."""
        return "dask" if self.scheduler is not None or self.cluster_workers is not None else "local"

    def describe(self) -> str:
        if self.scheduler is not None:
            return f"dask scheduler {self.scheduler}"
        if self.cluster_workers is not None:
            return f"dask LocalCluster of {self.cluster_workers} worker processes"
        return f"local pool of {self.workers} process{'es' if self.workers > 1 else ''}"


def parse_cluster(text: str) -> int:
    """Worker count of ``--cluster local:N`` (N ≥ 1)."""
    kind, colon, n = text.partition(":")
    if kind != "local" or not colon or not n.isdigit() or int(n) < 1:
        raise OptimiseError(
            f"--cluster {text!r}: expected local:N (a LocalCluster of N worker processes, N ≥ 1); "
            "for another cluster start it yourself and pass --scheduler ADDRESS (see docs/cluster.md)"
        )
    return int(n)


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


# -------------------------------------------------------------------------------------------------- store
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


# ---------------------------------------------------------------------------------------------- executors
def call_task(fn: Callable[..., Any], args: tuple[Any, ...]) -> Any:
    """Run one task as every executor runs it: one BLAS thread, rollout RuntimeWarnings silenced."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return fn(*args)


def _run_serial(tasks: Sequence[Task]) -> Iterator[tuple[Task, Any]]:
    for t in tasks:
        yield t, call_task(t.fn, t.args)


def _run_pool(tasks: Sequence[Task], workers: int) -> Iterator[tuple[Task, Any]]:
    from mjleg.search.evaluator import mp_context, prepare_worker_process

    with ProcessPoolExecutor(
        max_workers=min(workers, len(tasks)), mp_context=mp_context(),
        initializer=functools.partial(prepare_worker_process, ignore_interrupt=False),
    ) as pool:
        futures = {pool.submit(call_task, t.fn, t.args): t for t in tasks}
        try:
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        finally:
            for fut in futures:
                fut.cancel()


def import_distributed() -> Any:
    """The ``distributed`` package, or a clear error naming the extra to install."""
    try:
        import distributed
    except ImportError:
        raise MjlegError(
            "a Dask cluster (--cluster / --scheduler) needs the cluster extra: pip install 'mjleg[cluster]'"
        ) from None
    return distributed


@contextlib.contextmanager
def dask_client(spec: ExecutorSpec) -> Iterator[Any]:
    """A ``distributed.Client`` for ``spec`` (a LocalCluster it starts is shut down on exit)."""
    distributed = import_distributed()
    if spec.scheduler is not None:
        try:
            client = distributed.Client(spec.scheduler, timeout="30s")
        except OSError as exc:
            raise MjlegError(f"--scheduler {spec.scheduler}: cannot connect ({exc})") from None
        with client:
            yield client
        return
    with distributed.LocalCluster(
        n_workers=spec.cluster_workers, threads_per_worker=1, processes=True, dashboard_address=None,
    ) as cluster, distributed.Client(cluster) as client:
        yield client


def _run_dask(tasks: Sequence[Task], spec: ExecutorSpec, client: Any | None) -> Iterator[tuple[Task, Any]]:
    distributed = import_distributed()
    with contextlib.ExitStack() as stack:
        if client is None:
            client = stack.enter_context(dask_client(spec))
        run = uuid.uuid4().hex[:8]  # keys of this run only: another client's run of the same tasks is its own
        futures = [client.submit(call_task, t.fn, t.args, key=f"mjleg-{t.key}-{run}", pure=False)
                   for t in tasks]
        by_key = {f.key: t for f, t in zip(futures, tasks, strict=True)}
        try:
            for fut in distributed.as_completed(futures):
                yield by_key[fut.key], fut.result()
                fut.release()
        finally:
            client.cancel([f for f in futures if not f.done()])


@dataclasses.dataclass(frozen=True, kw_only=True)
class TaskRun:
    """Outcome of :func:`run_tasks`.

    Attributes:
        results: result of every task by key, in the tasks' order.
        loaded: keys whose result came from the store (a resumed run).
        ran: keys that ran in this call, in completion order.
    """

    results: dict[str, Any]
    loaded: tuple[str, ...]
    ran: tuple[str, ...]


def run_tasks(
    tasks: Sequence[Task],
    *,
    executor: ExecutorSpec = ExecutorSpec(),
    store: TaskStore | None = None,
    resume: bool = False,
    on_done: Callable[[str, Any, int, int], None] | None = None,
    client: Any | None = None,
) -> TaskRun:
    """Run ``tasks`` on ``executor``, storing each result in ``store`` as it finishes.

    Args:
        tasks: the work (unique keys).
        executor: local pool or Dask cluster.
        store: where finished results go (``None``: kept in memory only).
        resume: load the stored results of these keys and run only the others (without it every task runs
            and overwrites its stored result; a front door starting a fresh run clears the store first,
            :meth:`TaskStore.clear`, so one run may call this for several batches).
        on_done: called as ``on_done(key, result, done, total)`` after each task (stored ones included).
        client: an open ``distributed.Client`` to use instead of connecting (Dask executors only).
    """
    keys = [t.key for t in tasks]
    if len(set(keys)) != len(keys):
        raise MjlegError("task keys must be unique")
    results: dict[str, Any] = {}
    if store is not None and resume:
        for k in keys:
            ok, value = store.load(k)
            if ok:
                results[k] = value
    loaded = tuple(k for k in keys if k in results)
    total = len(tasks)
    for i, k in enumerate(loaded, 1):
        if on_done is not None:
            on_done(k, results[k], i, total)
    todo = [t for t in tasks if t.key not in results]
    ran: list[str] = []
    if todo:
        if executor.kind == "dask":
            stream = _run_dask(todo, executor, client)
        elif executor.workers == 1 or len(todo) == 1:
            stream = _run_serial(todo)
        else:
            stream = _run_pool(todo, executor.workers)
        with contextlib.closing(stream):
            for task, value in stream:
                if store is not None:
                    store.save(task.key, value)
                results[task.key] = value
                ran.append(task.key)
                if on_done is not None:
                    on_done(task.key, value, len(results), total)
    return TaskRun(results={k: results[k] for k in keys}, loaded=loaded, ran=tuple(ran))
