"""Where a search's tasks run and what a stopped run keeps: workers, Dask cluster, task store, progress."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from mjleg.errors import MjlegError


def cpus() -> int:
    """CPUs this process may run on (the default worker count)."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # not Linux
        return max(os.cpu_count() or 1, 1)


def add_executor_args(p: argparse.ArgumentParser) -> None:
    """``--cluster local:N`` / ``--scheduler ADDRESS``: run the tasks on Dask instead of the local pool."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--cluster", default=None, metavar="local:N",
                   help="run the tasks on a Dask LocalCluster of N worker processes (needs mjleg[cluster])")
    g.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the tasks on an existing Dask cluster, e.g. tcp://head:8786 (docs/cluster.md)")


def executor_from_args(args: argparse.Namespace):  # noqa: ANN201 - returns mjleg.runs.executors.ExecutorSpec
    from mjleg.runs.executors import ExecutorSpec, import_distributed, parse_cluster

    n = parse_cluster(args.cluster) if args.cluster is not None else None
    spec = ExecutorSpec(workers=args.workers, scheduler=args.scheduler, cluster_workers=n)
    if spec.kind == "dask":
        import_distributed()  # a clear error before any work when the extra is missing
        import logging

        # distributed logs every connection at INFO (and shutdown races with tracebacks); show them with -vv
        level = logging.DEBUG if getattr(args, "verbose", 0) >= 2 else logging.WARNING
        logging.getLogger("distributed").setLevel(level)
    return spec


@contextlib.contextmanager
def progress_bar(*, total: int, desc: str, unit: str, enabled: bool) -> Iterator[Callable[..., None]]:
    """A tqdm bar (with ETA) as ``step(n=1, postfix=None, total=None)`` (``total``: the bar grows to it when
    more work turns up); closed on exit. ``enabled=False``: no bar."""
    bar = None
    if enabled:
        from tqdm import tqdm

        bar = tqdm(total=total, desc=desc, unit=unit, dynamic_ncols=True)

    def step(n: int = 1, postfix: str | None = None, total: int | None = None) -> None:
        if bar is not None:
            if total is not None and total > bar.total:
                bar.total = total
            if postfix is not None:
                bar.set_postfix_str(postfix)
            bar.update(n)

    try:
        yield step
    finally:
        if bar is not None:
            bar.close()


def add_store_args(p: argparse.ArgumentParser, what: str) -> None:
    """``--fresh`` and ``--reuse-stale``: what a run may do with the finished ``what`` an earlier run left."""
    p.add_argument("--fresh", action="store_true",
                   help=f"discard the finished {what} an earlier run left in --out and start again (only "
                        "mjleg's own result files are removed; without --fresh or --resume such a folder is "
                        "refused)")
    p.add_argument("--reuse-stale", action="store_true",
                   help=f"with --resume: reuse finished {what} written by other mjleg code (another version "
                        "or code digest, see mjleg --version) instead of refusing them; recorded in the "
                        "result files")


def task_store(args: argparse.Namespace, folder: Path) -> Any:  # noqa: ANN401 - mjleg.runs.task_store.TaskStore
    """The task store in ``folder`` with ``--fresh`` / ``--reuse-stale`` (checked against ``--resume``)."""
    from mjleg.runs.task_store import TaskStore

    check_store_flags(args)
    return TaskStore(folder, fresh=args.fresh, reuse_stale=args.reuse_stale)


def check_store_flags(args: argparse.Namespace) -> None:
    """Refuse ``--fresh`` with ``--resume`` and ``--reuse-stale`` without it."""
    if args.fresh and args.resume:
        raise MjlegError("--fresh discards what --resume would reuse: give one of them")
    if args.reuse_stale and not args.resume:
        raise MjlegError("--reuse-stale only applies with --resume")


def stale_checkpoint(args: argparse.Namespace, ckpt: Path) -> list[dict[str, str]]:
    """``[{"file", "mjleg", "code"}]`` when ``--resume --reuse-stale`` continues a checkpoint written by other
    code (for the result's provenance; read before the run rewrites it), else ``[]``."""
    if not (args.resume and args.reuse_stale):
        return []
    from mjleg.optimise.swarm import checkpoint_producer

    who = checkpoint_producer(ckpt)
    return [] if who is None else [{"file": str(ckpt), "mjleg": who.version, "code": who.digest}]


def interrupted(store: Any, what: str) -> int:
    """Say what an interrupted task run kept (``store``: a TaskStore) and how to resume; exit code 130."""
    print(f"mjleg: interrupted; {len(store.keys())} finished {what} kept in {store.folder}, rerun the same "
          "command with --resume", file=sys.stderr)
    return 130
