"""The PSO loop (``pyswarms.backend``, global best) with seeded private RNG, checkpoints and resume.

pyswarms draws from NumPy's *global* random state; this module swaps a private state in around every pyswarms
call (and restores the caller's), stores it in the checkpoint, and so gives bit-identical results for the same
seed, for any worker count, and after a resume.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import hashlib
import io
import json
import logging
import os
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mjleg.errors import OptimiseError, StoreError
from mjleg.files import atomic_write_bytes
from mjleg.identity import CodeIdentity, code_identity, other_code_error
from mjleg.optimise.objective import (
    PENALTY_OFFSET,
    check_weight,
)
from mjleg.params import MAX_PARTICLES, MAX_SEED, MAX_STEPS, check_count
from mjleg.reading import ArchiveError, archive_array, archive_json, open_archive


# ----------------------------------------------------------------------------------------------------- PSO
@dataclasses.dataclass(frozen=True, kw_only=True)
class PSOSettings:
    """Swarm settings (global-best PSO with the Clerc–Kennedy constriction coefficients by default).

    Attributes:
        swarm_size: particles, ≥ 2.
        iterations: iterations (objective evaluations of the whole swarm), ≥ 1.
        seed: seed of the swarm's random state (same seed → same result, bit for bit).
        inertia: w [-]; cognitive: c1 [-]; social: c2 [-].
        velocity_clamp: largest velocity component in units of the bound width [-] (``None``: no clamp).
        boundary: pyswarms boundary strategy: ``nearest`` (default: a particle leaving the box lands on the
            bound, so optima on a bound, e.g. N_red = 150 without gearhead, are reachable) or ``reflective``.
    """

    swarm_size: int = 40
    iterations: int = 100
    seed: int = 0
    inertia: float = 0.7298
    cognitive: float = 1.49618
    social: float = 1.49618
    velocity_clamp: float | None = 0.25
    boundary: str = "nearest"

    def __post_init__(self) -> None:
        for name, low, high in (("swarm_size", 2, MAX_PARTICLES), ("iterations", 1, MAX_STEPS),
                                ("seed", 0, MAX_SEED)):
            check_count(name, getattr(self, name), low=low, high=high, error=OptimiseError)
        for name in ("inertia", "cognitive", "social"):
            check_weight(name, getattr(self, name))
        if self.velocity_clamp is not None and not (0.0 < float(self.velocity_clamp) <= 1.0):
            raise OptimiseError(f"velocity_clamp must be in (0, 1] or None, got {self.velocity_clamp!r}")
        if self.boundary not in ("reflective", "nearest"):
            raise OptimiseError(f"boundary must be 'reflective' or 'nearest', got {self.boundary!r}")

    def fingerprint_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d.pop("iterations")
        return d


log = logging.getLogger(__name__)

#: Share of the iterations :func:`convergence` looks back over (the last 20 %).
CONVERGENCE_FRACTION = 0.2


def convergence(best_costs: Sequence[float], fraction: float = CONVERGENCE_FRACTION) -> tuple[float, int]:
    """Relative improvement of the best cost over the last ``fraction`` of the iterations.

    With ``n`` iterations and ``m = max(1, round(fraction · n))``, the figure is
    ``(c[n−m] − c[n]) / max(|c[n−m]|, |c[n]|)``, where ``c[k]`` is the best cost after ``k`` iterations
    (``c[0]``: before the first, i.e. +inf). 0 means no improvement in the last ``m`` iterations (converged
    as far as this swarm can tell); 1 means the best cost was found (or became feasible) only then.

    Returns:
        ``(relative improvement [-], first iteration of the window)``; ``(nan, 0)`` for an empty history.
    """
    n = len(best_costs)
    if n == 0:
        return float("nan"), 0
    m = max(1, int(round(fraction * n)))
    start = n - m
    before = float(best_costs[start - 1]) if start >= 1 else float("inf")
    after = float(best_costs[-1])
    if before == after:
        return 0.0, start + 1
    if not (np.isfinite(before) and np.isfinite(after)):
        return 1.0, start + 1
    scale = max(abs(before), abs(after), 1e-12)
    return float((before - after) / scale), start + 1


@dataclasses.dataclass(frozen=True, kw_only=True)
class IterationRecord:
    """State after one iteration.

    Attributes:
        iteration: 1-based iteration number.
        best_cost: global best cost so far [-].
        best_position: global best parameter vector (physical units).
        iteration_best_cost: best cost of this iteration's positions [-].
        feasible_fraction: share of this iteration's particles below :data:`PENALTY_OFFSET` [-].
        elapsed_s: wall time since the start of this run (not counting earlier, resumed runs) [s].
    """

    iteration: int
    best_cost: float
    best_position: tuple[float, ...]
    iteration_best_cost: float
    feasible_fraction: float
    elapsed_s: float

    def to_dict(self, names: Sequence[str] | None = None) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["best_position"] = list(self.best_position)
        if names is not None:
            d["best_design"] = dict(zip(names, self.best_position, strict=True))
        return d


@dataclasses.dataclass(frozen=True, kw_only=True)
class PSORun:
    """Outcome of :func:`run_pso`.

    Attributes:
        best_position: best parameter vector (physical units).
        best_cost: its cost.
        history: one record per iteration (resumed iterations included).
        iterations: iterations completed.
        resumed_from: iteration the run resumed at (0: fresh start).
        wall_time_s: wall time of this call [s].
    """

    best_position: np.ndarray
    best_cost: float
    history: tuple[IterationRecord, ...]
    iterations: int
    resumed_from: int
    wall_time_s: float


@contextlib.contextmanager
def _pyswarms_logging_untouched() -> Iterator[None]:
    """Import and instantiate pyswarms objects without their logging side effects.

    Every pyswarms ``Reporter`` (created at import and by ``Star()`` and the handlers) calls
    ``logging.config.dictConfig`` on the *root* logger: INFO level, a stderr handler and a ``report.log`` file
    in the current directory. pyswarms reads the configuration from the file named by ``$LOG_CFG`` instead
    when it exists, so we point it at an incremental, empty configuration for the duration. The file lives
    only as long as the block (an ``atexit`` hook never runs in worker processes or after a kill, which left
    one ``mjleg-pyswarms-logging-*.yaml`` in the temp folder per run).
    """
    import tempfile

    fd, path = tempfile.mkstemp(prefix="mjleg-pyswarms-logging-", suffix=".yaml")
    saved = os.environ.get("LOG_CFG")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write("version: 1\nincremental: true\n")
        os.environ["LOG_CFG"] = path
        yield
    finally:
        if saved is None:
            os.environ.pop("LOG_CFG", None)
        else:
            os.environ["LOG_CFG"] = saved
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)


@contextlib.contextmanager
def _rng_scope(holder: list[Any]) -> Iterator[None]:
    """Run pyswarms with the private state ``holder[0]`` as NumPy's global state; store the advanced state."""
    saved = np.random.get_state()
    np.random.set_state(holder[0])
    try:
        yield
    finally:
        holder[0] = np.random.get_state()
        np.random.set_state(saved)


