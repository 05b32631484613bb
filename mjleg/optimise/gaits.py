"""Designs across several gaits: a weighted gait set, a multi-gait objective and the robustness table.

One design is optimised on a weighted set of strides (different subjects, speeds, conditions): each gait has
its own batched MuJoCo evaluator (:class:`~mjleg.optimise.evaluator.RolloutEvaluator`), and the metrics of a
design vector are combined so that the optimiser's cost (:func:`~mjleg.optimise.objective.evaluate_cost`)
becomes

* objective: the weighted mean over the gaits of ``energy_weight · E + power_weight · P`` (it is linear in the
  metrics, so it equals the objective of the weighted-mean energy and peak power);
* constraints: on the worst gait (each constraint metric is the maximum over the gaits; the limits depend on
  the design only).

The embedded Winter (2009) stride is one gait. :func:`gait_variants` derives honest *variants* of a stride:
the same kinematics scaled to another subject mass (moments × m/m_data) or stride period (time × T/T_data:
the same angles at another cadence, velocities and accelerations scaled, not a measured faster gait). Real
multi-condition data (several CSV files, or a folder of them) are the user's to bring.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mjleg.datasets import dataset_source, open_gait_source
from mjleg.electrical.feasibility import FEASIBILITY_METRICS
from mjleg.errors import GaitError
from mjleg.optimise.evaluator import RolloutEvaluator
from mjleg.optimise.objective import Problem, constraint_reports, evaluate_cost
from mjleg.sim.gait import Gait, load_gait
from mjleg.sim.trace import StrideTrace

__all__ = [
    "GaitSet",
    "gait_files",
    "gait_variants",
    "MultiGaitEvaluator",
    "make_evaluator",
    "RobustnessRow",
    "robustness_table",
    "format_robustness",
    "robustness_csv",
    "combine_metrics",
]

#: Metrics whose worst (largest) value over the gaits counts: the constraint metrics.
WORST_METRICS: tuple[str, ...] = tuple(m for m in FEASIBILITY_METRICS if m != "reduction")


@dataclasses.dataclass(frozen=True, kw_only=True)
class GaitSet:
    """Gaits with names and weights (normalised to sum 1).

    Attributes:
        gaits: the strides; names: one label each (unique); weights: > 0 each, normalised at construction.
    """

    gaits: tuple[Gait, ...]
    names: tuple[str, ...]
    weights: tuple[float, ...]

    def __post_init__(self) -> None:
        n = len(self.gaits)
        if n == 0:
            raise GaitError("a gait set needs at least one gait")
        if len(self.names) != n or len(self.weights) != n:
            raise GaitError(f"a gait set needs one name and one weight per gait: {n} gaits, "
                            f"{len(self.names)} names, {len(self.weights)} weights")
        if len(set(self.names)) != n:
            raise GaitError(f"gait names must be unique, got {list(self.names)}")
        w = [float(v) for v in self.weights]
        if not all(math.isfinite(v) and v > 0.0 for v in w):
            raise GaitError(f"gait weights must be finite and > 0, got {w}")
        total = sum(w)
        object.__setattr__(self, "weights", tuple(v / total for v in w))

    @classmethod
    def single(cls, gait: Gait, name: str = "gait") -> GaitSet:
        return cls(gaits=(gait,), names=(name,), weights=(1.0,))

    def __len__(self) -> int:
        return len(self.gaits)


def gait_files(paths: Sequence[str | Path]) -> list[Path]:
    """The CSV files named by ``paths`` (a folder stands for its ``*.csv`` files, sorted by name); a dataset
    source (``FILE.parquet#...``, ``SUBJECT_DIR#...``, :mod:`mjleg.datasets`) is kept as given.

    Raises:
        GaitError: a path does not exist, or a folder holds no CSV file.
    """
    out: list[Path] = []
    for p in map(Path, paths):
        if dataset_source(p) is not None:
            out.append(p)  # a dataset and its selector: checked when read
        elif p.is_dir():
            found = sorted(p.glob("*.csv"))
            if not found:
                raise GaitError(f"{p}: gait folder holds no *.csv file")
            out += found
        elif p.exists():
            out.append(p)
        else:
            raise GaitError(f"{p}: no such gait file or folder")
    return out


def gait_variants(
    *, masses_kg: Sequence[float] = (), periods_s: Sequence[float] = (), base_mass_kg: float = 75.0,
    base_period_s: float = 1.06, path: str | Path | None = None, **load_kwargs: Any,
) -> GaitSet:
    """The stride at ``path`` (default: the embedded Winter 2009 stride) at the base mass and period, plus one
    variant per extra subject mass and per extra stride period (the other held at its base value).

    The variants are the same measured stride rescaled (see the module docstring), named e.g. ``m90kg`` and
    ``T0.95s``; equal weights.
    """
    specs = [("base", base_mass_kg, base_period_s)]
    specs += [(f"m{m:g}kg", float(m), base_period_s) for m in masses_kg]
    specs += [(f"T{t:g}s", base_mass_kg, float(t)) for t in periods_s]
    data = open_gait_source(path)
    gaits = tuple(load_gait(data, subject_mass_kg=m, period_s=t, **load_kwargs) for _, m, t in specs)
    return GaitSet(gaits=gaits, names=tuple(s[0] for s in specs), weights=(1.0,) * len(specs))


def combine_metrics(
    per_gait: Sequence[Mapping[str, np.ndarray]], weights: Sequence[float]
) -> dict[str, np.ndarray]:
    """Weighted mean of every metric over the gaits, except :data:`WORST_METRICS` (maximum) and ``reduction``
    (the design's, identical on every gait). A non-finite value on any gait stays non-finite."""
    out: dict[str, np.ndarray] = {}
    for key in per_gait[0]:
        stack = np.vstack([np.asarray(m[key], dtype=float) for m in per_gait])
        if key in WORST_METRICS:
            out[key] = np.max(stack, axis=0)
        elif key == "reduction":
            out[key] = stack[0]
        else:
            out[key] = np.tensordot(np.asarray(weights, dtype=float), stack, axes=1)
    return out


class MultiGaitEvaluator:
    """The optimiser's evaluator on a gait set: one :class:`RolloutEvaluator` per gait, metrics combined by
    :func:`combine_metrics`. It has the interface :func:`~mjleg.optimise.optimiser.optimise` and
    :func:`~mjleg.optimise.pareto.run_pareto` use (``metrics``, ``__call__``, ``evaluate_one``,
    ``with_problem``, ``workers``, ``close``).
    """

    def __init__(self, problem: Problem, gaits: GaitSet, *, swarm_size: int, workers: int = 1) -> None:
        self.problem, self.gaits = problem, gaits
        self.evaluators = [RolloutEvaluator(problem, g, swarm_size=swarm_size, workers=workers)
                           for g in gaits.gaits]
        self.workers = self.evaluators[0].workers

    def per_gait(self, x: np.ndarray) -> list[dict[str, np.ndarray]]:
        """Metrics of every row of ``x`` on each gait, in the set's order."""
        return [ev.metrics(x) for ev in self.evaluators]

    def metrics(self, x: np.ndarray) -> dict[str, np.ndarray]:
        return combine_metrics(self.per_gait(x), self.gaits.weights)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return evaluate_cost(self.problem, self.metrics(x))[0]

    def evaluate_one(self, x: np.ndarray) -> tuple[dict[str, float], StrideTrace]:
        """Combined metrics of one design and its stride on the first gait (the reference)."""
        rows = [ev.evaluate_one(x) for ev in self.evaluators]
        combined = combine_metrics([{k: np.array([v]) for k, v in r[0].items()} for r in rows],
                                   self.gaits.weights)
        return {k: float(v[0]) for k, v in combined.items()}, rows[0][1]

    def with_problem(self, problem: Problem) -> MultiGaitEvaluator:
        for ev in self.evaluators:
            ev.with_problem(problem)
        self.problem = problem
        return self

    def close(self) -> None:
        for ev in self.evaluators:
            ev.close()

    def __enter__(self) -> MultiGaitEvaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def make_evaluator(problem: Problem, gaits: Gait | GaitSet, *, swarm_size: int,
                   workers: int = 1) -> RolloutEvaluator | MultiGaitEvaluator:
    """A :class:`RolloutEvaluator` for one gait (or a one-gait set), else a :class:`MultiGaitEvaluator`."""
    if isinstance(gaits, Gait):
        return RolloutEvaluator(problem, gaits, swarm_size=swarm_size, workers=workers)
    if len(gaits) == 1:
        return RolloutEvaluator(problem, gaits.gaits[0], swarm_size=swarm_size, workers=workers)
    return MultiGaitEvaluator(problem, gaits, swarm_size=swarm_size, workers=workers)


@dataclasses.dataclass(frozen=True, kw_only=True)
class RobustnessRow:
    """A design (optimised on ``design_from``) evaluated on one gait.

    Attributes:
        design_from: the gait (or ``"weighted set"``) the design was optimised on.
        gait: the gait it is evaluated on.
        electrical_energy [J], peak_electrical_power [W], objective [-]: on that gait.
        feasible: every constraint satisfied on that gait; violated: the names of those that are not.
    """

    design_from: str
    gait: str
    electrical_energy: float
    peak_electrical_power: float
    objective: float
    feasible: bool
    violated: tuple[str, ...]


def robustness_table(
    problem: Problem, designs: Mapping[str, np.ndarray], gaits: GaitSet, *,
    evaluator: MultiGaitEvaluator | None = None,
) -> list[RobustnessRow]:
    """Every design vector of ``designs`` (``{optimised on: x}``) on every gait of ``gaits``."""
    own = evaluator is None
    ev = evaluator or MultiGaitEvaluator(problem, gaits, swarm_size=max(len(designs), 1))
    try:
        names = list(designs)
        x = np.vstack([np.asarray(designs[n], dtype=float) for n in names])
        per_gait = ev.per_gait(x)
    finally:
        if own:
            ev.close()
    rows = []
    for gname, metrics in zip(gaits.names, per_gait, strict=True):
        _, objective, _ = evaluate_cost(problem, metrics)
        for i, dname in enumerate(names):
            one = {k: float(v[i]) for k, v in metrics.items()}
            bad = tuple(c.name for c in constraint_reports(problem, one) if not c.satisfied)
            rows.append(RobustnessRow(design_from=dname, gait=gname,
                                      electrical_energy=one["electrical_energy"],
                                      peak_electrical_power=one["peak_electrical_power"],
                                      objective=float(objective[i]), feasible=not bad, violated=bad))
    return rows


def robustness_csv(rows: Sequence[RobustnessRow]) -> str:
    """The robustness table as CSV."""
    lines = ["optimised_on,evaluated_on,electrical_energy_J,peak_electrical_power_W,objective,feasible,"
             "violated"]
    lines += [f"{r.design_from},{r.gait},{r.electrical_energy!r},{r.peak_electrical_power!r},{r.objective!r},"
              f"{r.feasible},{' '.join(r.violated)}" for r in rows]
    return "\n".join(lines) + "\n"


def format_robustness(rows: Sequence[RobustnessRow]) -> str:
    """Plain-text robustness table: one line per (design, gait)."""
    lines = [f"  {'optimised on':>14s}  {'evaluated on':>12s}  {'E_elec J':>9s}  {'peak P_e W':>10s}  "
             f"{'objective':>9s}  feasible"]
    for r in rows:
        lines.append(f"  {r.design_from:>14s}  {r.gait:>12s}  {r.electrical_energy:9.3f}  "
                     f"{r.peak_electrical_power:10.1f}  {r.objective:9.4f}  "
                     f"{'yes' if r.feasible else 'NO (' + ', '.join(r.violated) + ')'}")
    return "\n".join(lines)

