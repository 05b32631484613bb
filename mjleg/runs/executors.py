"""Where coarse tasks run (this process, a local process pool or a Dask cluster).

A *task* is a whole optimisation or a chunk of a design sweep (seconds to minutes), never a single rollout.
The study, ``optimize --seeds`` and ``sweep`` hand their tasks to :func:`run_tasks` with an
:class:`ExecutorSpec`:

* ``local`` (default): ``workers`` processes of a :class:`~concurrent.futures.ProcessPoolExecutor` (forked,
  one BLAS thread each); ``workers = 1`` runs the tasks in this process, one after the other.
* ``dask``: a Dask ``distributed`` cluster, either an existing one (``scheduler`` address, e.g. one started
  with ``dask scheduler`` / ``dask worker`` or dask-jobqueue on SLURM) or a ``LocalCluster`` of
  ``cluster_workers`` worker processes (one thread each) started and stopped here. Needs ``mjleg[cluster]``.

A finished task may add follow-up tasks (``run_tasks(follow=...)``: the study's re-optimisation of a case
under a stricter limit set starts as soon as that case is done, not after every case). Waiting tasks start
by :attr:`Task.priority`, then in submission order; the local pool hands a worker its next task only when
the worker is free, so a follow-up overtakes the tasks still waiting.

Every task runs with one BLAS thread and the rollout's RuntimeWarnings silenced whichever executor runs it,
and a task's answer depends only on its arguments, so the executors give bit-identical answers. A worker that
dies mid-task (killed, out of memory, node lost) is Dask's business: the scheduler reruns the task on another
worker (``distributed.scheduler.allowed-failures``, default 3 deaths per task). Finished results go to a
:class:`~mjleg.runs.task_store.TaskStore` as they arrive, so an interrupted run resumes.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import heapq
import itertools
import re
import uuid
import warnings
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, Protocol

from mjleg.errors import MjlegError, OptimiseError
from mjleg.identity import describe_runtime, runtime_identity
from mjleg.params import check_count
from mjleg.runs.task_store import PLAIN, ResultCodec, TaskStore

__all__ = [
    "ExecutorSpec",
    "Task",
    "TaskRun",
    "parse_cluster",
    "run_tasks",
]

_KEY = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Task:
    """One coarse unit of work.

    Attributes:
        key: unique name, usable as a file name (letters, digits, ``_ . + -``); include :func:`digest` of the
            inputs so a stored result is never reused for other inputs.
        fn: a module-level function (it is pickled to the worker by reference).
        args: its positional arguments (pickled to the worker).
        priority: waiting tasks with a higher priority start first (ties: in submission order).
        codec: how the task store keeps its result (default: plain values, :data:`~mjleg.runs.task_store.
            PLAIN`); the result itself crosses to and from the workers as a Python object.
    """

    key: str
    fn: Callable[..., Any]
    args: tuple[Any, ...] = ()
    priority: int = 0
    codec: ResultCodec = PLAIN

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
        check_count("workers", self.workers, low=1, error=OptimiseError)
        if self.scheduler is not None and self.cluster_workers is not None:
            raise OptimiseError("give either --scheduler ADDRESS or --cluster local:N, not both")
        if self.cluster_workers is not None:
            check_count("cluster workers", self.cluster_workers, low=1, error=OptimiseError)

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


# ---------------------------------------------------------------------------------------------- executors
def call_task(fn: Callable[..., Any], args: tuple[Any, ...]) -> Any:
    """Run one task as every executor runs it: one BLAS thread, rollout RuntimeWarnings silenced."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return fn(*args)


def call_identified_task(fn: Callable[..., Any], args: tuple[Any, ...]) -> tuple[dict[str, str], Any]:
    """:func:`call_task` on a Dask worker: ``(the worker's runtime_identity, result)``, so that a result
    computed by other code is refused when it arrives (a worker that joined after the check)."""
    return runtime_identity(), call_task(fn, args)


class OtherCodeWorkerError(MjlegError):
    """A Dask worker runs other code than the client (mjleg version or digest, MuJoCo or NumPy)."""