def checkpoint_stamp(total: int) -> dict[str, Any]:
    """Header fields every checkpoint (PSO, NSGA-II) carries: the code that wrote it and ``of``, the steps of
    the run (iterations, generations)."""
    me = code_identity()
    return {"mjleg": me.version, "code": me.digest, "of": total}


def _producer(header: Mapping[str, Any]) -> CodeIdentity:
    return CodeIdentity(version=str(header.get("mjleg", "before 0.2")), digest=str(header.get("code", "")))


def checkpoint_producer(path: Path) -> CodeIdentity | None:
    """Who wrote the checkpoint ``path`` if other code than this (``None``: this code, or no file)."""
    if not path.is_file():
        return None
    who = _producer(read_checkpoint(path)[1])
    return None if who == code_identity() else who


def guard_checkpoint(path: Path | None, *, resume: bool, fresh: bool, reuse_stale: bool, done_key: str,
                     total: int, unit: str) -> None:
    """The checks both optimisers make on an existing checkpoint before they run.

    ``resume``: refuse a checkpoint written by other code unless ``reuse_stale``. Otherwise refuse to
    overwrite the checkpoint of an unfinished run (``header[done_key]`` below its ``of``, else below
    ``total``) unless ``fresh``. An unreadable checkpoint is refused, or removed with ``fresh``.

    Raises:
        StoreError: as above, naming the file and the ways on.
        CheckpointError: the checkpoint cannot be read and ``fresh`` is not given.
    """
    if path is None or not os.path.lexists(path):
        return
    try:
        header = read_checkpoint(path)[1]
    except CheckpointError:
        if fresh:  # nothing in it to keep: the run replaces it
            log.warning("%s: not a readable checkpoint; --fresh replaces it", path)
            path.unlink()
            return
        raise
    if resume:
        who = _producer(header)
        who = None if who == code_identity() else who
        if who is not None and not reuse_stale:
            found = who.describe() if who.digest else f"mjleg {who.version}, without a code digest"
            raise other_code_error(str(path), "checkpoint", found,
                                   redo="rerun with --fresh instead of --resume to start again")
        if who is not None:
            log.warning("%s: --reuse-stale: continuing a checkpoint written by %s", path, who.describe())
        return
    done, of = header.get(done_key), header.get("of", total)
    if type(done) is int and type(of) is int and done < of and not fresh:
        when = datetime.datetime.fromtimestamp(path.stat().st_mtime).strftime("%Y-%m-%d %H:%M")
        raise StoreError(f"{path}: checkpoint of an unfinished run ({done} of {of} {unit}, written {when}); "
                         "add --resume to continue it, or --fresh to start again")


