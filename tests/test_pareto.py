"""NSGA-II fronts: non-dominance, resume, the weighted-sum optimum on the front, and the real objective."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from mjleg.cli import main
from mjleg.errors import OptimiseError
from mjleg.optimise.objective import METRICS, evaluate_cost, make_problem
from mjleg.optimise.pareto import (
    ParetoSettings,
    front_distance,
    non_dominated,
    optimum_distance,
    run_pareto,
    write_outputs,
)
from mjleg.optimise.swarm import PSOSettings, run_pso


class AnalyticEvaluator:
    """Two convex quadratic bowls on the ankle SEA space (K_s, N_red), every constraint satisfied except where
    ``K_s`` > 2500 (the voltage limit), so the constraint handling is exercised too."""

    def __init__(self, problem):
        self.problem = problem
        self.calls = 0

    def metrics(self, x):
        self.calls += 1
        x = np.atleast_2d(x)
        ks, n = (x[:, 0] - 1000.0) / 1000.0, (x[:, 1] - 500.0) / 500.0
        ks2, n2 = (x[:, 0] - 2000.0) / 1000.0, (x[:, 1] - 1000.0) / 500.0
        out = {k: np.zeros(len(x)) for k in METRICS}
        out["electrical_energy"] = 10.0 + 5.0 * (ks**2 + n**2)
        out["peak_electrical_power"] = 100.0 + 80.0 * (ks2**2 + n2**2)
        out["peak_voltage"] = np.where(x[:, 0] > 2500.0, 30.0, 10.0)
        out["peak_winding_temperature"] = np.full(len(x), 40.0)
        out["reduction"] = x[:, 1]
        return out

    def __call__(self, x):
        return evaluate_cost(self.problem, self.metrics(x))[0]


@pytest.fixture(scope="module")
def analytic():
    problem = make_problem("ankle", "sea", energy_weight=1.0, power_weight=0.05)
    ev = AnalyticEvaluator(problem)
    result = run_pareto(problem, settings=ParetoSettings(population=24, generations=25, seed=3), evaluator=ev)
    return problem, ev, result


def test_non_dominated_mask_closed_form():
    f = np.array([[1, 5], [2, 2], [3, 3], [5, 1], [2, 2], [1, 6]], float)
    np.testing.assert_array_equal(non_dominated(f), [True, True, False, True, False, False])


def test_front_points_are_non_dominated_and_feasible(analytic):
    problem, _, r = analytic
    f = r.objectives
    assert len(f) >= 10
    for i in range(len(f)):
        dominated = np.all(f <= f[i], axis=1) & np.any(f < f[i], axis=1)
        assert not dominated.any(), f"front point {i} is dominated"
    # no feasible design evaluated dominates a front point either
    arch = r.archive_objectives[r.archive_feasible]
    for p in f:
        assert not np.any(np.all(arch <= p, axis=1) & np.any(arch < p, axis=1))
    assert np.all(r.x[:, 0] <= 2500.0)  # the infeasible region stays off the front
    assert np.all(np.diff(f[:, 0]) >= 0) and np.all(np.diff(f[:, 1]) <= 0)  # sorted along the trade-off


def test_weighted_sum_optimum_lies_on_the_front(analytic):
    problem, ev, r = analytic
    run = run_pso(ev, problem.space.lower, problem.space.upper,
                  settings=PSOSettings(swarm_size=16, iterations=60, seed=0))
    m = ev.metrics(run.best_position[None, :])
    point = (float(m["electrical_energy"][0]), float(m["peak_electrical_power"][0]))
    assert front_distance(r.objectives, point) < 0.02
    assert optimum_distance(r, point) < 0.02  # scaled by the feasible designs' extent
    # the distance is that of the staircase: a point on the front is at 0, one beyond it is not
    assert front_distance(r.objectives, r.objectives[3]) == 0.0
    assert front_distance(r.objectives, r.objectives[0] - [5.0, 0.0]) > 0.0


def test_front_distance_closed_form():
    front = np.array([[0.0, 1.0], [1.0, 0.0]])
    assert front_distance(front, (0.5, 1.0)) == pytest.approx(0.0)  # on the staircase's horizontal step
    assert front_distance(front, (0.25, 0.25)) == pytest.approx(0.75)  # closest: the step x = 1
    assert front_distance(front, (2.0, 2.0)) == pytest.approx(np.sqrt(2.0))  # dominated: the corner (1, 1)
    assert front_distance(front, (3.0, 0.5)) == pytest.approx(0.5)  # above the ray right of (1, 0)
    with pytest.raises(OptimiseError):
        front_distance(np.zeros((0, 2)), (0.0, 0.0))


def test_same_seed_same_front_and_resume_is_exact(tmp_path):
    problem = make_problem("ankle", "sea")
    s = ParetoSettings(population=8, generations=6, seed=11)
    full = run_pareto(problem, settings=s, evaluator=AnalyticEvaluator(problem))
    ckpt = tmp_path / "front.ckpt.npz"
    short = ParetoSettings(population=8, generations=3, seed=11)
    run_pareto(problem, settings=short, evaluator=AnalyticEvaluator(problem), checkpoint=ckpt)
    ev = AnalyticEvaluator(problem)
    resumed = run_pareto(problem, settings=s, evaluator=ev, checkpoint=ckpt, resume=True)
    assert resumed.resumed_from == 3 and ev.calls == 3  # the stored generations are replayed, not simulated
    np.testing.assert_array_equal(resumed.x, full.x)
    np.testing.assert_array_equal(resumed.archive_x, full.archive_x)
    other = make_problem("ankle", "sea", relax={"voltage": 1.5})
    with pytest.raises(OptimiseError, match="different pareto run"):
        run_pareto(other, settings=s, evaluator=AnalyticEvaluator(other), checkpoint=ckpt, resume=True)


def test_outputs_record_the_front_and_the_optimum(analytic, tmp_path):
    problem, _, r = analytic
    opt = {"electrical_energy": float(r.objectives[2, 0]), "peak_electrical_power": float(r.objectives[2, 1]),
           "energy_weight": 1.0, "power_weight": 0.05}
    files = write_outputs(r, tmp_path / "front", optimum=opt)
    rows = files["csv"].read_text().splitlines()
    assert rows[0].startswith("series_stiffness,reduction,electrical_energy") and len(rows) == len(r.x) + 1
    summary = json.loads(files["json"].read_text())
    assert summary["weighted_sum_optimum"]["front_distance"] == pytest.approx(0.0)
    assert summary["seed"] == 3 and summary["versions"]["pymoo"]
    assert files["png"].stat().st_size > 10_000


def test_settings_are_checked():
    with pytest.raises(OptimiseError, match="population must be an int in \\[4, 10000\\]"):
        ParetoSettings(population=2)


def test_pareto_cli_on_the_mujoco_objective(tmp_path, capsys):
    # knee SEA with loose limits so that a tiny run finds feasible designs (2 ms timestep for speed)
    stem = tmp_path / "knee"
    args = ["pareto", "--joint", "knee", "--config", "sea", "--population", "6", "--generations", "2",
            "--timestep", "0.002", "--workers", "1", "--no-progress", "--out", str(stem),
            "--relax", "voltage=3", "--relax", "rms_torque=3", "--relax", "motor_speed=3",
            "--relax", "winding_temperature=3"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        code = main(args)
    out = capsys.readouterr().out
    assert code in (0, 1), out
    summary = json.loads(stem.with_suffix(".json").read_text())
    assert summary["evaluated"] == 12 and summary["relax"]["voltage"] == 3.0
    front = np.array([[r["electrical_energy"], r["peak_electrical_power"]] for r in summary["front"]])
    if len(front):
        assert non_dominated(front).all()
    assert stem.with_suffix(".png").exists() and (tmp_path / "knee.ckpt.npz").exists()


def test_coordinates_near_a_bound_are_set_onto_it():
    # the feasible set can be a face of the box (N_red = 150: no gearhead, no gearhead-speed limit)
    problem = make_problem("ankle", "sea")
    r = run_pareto(problem, settings=ParetoSettings(population=12, generations=4, seed=2, bound_snap=0.05),
                   evaluator=AnalyticEvaluator(problem))
    u = (r.archive_x - problem.space.lower) / (problem.space.upper - problem.space.lower)
    on_bound = (u == 0.0) | (u == 1.0)
    assert np.all(on_bound | ((u >= 0.05 - 1e-12) & (u <= 0.95 + 1e-12)))
    assert on_bound.any()
    with pytest.raises(OptimiseError, match="bound_snap"):
        ParetoSettings(bound_snap=0.5)