def other_code_workers(found: dict[str, dict[str, str]]) -> OtherCodeWorkerError | None:
    """The refusal of the workers in ``found`` (``{address: runtime_identity}``) whose identity is not
    this process's, ``None`` if every worker matches."""
    mine = runtime_identity()
    other = {addr: ident for addr, ident in sorted(found.items()) if ident != mine}
    if not other:
        return None
    names = "; ".join(f"{addr} runs {describe_runtime(ident)}" for addr, ident in other.items())
    return OtherCodeWorkerError(
        f"{len(other)} of {len(found)} Dask worker(s) run other code than this client "
        f"({describe_runtime(mine)}): {names}. Their results would not be this code's: start the workers "
        "in this environment (dask worker ADDRESS from the same installation; docs/cluster.md)")


class _Runner(Protocol):
    """An executor as :func:`run_tasks` sees it: tasks go in, finished ones come out, more may go in."""

    def submit(self, task: Task) -> None: ...

    def finished(self) -> Iterator[tuple[Task, Any]]:
        """Each submitted task with its result as it finishes, until none is waiting or running."""
        ...

    def close(self) -> None:
        """Cancel what has not started (after an error or an interrupt) and free the workers."""
        ...


class _Waiting:
    """Tasks not started yet, highest priority first, then first submitted first."""

    def __init__(self) -> None:
        self._heap: list[tuple[int, int, Task]] = []
        self._count = itertools.count()

    def push(self, task: Task) -> None:
        heapq.heappush(self._heap, (-task.priority, next(self._count), task))

    def pop(self) -> Task:
        return heapq.heappop(self._heap)[2]

    def __len__(self) -> int:
        return len(self._heap)


class _Serial:
    """This process, one task after the other."""

    def __init__(self) -> None:
        self._waiting = _Waiting()

    def submit(self, task: Task) -> None:
        self._waiting.push(task)

    def finished(self) -> Iterator[tuple[Task, Any]]:
        while self._waiting:
            task = self._waiting.pop()
            yield task, call_task(task.fn, task.args)

    def close(self) -> None:
        self._waiting = _Waiting()


class _Pool:
    """A local process pool that is handed a task only when a worker is free (so priorities hold)."""

    def __init__(self, workers: int) -> None:
        from mjleg.runs.processes import mp_context, prepare_worker_process

        self._workers = workers
        self._pool = ProcessPoolExecutor(
            max_workers=workers, mp_context=mp_context(),
            initializer=functools.partial(prepare_worker_process, ignore_interrupt=False),
        )
        self._waiting = _Waiting()
        self._running: dict[Future[Any], Task] = {}

    def submit(self, task: Task) -> None:
        self._waiting.push(task)
        self._start()

    def _start(self) -> None:
        while self._waiting and len(self._running) < self._workers:
            task = self._waiting.pop()
            self._running[self._pool.submit(call_task, task.fn, task.args)] = task

    def finished(self) -> Iterator[tuple[Task, Any]]:
        while self._running:
            done, _ = wait(self._running, return_when=FIRST_COMPLETED)
            for fut in done:
                yield self._running.pop(fut), fut.result()  # its follow-ups start in the freed slot
            self._start()  # the slots no follow-up took

    def close(self) -> None:
        self._waiting = _Waiting()
        for fut in self._running:
            fut.cancel()
        self._pool.shutdown(wait=True, cancel_futures=True)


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


class _Dask:
    """A Dask cluster: every task is submitted at once, with its priority, and the scheduler places it."""

    def __init__(self, spec: ExecutorSpec, client: Any | None) -> None:
        self._distributed = import_distributed()
        self._stack = contextlib.ExitStack()
        self._client = client if client is not None else self._stack.enter_context(dask_client(spec))
        self._run = uuid.uuid4().hex[:8]  # keys of this run only: another client's run of the same tasks
        self._by_key: dict[str, Task] = {}
        self._futures: list[Any] = []
        self._completed = self._distributed.as_completed()
        self._identity = runtime_identity()
        refusal = other_code_workers(self._client.run(runtime_identity))
        if refusal is not None:
            self._stack.close()
            raise refusal

    def submit(self, task: Task) -> None:
        fut = self._client.submit(call_identified_task, task.fn, task.args,
                                  key=f"mjleg-{task.key}-{self._run}", pure=False, priority=task.priority)
        self._by_key[fut.key] = task
        self._futures.append(fut)
        self._completed.add(fut)

    def finished(self) -> Iterator[tuple[Task, Any]]:
        for fut in self._completed:  # futures added while iterating are waited for too
            identity, value = fut.result()
            if identity != self._identity:  # a worker that joined after the check
                raise other_code_workers({self._worker_of(fut): identity}) or OtherCodeWorkerError(
                    "a Dask worker runs other code")
            yield self._by_key[fut.key], value
            fut.release()

    def _worker_of(self, fut: Any) -> str:  # noqa: ANN401 - a distributed.Future
        """The address of the worker holding ``fut``'s result (``"a worker"`` if the scheduler says none)."""
        try:
            where = self._client.who_has(fut).get(fut.key) or ()
        except Exception:  # noqa: BLE001 - only for the message
            where = ()
        return ", ".join(where) or "a worker"

    def close(self) -> None:
        with self._stack:
            pending = [f for f in self._futures if not f.done()]
            if pending:
                self._client.cancel(pending)