def _save_checkpoint(
    path: Path, swarm: Any, iteration: int, rng: Any, history: Sequence[Mapping[str, Any]], fingerprint: str,
    total: int,
) -> None:
    """Write the checkpoint; ``history``: the iteration records as JSON rows (kept by the caller as they come,
    so a save does not convert the whole history again)."""
    name, keys, pos, has_gauss, cached = rng
    header = {
        **checkpoint_stamp(total),
        "fingerprint": fingerprint,
        "iteration": iteration,
        "rng_name": name,
        "rng_pos": int(pos),
        "rng_has_gauss": int(has_gauss),
        "rng_cached": float(cached),
        "history": list(history),
    }
    buf = io.BytesIO()
    np.savez(
        buf,
        position=swarm.position,
        velocity=swarm.velocity,
        pbest_pos=swarm.pbest_pos,
        pbest_cost=swarm.pbest_cost,
        best_pos=swarm.best_pos,
        best_cost=np.array([swarm.best_cost]),
        rng_keys=np.asarray(keys, dtype=np.uint32),
        header=np.frombuffer(json.dumps(header).encode(), dtype=np.uint8),
    )
    atomic_write_bytes(path, buf.getvalue())


class CheckpointError(OptimiseError):
    """A checkpoint that cannot be read, or holds what no run of this problem writes."""


