"""Where coarse tasks run and how their results are kept: a local process pool or a Dask cluster behind one
executor seam, and the data-only task store that lets a stopped run resume.

Front door: :func:`mjleg.runs.executors.run_tasks` (with :class:`~mjleg.runs.executors.ExecutorSpec`) and
:class:`mjleg.runs.task_store.TaskStore`.

Layer 3, beside :mod:`mjleg.checks`. May import the foundations only (it knows nothing of what a task
computes); never :mod:`mjleg.sim` and above.
"""