def _runner(executor: ExecutorSpec, client: Any | None, *, most: int | None) -> _Runner:
    """The runner of ``executor``; ``most``: how many tasks it will get at most (``None``: not known)."""
    workers = executor.workers if most is None else min(executor.workers, most)
    if executor.kind == "dask":
        return _Dask(executor, client)
    return _Serial() if workers == 1 else _Pool(workers)


@dataclasses.dataclass(frozen=True, kw_only=True)
class TaskRun:
    """Outcome of :func:`run_tasks`.

    Attributes:
        results: result of every task by key: the given tasks in their order, then the follow-ups in the
            order they were added.
        loaded: keys whose result came from the store (a resumed run).
        ran: keys that ran in this call, in completion order.
    """

    results: dict[str, Any]
    loaded: tuple[str, ...]
    ran: tuple[str, ...]


FollowUps = Callable[[str, Any], Sequence[Task]]


def run_tasks(
    tasks: Sequence[Task],
    *,
    executor: ExecutorSpec = ExecutorSpec(),
    store: TaskStore | None = None,
    resume: bool = False,
    on_done: Callable[[str, Any, int, int], None] | None = None,
    client: Any | None = None,
    follow: FollowUps | None = None,
) -> TaskRun:
    """Run ``tasks`` on ``executor``, storing each result in ``store`` as it finishes.

    Args:
        tasks: the work (unique keys).
        executor: local pool or Dask cluster.
        store: where finished results go (``None``: kept in memory only).
        resume: load the stored results of these keys and run only the others (without it every task runs
            and overwrites its stored result; a front door calls :meth:`TaskStore.begin` once before, so
            one run may call this for several batches).
        on_done: called as ``on_done(key, result, done, total)`` after each task (stored ones included);
            ``total`` counts the follow-ups added so far, so ``done == total`` only after the last task.
        client: an open ``distributed.Client`` to use instead of connecting (Dask executors only).
        follow: called as ``follow(key, result)`` when a task finishes (or is loaded); the tasks it returns
            join this run (keys unique among all tasks), each loaded from the store on ``resume`` if there.
    """
    order: dict[str, None] = {}  # every key of the run, in the order its task was added
    results: dict[str, Any] = {}
    loaded: list[str] = []
    ran: list[str] = []
    todo: deque[Task] = deque()
    stored: deque[tuple[str, Any]] = deque()

    def add(new: Sequence[Task]) -> None:
        for t in new:
            if t.key in order:
                raise MjlegError(f"task keys must be unique ({t.key!r} twice)")
            order[t.key] = None
            ok, value = store.load(t.key, t.codec, t.args) if store is not None and resume else (False, None)
            if ok:
                stored.append((t.key, value))
            else:
                todo.append(t)

    def finish(key: str, value: Any) -> None:
        results[key] = value
        if follow is not None:
            add(follow(key, value))
        if on_done is not None:
            on_done(key, value, len(results), len(order))

    def finish_stored() -> None:
        """The tasks found in the store, and the stored follow-ups they lead to (a resumed run)."""
        while stored:
            key, value = stored.popleft()
            loaded.append(key)
            finish(key, value)

    add(tasks)
    finish_stored()
    if todo:
        runner = _runner(executor, client, most=None if follow is not None else len(todo))
        try:
            while todo:
                runner.submit(todo.popleft())
            for task, value in runner.finished():
                if store is not None:
                    store.save(task.key, value, task.codec)
                ran.append(task.key)
                finish(task.key, value)
                finish_stored()
                while todo:  # its follow-ups
                    runner.submit(todo.popleft())
        finally:
            runner.close()
    return TaskRun(results={k: results[k] for k in order}, loaded=tuple(loaded), ran=tuple(ran))
