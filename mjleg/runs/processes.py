"""Worker processes of a local pool: how they start and how each is set up."""

from __future__ import annotations

import contextlib
import os
from multiprocessing import get_context
from typing import Any


def mp_context() -> Any:
    """``fork`` where available (no ``__main__`` guard needed in user scripts, fast start), else ``spawn``."""
    import multiprocessing

    return get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn")


def _exit_quietly(signum: int, frame: Any) -> None:  # noqa: ANN401 - a frame
    """Ctrl-C in a task's worker: end the process at once (exit 130, no ``KeyboardInterrupt`` traceback)."""
    os._exit(130)


def prepare_worker_process(*, ignore_interrupt: bool = True) -> None:
    """Set up a worker process (pool initializer): one BLAS thread, Ctrl-C left to the parent (if
    ``ignore_interrupt``; otherwise Ctrl-C ends the worker at once and quietly), die with the parent.

    A forked worker inherits the parent's BLAS thread pool (environment variables set after NumPy was imported
    do not change it); two workers with two BLAS threads each on two cores slowed a PSO iteration 3.8×
    through oversubscription (0.66 s → 2.5 s mean per iteration, 40 particles), hence ``threadpoolctl``.
    Ctrl-C goes to the parent only (it keeps the last checkpoint and stops the pool); a worker whose parent
    dies (kill) is terminated by the kernel instead of lingering (Linux ``prctl(PR_SET_PDEATHSIG)``).
    """
    import signal

    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)
    if ignore_interrupt:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    else:  # stop at once, without a traceback of its own: the parent says what was kept
        signal.signal(signal.SIGINT, _exit_quietly)
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL("libc.so.6").prctl(1, signal.SIGTERM)