def read_checkpoint(path: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Arrays and JSON header of a checkpoint file (PSO or NSGA-II: NPZ with a JSON ``header`` array), read
    as untrusted input (:func:`mjleg.reading.open_archive`).

    Raises:
        CheckpointError: anything but a checkpoint (the message names the file and says --fresh replaces it).
    """
    try:
        with open_archive(path, what="checkpoint") as z:
            header = archive_json(z, "header")
            data = {k: archive_array(z, k) for k in z.files if k != "header"}
        if not isinstance(header, dict):
            raise ArchiveError("the header is not a JSON object")
    except ArchiveError as exc:
        raise CheckpointError(f"{path}: not a readable checkpoint ({exc}); --fresh replaces it") from None
    return data, header


def _checked(path: Path, data: Mapping[str, np.ndarray], header: Mapping[str, Any],
             arrays: Mapping[str, tuple[str, tuple[int, ...]]],
             fields: Mapping[str, tuple[type, ...]]) -> None:
    """Refuse a checkpoint whose arrays (``{name: (dtype, shape)}``) or header fields (``{name: types}``)
    are not what this run writes (a finite float where a float is expected)."""
    for name, (dtype, shape) in arrays.items():
        a = data.get(name)
        if a is None or a.dtype != np.dtype(dtype) or a.shape != shape:
            got = "missing" if a is None else f"{a.dtype} {a.shape}"
            raise CheckpointError(f"{path}: array {name}: expected {np.dtype(dtype)} {shape}, got {got}; "
                                  "--fresh replaces the checkpoint")
        if a.dtype.kind == "f" and name not in ("pbest_cost", "best_cost") and not np.isfinite(a).all():
            raise CheckpointError(f"{path}: array {name} holds non-finite values; --fresh replaces it")
    for name, types in fields.items():
        v = header.get(name)
        if not isinstance(v, types) or (isinstance(v, bool) and bool not in types):
            raise CheckpointError(f"{path}: header field {name}: expected {types}, got {type(v).__name__}; "
                                  "--fresh replaces the checkpoint")


def _load_checkpoint(path: Path, fingerprint: str, n: int, d: int) -> dict[str, Any]:
    data, header = read_checkpoint(path)
    if header.get("fingerprint") != fingerprint:
        raise OptimiseError(
            f"{path}: checkpoint belongs to a different optimisation (settings fingerprint "
            f"{header.get('fingerprint')}, this run {fingerprint}); --fresh starts again, or drop --resume"
        )
    shapes = {"position": ("f8", (n, d)), "velocity": ("f8", (n, d)), "pbest_pos": ("f8", (n, d)),
              "pbest_cost": ("f8", (n,)), "best_pos": ("f8", (d,)), "best_cost": ("f8", (1,)),
              "rng_keys": ("<u4", (624,))}
    fields = {"iteration": (int,), "history": (list,), "rng_name": (str,), "rng_pos": (int,),
              "rng_has_gauss": (int,), "rng_cached": (float, int)}
    _checked(path, data, header, shapes, fields)
    if sorted(data) != sorted(shapes):
        extra = sorted(set(data) - set(shapes))
        raise CheckpointError(f"{path}: unknown arrays {extra}; --fresh replaces the checkpoint")
    try:
        _records(header["history"])
    except (TypeError, KeyError, ValueError) as exc:
        raise CheckpointError(f"{path}: header field history: not this run's records ({exc}); --fresh "
                              "replaces the checkpoint") from None
    data["header"] = header
    return data


def checkpoint_history(path: str | Path) -> list[IterationRecord]:
    """Iteration records stored in a checkpoint (empty if the file does not exist)."""
    p = Path(path)
    if not p.exists():
        return []
    return _records(read_checkpoint(p)[1]["history"])


def _records(rows: Sequence[Mapping[str, Any]]) -> list[IterationRecord]:
    return [IterationRecord(**{**r, "best_position": tuple(r["best_position"])}) for r in rows]


def run_pso(
    objective: Callable[[np.ndarray], np.ndarray],
    lower: Sequence[float] | np.ndarray,
    upper: Sequence[float] | np.ndarray,
    *,
    settings: PSOSettings = PSOSettings(),
    checkpoint: str | Path | None = None,
    resume: bool = False,
    fingerprint: str = "",
    on_iteration: Callable[[IterationRecord], None] | None = None,
    fresh: bool = False,
    reuse_stale: bool = False,
) -> PSORun:
    """Minimise a vectorised ``objective`` over the box ``[lower, upper]`` with pyswarms' backend.

    Args:
        objective: maps positions ``(n, d)`` (physical units) to costs ``(n,)``.
        lower, upper: bounds ``(d,)``.
        settings: swarm settings (size, iterations, seed, coefficients).
        checkpoint: file written atomically after every iteration (swarm, iteration, RNG state, history).
        resume: continue from ``checkpoint`` if it exists (it must have the same ``fingerprint``); a
            resumed run reaches the same result, bit for bit, as an uninterrupted one.
        fingerprint: identifies the problem, to refuse resuming someone else's checkpoint.
        on_iteration: called with each :class:`IterationRecord` (progress, logging).
        fresh: without ``resume``, overwrite the checkpoint of an unfinished run (else refused).
        reuse_stale: with ``resume``, continue a checkpoint written by other code (else refused).

    Raises:
        OptimiseError: bad bounds or a checkpoint that does not match.
        StoreError: a checkpoint of other code on resume, or of an unfinished run without resume nor fresh
            (:func:`guard_checkpoint`).
    """
    with _pyswarms_logging_untouched():
        from pyswarms.backend.generators import create_swarm
        from pyswarms.backend.handlers import BoundaryHandler, VelocityHandler
        from pyswarms.backend.operators import compute_pbest
        from pyswarms.backend.topology import Star

    t_start = time.perf_counter()
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    if lo.shape != hi.shape or lo.ndim != 1 or not np.all(np.isfinite(lo)) or not np.all(lo < hi):
        raise OptimiseError(f"bounds must be finite 1-D arrays with lower < upper, got {lo} and {hi}")
    n, d = settings.swarm_size, lo.size
    fp = hashlib.sha256(
        json.dumps(
            [fingerprint, lo.tolist(), hi.tolist(), settings.fingerprint_dict()], sort_keys=True
        ).encode()
    ).hexdigest()[:16]
    unit = (np.zeros(d), np.ones(d))
    vmax = settings.velocity_clamp
    clamp = None if vmax is None else (-float(vmax), float(vmax))
    options = {"c1": settings.cognitive, "c2": settings.social, "w": settings.inertia}
    with _pyswarms_logging_untouched():
        topology = Star()
        bh, vh = BoundaryHandler(strategy=settings.boundary), VelocityHandler(strategy="unmodified")
    ckpt = Path(checkpoint) if checkpoint is not None else None
    guard_checkpoint(ckpt, resume=resume, fresh=fresh, reuse_stale=reuse_stale, done_key="iteration",
                     total=settings.iterations, unit="iterations")

    history: list[IterationRecord] = []
    rows: list[dict[str, Any]] = []  # the history as the checkpoint's JSON rows
    start_iteration = 0
    if resume and ckpt is not None and ckpt.exists():
        data = _load_checkpoint(ckpt, fp, n, d)
        h = data["header"]
        rng = [(h["rng_name"], data["rng_keys"], h["rng_pos"], h["rng_has_gauss"], h["rng_cached"])]
        with _rng_scope(rng):
            swarm = create_swarm(n, d, options=options, bounds=unit, clamp=clamp)
        rng = [(h["rng_name"], data["rng_keys"], h["rng_pos"], h["rng_has_gauss"], h["rng_cached"])]
        swarm.position, swarm.velocity = data["position"], data["velocity"]
        swarm.pbest_pos, swarm.pbest_cost = data["pbest_pos"], data["pbest_cost"]
        swarm.best_pos, swarm.best_cost = data["best_pos"], float(data["best_cost"][0])
        start_iteration = int(h["iteration"])
        history, rows = _records(h["history"]), list(h["history"])
        log.info("resuming from %s at iteration %d", ckpt, start_iteration)
    else:
        rng = [np.random.RandomState(settings.seed).get_state()]
        with _rng_scope(rng):
            swarm = create_swarm(n, d, options=options, bounds=unit, clamp=clamp)
        swarm.pbest_pos = swarm.position.copy()
        swarm.pbest_cost = np.full(n, np.inf)
        swarm.best_pos = swarm.position[0].copy()
        swarm.best_cost = np.inf

    for iteration in range(start_iteration, settings.iterations):
        cost = np.asarray(objective(lo + swarm.position * (hi - lo)), dtype=float)
        if cost.shape != (n,):
            raise OptimiseError(f"objective returned shape {cost.shape}, expected ({n},)")
        swarm.current_cost = np.where(np.isnan(cost), np.inf, cost)
        swarm.pbest_pos, swarm.pbest_cost = compute_pbest(swarm)
        swarm.best_pos, swarm.best_cost = topology.compute_gbest(swarm)
        swarm.best_pos = np.array(swarm.best_pos, copy=True)
        with _rng_scope(rng):
            swarm.velocity = topology.compute_velocity(swarm, clamp=clamp, vh=vh, bounds=unit)
            swarm.position = topology.compute_position(swarm, bounds=unit, bh=bh)
        record = IterationRecord(
            iteration=iteration + 1,
            best_cost=float(swarm.best_cost),
            best_position=tuple(float(v) for v in lo + swarm.best_pos * (hi - lo)),
            iteration_best_cost=float(np.min(swarm.current_cost)),
            feasible_fraction=float(np.mean(swarm.current_cost < PENALTY_OFFSET)),
            elapsed_s=time.perf_counter() - t_start,
        )
        history.append(record)
        if ckpt is not None:
            rows.append(dataclasses.asdict(record))
            _save_checkpoint(ckpt, swarm, iteration + 1, rng[0], rows, fp, settings.iterations)
        if on_iteration is not None:
            on_iteration(record)

    return PSORun(
        best_position=lo + swarm.best_pos * (hi - lo),
        best_cost=float(swarm.best_cost),
        history=tuple(history),
        iterations=max(settings.iterations, start_iteration),
        resumed_from=start_iteration,
        wall_time_s=time.perf_counter() - t_start,
    )
