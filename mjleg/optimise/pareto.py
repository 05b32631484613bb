"""Trade-off fronts: NSGA-II (pymoo) on the optimiser's batched MuJoCo objective.

Two objectives, both minimised, from the same per-design metrics as :mod:`mjleg.optimise.optimiser`
(:func:`~mjleg.optimise.objective.joint_metrics` through a
:class:`~mjleg.optimise.evaluator.RolloutEvaluator`):
the electrical energy per stride of the optimised joint [J] and its filtered peak electrical power [W]. The
constraints are the optimiser's (voltage, RMS torque, motor and gearhead speed, winding temperature, with the
same relaxations), given to pymoo as inequality constraints ``g_c = value/limit − 1 ≤ 0`` (clipped at 0), so
NSGA-II ranks feasible designs first and infeasible ones by their total violation, as the PSO's penalty does.

Why pymoo's NSGA-II: it is the reference elitist multi-objective GA (Deb et al. 2002) with constraint
handling by feasibility first, pymoo is maintained, pure Python on NumPy, and its ask-and-tell interface lets
the whole population go to one batched MuJoCo evaluation per generation (a bank of legs per worker, as the
PSO's swarm); its random state is a private ``numpy.random.Generator`` seeded per run. For two objectives
NSGA-II's crowding distance spreads the front well; many-objective variants (NSGA-III, MOEA/D) gain only
beyond three.

The front reported is the non-dominated subset of *every feasible design evaluated* (the archive), not only
of the last population. Checkpoints (NPZ, no pickle) store every generation's design vectors and metrics; a
resumed run replays the stored generations through a freshly seeded NSGA-II without simulating them, which
restores the algorithm's state exactly, then continues: same seed, same front, interrupted or not.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mjleg.electrical.pipeline import to_jsonable
from mjleg.errors import OptimiseError
from mjleg.files import atomic_write_bytes, atomic_write_text
from mjleg.motors import paper_name
from mjleg.optimise.evaluator import RolloutEvaluator
from mjleg.optimise.objective import Problem, check_weight, constraint_violations
from mjleg.optimise.swarm import CheckpointError, checkpoint_stamp, guard_checkpoint, read_checkpoint
from mjleg.params import MAX_PARTICLES, MAX_SEED, MAX_STEPS, check_count
from mjleg.sim.gait import Gait

__all__ = [
    "OBJECTIVES",
    "ParetoSettings",
    "GenerationRecord",
    "ParetoResult",
    "run_pareto",
    "non_dominated",
    "front_distance",
    "optimum_distance",
    "plot_front",
    "write_outputs",
]

#: The two objectives: metric name and unit.
OBJECTIVES: tuple[tuple[str, str], ...] = (("electrical_energy", "J"), ("peak_electrical_power", "W"))
#: Objective value given to a design whose rollout failed (non-finite metrics): worse than any real design.
FAILED_OBJECTIVE = 1e12


@dataclasses.dataclass(frozen=True, kw_only=True)
class ParetoSettings:
    """NSGA-II settings.

    Attributes:
        population: designs per generation, ≥ 4.
        generations: generations (one batched evaluation each), ≥ 1.
        seed: seed of the algorithm's random generator (same seed → same front).
        crossover_eta, mutation_eta: distribution indices of pymoo's SBX crossover and polynomial
            mutation [-].
        crossover_prob: SBX probability per mating [-].
        bound_snap: a design coordinate within this fraction of its range from a bound is set onto the bound
            [-], in [0, 0.1) (default 0.01; 0 disables). The feasible set can be a face of the box: the
            gearhead-speed limit applies only with a gearhead (N_red > 150), so many feasible knee designs
            have N_red = 150 exactly, which a continuous sampler never draws (the PSO reaches it with its
            ``nearest`` boundary handling).
    """

    population: int = 40
    generations: int = 50
    seed: int = 0
    crossover_eta: float = 15.0
    crossover_prob: float = 0.9
    mutation_eta: float = 20.0
    bound_snap: float = 0.01

    def __post_init__(self) -> None:
        for name, low, high in (("population", 4, MAX_PARTICLES), ("generations", 1, MAX_STEPS),
                                ("seed", 0, MAX_SEED)):
            check_count(f"ParetoSettings.{name}", getattr(self, name), low=low, high=high,
                        error=OptimiseError)
        for name in ("crossover_eta", "mutation_eta"):
            if check_weight(f"ParetoSettings.{name}", getattr(self, name)) == 0.0:
                raise OptimiseError(f"ParetoSettings.{name} must be > 0")
        if not 0.0 <= float(self.bound_snap) < 0.1:
            raise OptimiseError(f"ParetoSettings.bound_snap must be in [0, 0.1), got {self.bound_snap!r}")
        if not 0.0 <= float(self.crossover_prob) <= 1.0:
            raise OptimiseError(
                f"ParetoSettings.crossover_prob must be in [0, 1], got {self.crossover_prob!r}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class GenerationRecord:
    """One generation: designs ``x`` (physical units, ``(n, d)``) and their metrics (arrays ``(n,)``)."""

    generation: int
    x: np.ndarray
    metrics: dict[str, np.ndarray]


@dataclasses.dataclass(frozen=True, kw_only=True)
class ParetoResult:
    """Outcome of :func:`run_pareto`.

    Attributes:
        problem, settings: what was run.
        x: designs on the front ``(m, d)`` sorted by energy; objectives: their ``(m, 2)`` objective values
            (:data:`OBJECTIVES` order); metrics: every metric of the front's designs (arrays ``(m,)``).
        archive_x, archive_objectives, archive_feasible: every design evaluated.
        generations: generations completed; resumed_from: generation a resumed run started at.
        wall_time_s: wall time of this call [s] (replayed generations cost ~nothing).
    """

    problem: Problem
    settings: ParetoSettings
    x: np.ndarray
    objectives: np.ndarray
    metrics: dict[str, np.ndarray]
    archive_x: np.ndarray
    archive_objectives: np.ndarray
    archive_feasible: np.ndarray
    generations: int
    resumed_from: int
    wall_time_s: float

    def rows(self) -> list[dict[str, float]]:
        """One dict per front design: parameters, objectives and constraint metrics (SI units)."""
        names = self.problem.space.names
        out = []
        for i in range(len(self.x)):
            row = {n: float(v) for n, v in zip(names, self.x[i], strict=True)}
            row.update({k: float(v[i]) for k, v in self.metrics.items()})
            out.append(row)
        return out

    def csv_text(self) -> str:
        """The front as CSV (header: parameter names, then metric names with their units in ``METRICS``)."""
        rows = self.rows()
        if not rows:
            return ",".join(self.problem.space.names) + "\n"
        header = list(rows[0])
        lines = [",".join(header)]
        lines += [",".join(repr(r[h]) for h in header) for r in rows]
        return "\n".join(lines) + "\n"

    def to_dict(self) -> dict[str, Any]:
        """JSON-able summary with provenance."""
        from importlib.metadata import version

        import mujoco

        from mjleg import __version__

        p = self.problem
        return {
            "joint": p.joint,
            "config": p.space.config.value,
            "motor": p.space.motor,
            "objectives": [f"{n} [{u}]" for n, u in OBJECTIVES],
            "front": self.rows(),
            "evaluated": int(len(self.archive_x)),
            "feasible_evaluated": int(np.count_nonzero(self.archive_feasible)),
            "relax": dict(p.relax),
            "supply_voltage_V": p.supply_voltage,
            "nsga2": {**dataclasses.asdict(self.settings), "generations_done": self.generations,
                      "resumed_from": self.resumed_from, "timestep_s": p.timestep,
                      "fingerprint": p.fingerprint()},
            "seed": self.settings.seed,
            "versions": {"mjleg": __version__, "mujoco": mujoco.__version__, "pymoo": version("pymoo"),
                         "numpy": np.__version__},
            "wall_time_s": self.wall_time_s,
        }


def non_dominated(objectives: np.ndarray) -> np.ndarray:
    """Boolean mask of the rows of ``objectives`` (``(n, k)``, minimised) that no other row dominates.

    Row ``a`` dominates ``b`` if ``a ≤ b`` in every objective and ``a < b`` in one. Duplicated rows are kept
    once (the first).
    """
    f = np.asarray(objectives, dtype=float)
    n = len(f)
    keep = np.ones(n, bool)
    for i in range(n):
        if not keep[i]:
            continue
        le = np.all(f <= f[i], axis=1)
        lt = np.any(f < f[i], axis=1)
        if np.any(le & lt):
            keep[i] = False
            continue
        same = np.flatnonzero(np.all(f == f[i], axis=1))
        keep[same[same > i]] = False
    return keep


def front_distance(
    front: np.ndarray, point: Sequence[float], *, scale: Sequence[float] | None = None
) -> float:
    """Distance from ``point`` to the boundary of the region ``front`` dominates (2 objectives, minimised).

    The boundary is the front's attainment staircase (segments between consecutive front points, extended
    to infinity beyond the ends). Each objective is divided by ``scale`` (default: the front's range, or 1 if
    that is 0), so the distance is in fractions of the front's extent; 0 means the point lies on the front.
    """
    f = np.asarray(front, dtype=float)
    if f.ndim != 2 or f.shape[1] != 2 or len(f) == 0:
        raise OptimiseError(f"front must be a non-empty (m, 2) array, got shape {f.shape}")
    s = np.asarray(scale, dtype=float) if scale is not None else np.ptp(f, axis=0)
    s = np.where(s > 0.0, s, 1.0)
    f = f[np.argsort(f[:, 0])] / s
    q = np.asarray(point, dtype=float) / s
    # staircase vertices: f0, (f1.x, f0.y), f1, (f2.x, f1.y), ... plus rays up from f0 and right from f_last
    verts = [f[0]]
    for a, b in zip(f[:-1], f[1:], strict=True):
        verts += [np.array([b[0], a[1]]), b]
    pts = np.array(verts)
    segments = [(pts[i], pts[i + 1]) for i in range(len(pts) - 1)]
    big = 1e9
    segments += [(f[0] + [0.0, big], f[0]), (f[-1], f[-1] + [big, 0.0])]
    best = math.inf
    for a, b in segments:
        ab = b - a
        t = 0.0 if not np.any(ab) else float(np.clip(np.dot(q - a, ab) / np.dot(ab, ab), 0.0, 1.0))
        best = min(best, float(np.linalg.norm(q - (a + t * ab))))
    return best


def optimum_distance(result: ParetoResult, point: Sequence[float]) -> float:
    """:func:`front_distance` of ``point`` with each objective scaled by the range of every feasible design
    evaluated and the point (so a front of a few close designs does not inflate the distance)."""
    f = np.vstack([result.archive_objectives[result.archive_feasible], np.asarray(point, dtype=float)])
    return front_distance(result.objectives, point, scale=np.ptp(f, axis=0))


def _objectives(metrics: Mapping[str, np.ndarray]) -> np.ndarray:
    f = np.column_stack([np.asarray(metrics[name], dtype=float) for name, _ in OBJECTIVES])
    return np.where(np.isfinite(f), f, FAILED_OBJECTIVE)


def _constraints(problem: Problem, metrics: Mapping[str, np.ndarray]) -> np.ndarray:
    viol = constraint_violations(problem, metrics)
    g = np.column_stack([viol[c] for c in problem.limit_set.constraints])
    bad = ~np.all(np.isfinite(_raw_objectives(metrics)), axis=1)
    g[bad] = np.maximum(g[bad], 1e3)
    return g


def _raw_objectives(metrics: Mapping[str, np.ndarray]) -> np.ndarray:
    return np.column_stack([np.asarray(metrics[name], dtype=float) for name, _ in OBJECTIVES])


def _fingerprint(problem: Problem, settings: ParetoSettings) -> str:
    s = dataclasses.asdict(settings)
    s.pop("generations")
    return hashlib.sha256(json.dumps([problem.fingerprint(), s], sort_keys=True).encode()).hexdigest()[:16]


def _save_checkpoint(path: Path, fingerprint: str, records: Sequence[GenerationRecord], total: int) -> None:
    arrays: dict[str, np.ndarray] = {}
    for r in records:
        arrays[f"g{r.generation}/x"] = r.x
        for k, v in r.metrics.items():
            arrays[f"g{r.generation}/m/{k}"] = v
    header = {**checkpoint_stamp(total), "fingerprint": fingerprint, "generations": len(records)}
    arrays["header"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())


def _load_checkpoint(path: Path, fingerprint: str, *, dims: int, total: int) -> list[GenerationRecord]:
    """The generations of the checkpoint ``path``, each checked: ``x`` a finite float64 ``(rows, dims)``
    array, each metric a float64 ``(rows,)`` array, no other array; at most ``total`` generations."""
    data, header = read_checkpoint(path)
    if header.get("fingerprint") != fingerprint:
        raise OptimiseError(
            f"{path}: checkpoint belongs to a different pareto run (fingerprint {header.get('fingerprint')}, "
            f"this run {fingerprint}); --fresh starts again, or drop --resume"
        )
    n = header.get("generations")
    if type(n) is not int or not 0 <= n <= total:
        raise CheckpointError(f"{path}: header field generations = {n!r}, expected 0 to {total}; --fresh "
                              "replaces the checkpoint")
    out, used = [], set()
    for g in range(1, n + 1):
        x, prefix = data.get(f"g{g}/x"), f"g{g}/m/"
        metrics = {k[len(prefix):]: v for k, v in data.items() if k.startswith(prefix)}
        rows = -1 if x is None or x.ndim != 2 else x.shape[0]
        bad = (x is None or x.dtype != np.float64 or x.shape != (rows, dims) or not np.isfinite(x).all()
               or any(v.dtype != np.float64 or v.shape != (rows,) for v in metrics.values()))
        if bad or not metrics:
            raise CheckpointError(f"{path}: generation {g}: its designs or metrics are not this run's "
                                  f"(float64, {dims} parameters, one metric value per design); --fresh "
                                  "replaces it")
        used |= {f"g{g}/x", *(prefix + k for k in metrics)}
        out.append(GenerationRecord(generation=g, x=x, metrics=metrics))
    if set(data) - used:
        raise CheckpointError(f"{path}: unknown arrays {sorted(set(data) - used)[:5]}; --fresh replaces it")
    return out


def run_pareto(
    problem: Problem,
    gait: Gait | None = None,
    *,
    settings: ParetoSettings = ParetoSettings(),
    workers: int = 1,
    checkpoint: str | Path | None = None,
    resume: bool = False,
    on_generation: Callable[[int, int], None] | None = None,
    evaluator: Any = None,
    fresh: bool = False,
    reuse_stale: bool = False,
) -> ParetoResult:
    """Run NSGA-II on ``problem`` and return the energy–peak-power front.

    Args:
        problem: from :func:`~mjleg.optimise.objective.make_problem` (the same constraints and relaxations as
            ``mjleg optimize``; the weights are not used).
        gait: the reference stride (not needed when ``evaluator`` is given).
        settings: NSGA-II settings.
        workers: processes evaluating a generation (the front does not depend on it).
        checkpoint: NPZ file rewritten after every generation; resume: continue from it.
        on_generation: progress callback ``(generation, generations)``.
        evaluator: any object with ``metrics(x) -> {metric: (n,)}`` for physical design vectors (e.g. an open
            :class:`RolloutEvaluator` or a multi-gait evaluator); it is not closed here.
        fresh, reuse_stale: what may happen to an existing checkpoint (as for
            :func:`~mjleg.optimise.swarm.run_pso`, :func:`~mjleg.optimise.swarm.guard_checkpoint`).

    Raises:
        OptimiseError: bad settings or a checkpoint of another run.
        StoreError: a checkpoint of other code on resume, or of an unfinished run without resume nor fresh.
    """
    try:
        from pymoo.algorithms.moo.nsga2 import NSGA2
        from pymoo.core.evaluator import Evaluator
        from pymoo.core.problem import Problem as PymooProblem
        from pymoo.core.repair import Repair
        from pymoo.operators.crossover.sbx import SBX
        from pymoo.operators.mutation.pm import PM
        from pymoo.problems.static import StaticProblem
    except ImportError as exc:
        raise OptimiseError(f"mjleg pareto needs pymoo: pip install 'mjleg[pareto]' ({exc})") from None

    t0 = time.perf_counter()
    lo, hi = problem.space.lower, problem.space.upper
    d = lo.size
    n_constraints = len(problem.limit_set.constraints)
    unit = PymooProblem(n_var=d, n_obj=len(OBJECTIVES), n_ieq_constr=n_constraints, xl=0.0, xu=1.0)
    snap = float(settings.bound_snap)

    class SnapToBounds(Repair):
        """Coordinates (normalised to [0, 1]) within ``bound_snap`` of a bound go onto the bound."""

        def _do(self, problem: Any, X: np.ndarray, **kwargs: Any) -> np.ndarray:  # noqa: N803 - pymoo's name
            X = np.clip(np.asarray(X, dtype=float), 0.0, 1.0)  # noqa: N806
            return np.where(X < snap, 0.0, np.where(X > 1.0 - snap, 1.0, X))

    algorithm = NSGA2(
        pop_size=settings.population,
        crossover=SBX(eta=settings.crossover_eta, prob=settings.crossover_prob),
        mutation=PM(eta=settings.mutation_eta),
        repair=SnapToBounds(),
        eliminate_duplicates=True,
    )
    algorithm.setup(unit, termination=("n_gen", settings.generations), seed=settings.seed, verbose=False)
    fp = _fingerprint(problem, settings)
    ckpt = Path(checkpoint) if checkpoint is not None else None
    guard_checkpoint(ckpt, resume=resume, fresh=fresh, reuse_stale=reuse_stale, done_key="generations",
                     total=settings.generations, unit="generations")
    dims = len(problem.space.names)
    stored = (_load_checkpoint(ckpt, fp, dims=dims, total=settings.generations)
              if resume and ckpt is not None and ckpt.exists() else [])
    if evaluator is None and gait is None:
        raise OptimiseError("run_pareto needs a gait or an evaluator")
    own = evaluator is None
    ev = evaluator if not own else RolloutEvaluator(problem, gait, swarm_size=settings.population,
                                                      workers=workers)
    records: list[GenerationRecord] = []
    try:
        while algorithm.has_next():
            pop = algorithm.ask()
            u = pop.get("X")
            x = lo + u * (hi - lo)
            g = len(records) + 1
            if g <= len(stored):
                rec = stored[g - 1]
                if rec.x.shape != x.shape or not np.allclose(rec.x, x, rtol=0.0, atol=1e-12 * np.max(hi)):
                    raise OptimiseError(f"{ckpt}: generation {g} of the checkpoint does not match the replay")
                metrics = rec.metrics
            else:
                metrics = {k: np.asarray(v, dtype=float) for k, v in ev.metrics(x).items()}
            records.append(GenerationRecord(generation=g, x=x, metrics=metrics))
            if ckpt is not None and g > len(stored):
                _save_checkpoint(ckpt, fp, records, settings.generations)
            static = StaticProblem(unit, F=_objectives(metrics), G=_constraints(problem, metrics))
            Evaluator().eval(static, pop)
            algorithm.tell(infills=pop)
            if on_generation is not None:
                on_generation(g, settings.generations)
    finally:
        if own:
            ev.close()
    return _result(problem, settings, records, resumed_from=min(len(stored), len(records)),
                   wall=time.perf_counter() - t0)


def _result(problem: Problem, settings: ParetoSettings, records: Sequence[GenerationRecord], *,
            resumed_from: int, wall: float) -> ParetoResult:
    x = np.concatenate([r.x for r in records])
    keys = records[0].metrics.keys()
    metrics = {k: np.concatenate([r.metrics[k] for r in records]) for k in keys}
    f = _raw_objectives(metrics)
    feasible = np.all(_constraints(problem, metrics) <= 0.0, axis=1) & np.all(np.isfinite(f), axis=1)
    idx = np.flatnonzero(feasible)
    front = idx[non_dominated(f[idx])] if idx.size else idx
    front = front[np.argsort(f[front, 0])]
    return ParetoResult(
        problem=problem,
        settings=settings,
        x=x[front],
        objectives=f[front],
        metrics={k: v[front] for k, v in metrics.items()},
        archive_x=x,
        archive_objectives=f,
        archive_feasible=feasible,
        generations=len(records),
        resumed_from=resumed_from,
        wall_time_s=wall,
    )


def _front_view(front: np.ndarray, optimum: Mapping[str, Any] | None
                ) -> tuple[tuple[float, float], ...] | None:
    """The axes' ranges of a front plot: the front's energy and power (and the optimum's), padded by a
    tenth of the span or 2 % of the value, whichever is larger; ``None`` for an empty front."""
    if not len(front):
        return None
    pts = np.asarray(front, dtype=float)
    if optimum is not None:
        star = [float(optimum["electrical_energy"]), float(optimum["peak_electrical_power"])]
        pts = np.vstack([pts, [star]])
    out = []
    for k in range(2):
        lo, hi = float(pts[:, k].min()), float(pts[:, k].max())
        pad = max(0.1 * (hi - lo), 0.02 * max(abs(lo), abs(hi)), 1e-9)
        out.append((lo - pad, hi + pad))
    return tuple(out)


def plot_front(result: ParetoResult, path: str | Path, *, optimum: Mapping[str, Any] | None = None) -> Path:
    """PNG of the front over every feasible design evaluated; ``optimum`` marks a weighted-sum optimum.

    Args:
        result: the front.
        path: PNG file (written atomically).
        optimum: ``{"electrical_energy": J, "peak_electrical_power": W, "energy_weight": 1/J,
            "power_weight": 1/W}`` (e.g. from a ``mjleg optimize`` result); its iso-cost line is drawn too.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = result.problem
    fig, ax = plt.subplots(figsize=(7, 4.8))
    feas = result.archive_feasible
    f = result.objectives
    points = result.archive_objectives[feas]
    view = _front_view(f, optimum)
    outside = 0 if view is None else int(np.count_nonzero(
        (points[:, 0] < view[0][0]) | (points[:, 0] > view[0][1])
        | (points[:, 1] < view[1][0]) | (points[:, 1] > view[1][1])))
    beyond = f"; {outside} beyond the axes" if outside else ""
    ax.scatter(points[:, 0], points[:, 1], s=8, c="0.75",
               label=f"feasible designs evaluated ({len(points)}{beyond})")
    if len(f):
        ax.step(f[:, 0], f[:, 1], where="post", color="C0", lw=1)
        ax.plot(f[:, 0], f[:, 1], "o", color="C0", ms=4, label=f"front ({len(f)} designs)")
    if view is not None:  # the front's own range with the optimum in view, not every design evaluated
        ax.set_xlim(view[0])
        ax.set_ylim(view[1])
    if optimum is not None:
        e, pk = float(optimum["electrical_energy"]), float(optimum["peak_electrical_power"])
        where = (f"distance {optimum_distance(result, (e, pk)):.3f} to the front" if len(f)
                 else "no front to compare with")
        ax.plot([e], [pk], "*", color="C3", ms=14, label=f"weighted-sum optimum ({where})")
        we, wp = float(optimum.get("energy_weight", 0.0)), float(optimum.get("power_weight", 0.0))
        if we > 0.0 and wp > 0.0:
            xlim, ylim = ax.get_xlim(), ax.get_ylim()
            xs = np.array(xlim)
            ax.plot(xs, pk + (we / wp) * (e - xs), "--", color="C3", lw=0.8,
                    label=f"iso-cost {we:g}/J·E + {wp:g}/W·P")
            ax.set_xlim(xlim)
            ax.set_ylim(ylim)
    ax.set_xlabel("electrical energy per stride [J]")
    ax.set_ylabel("filtered peak electrical power [W]")
    ax.set_title(f"{p.joint} {p.space.config.value} ({paper_name(p.space.motor)}): NSGA-II "
                 f"{result.settings.population} × {result.generations}, seed {result.settings.seed}")
    ax.grid(alpha=0.3)
    if not len(f):
        ax.text(0.5, 0.04, f"EMPTY FRONT: no feasible design among the {len(feas)} evaluated\n"
                f"under the {p.limits!r} limits (relax a limit, move the bounds or add generations)",
                transform=ax.transAxes, ha="center", va="bottom", fontsize=10, color="C3",
                bbox={"facecolor": "white", "edgecolor": "C3", "alpha": 0.9})
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def write_outputs(result: ParetoResult, stem: str | Path, *,
                  optimum: Mapping[str, Any] | None = None,
                  extra: Mapping[str, Any] | None = None) -> dict[str, Path]:
    """Write ``<stem>.csv`` (the front), ``<stem>.png`` and ``<stem>.json`` (summary with provenance;
    ``extra``: more top-level keys, e.g. the run configuration and gait provenance)."""
    stem = Path(stem)
    summary = {**result.to_dict(), **dict(extra or {})}
    if optimum is not None and len(result.objectives):
        point = (optimum["electrical_energy"], optimum["peak_electrical_power"])
        summary["weighted_sum_optimum"] = {**dict(optimum), "front_distance": optimum_distance(result, point)}
    return {
        "csv": atomic_write_text(stem.with_suffix(".csv"), result.csv_text()),
        "png": plot_front(result, stem.with_suffix(".png"), optimum=optimum),
        "json": atomic_write_text(stem.with_suffix(".json"), json.dumps(to_jsonable(summary), indent=2,
                                                                          allow_nan=False)),
    }

