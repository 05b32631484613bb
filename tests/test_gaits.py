"""Several gaits: honest variants of the embedded stride, the multi-gait objective, the robustness table."""

from __future__ import annotations

import shutil
import warnings
from importlib import resources

import numpy as np
import pytest

from mjleg.cli import main
from mjleg.errors import GaitError
from mjleg.optimise.evaluator import RolloutEvaluator
from mjleg.optimise.gaits import (
    GaitSet,
    MultiGaitEvaluator,
    combine_metrics,
    gait_files,
    gait_variants,
    make_evaluator,
    robustness_table,
)
from mjleg.optimise.objective import evaluate_cost, make_problem


@pytest.fixture(scope="module")
def variants():
    return gait_variants(masses_kg=(90.0,), periods_s=(0.95,))


def test_variants_are_the_same_stride_rescaled(variants):
    assert variants.names == ("base", "m90kg", "T0.95s")
    # unfiltered, so that the 8 Hz low-pass (on the scaled time base) does not differ between the periods
    variants = gait_variants(masses_kg=(90.0,), periods_s=(0.95,), cutoff_hz=None)
    base, heavy, fast = variants.gaits
    assert variants.names == ("base", "m90kg", "T0.95s")
    assert variants.weights == pytest.approx((1 / 3, 1 / 3, 1 / 3))
    phase = np.linspace(0.0, 1.0, 200, endpoint=False)
    b, h = base.sample(phase * base.period), heavy.sample(phase * heavy.period)
    np.testing.assert_allclose(h.knee_torque, b.knee_torque * 90.0 / 75.0, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(h.knee_angle, b.knee_angle, atol=1e-12)
    f = fast.sample(phase * fast.period)
    assert fast.period == 0.95
    np.testing.assert_allclose(f.ankle_angle, b.ankle_angle, atol=1e-9)  # same angles at the same phase
    np.testing.assert_allclose(f.ankle_velocity, b.ankle_velocity * 1.06 / 0.95, rtol=1e-6, atol=1e-6)


def test_combined_metrics_are_weighted_means_and_worst_constraints():
    a = {"electrical_energy": np.array([1.0, 2.0]), "peak_voltage": np.array([10.0, 30.0]),
         "reduction": np.array([300.0, 400.0])}
    b = {"electrical_energy": np.array([3.0, 6.0]), "peak_voltage": np.array([20.0, 5.0]),
         "reduction": np.array([300.0, 400.0])}
    c = combine_metrics([a, b], [0.25, 0.75])
    np.testing.assert_allclose(c["electrical_energy"], [2.5, 5.0])
    np.testing.assert_allclose(c["peak_voltage"], [20.0, 30.0])
    np.testing.assert_array_equal(c["reduction"], [300.0, 400.0])


def test_multi_gait_objective_is_the_weighted_mean_and_constraints_the_worst_gait(variants):
    problem = make_problem("knee", "lps", timestep=2e-3)
    x = np.array([problem.space.vector(problem.space.base),
                  problem.space.lower + 0.3 * (problem.space.upper - problem.space.lower)])
    two = GaitSet(gaits=variants.gaits[:2], names=variants.names[:2], weights=(1.0, 3.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        with MultiGaitEvaluator(problem, two, swarm_size=2) as ev:
            per = ev.per_gait(x)
            combined = ev.metrics(x)
            _, objective, violation = evaluate_cost(problem, combined)
            rows = robustness_table(problem, {"a": x[0], "b": x[1]}, two, evaluator=ev)
        with RolloutEvaluator(problem, two.gaits[0], swarm_size=2) as single:
            np.testing.assert_array_equal(single.metrics(x)["electrical_energy"], per[0]["electrical_energy"])
    each = [evaluate_cost(problem, m) for m in per]
    np.testing.assert_allclose(objective, 0.25 * each[0][1] + 0.75 * each[1][1], rtol=1e-12)
    worst = np.maximum(each[0][2], each[1][2])
    assert np.all(violation >= worst - 1e-12)  # every constraint taken on its worst gait
    assert np.all((violation == 0) == ((each[0][2] == 0) & (each[1][2] == 0)))
    assert [(r.design_from, r.gait) for r in rows] == [("a", "base"), ("b", "base"), ("a", "m90kg"),
                                                       ("b", "m90kg")]
    assert rows[2].electrical_energy == pytest.approx(per[1]["electrical_energy"][0])


def test_one_gait_set_is_the_plain_evaluator(variants):
    problem = make_problem("knee", "lps", timestep=2e-3)
    with make_evaluator(problem, GaitSet.single(variants.gaits[0]), swarm_size=2) as ev:
        assert isinstance(ev, RolloutEvaluator)


def test_gait_set_and_files_refuse_bad_input(tmp_path):
    with pytest.raises(GaitError, match="unique"):
        gait_variants(masses_kg=(75.0,), base_mass_kg=75.0).__class__(
            gaits=(None, None), names=("a", "a"), weights=(1, 1))  # type: ignore[arg-type]
    with pytest.raises(GaitError, match="weights must be finite and > 0"):
        GaitSet(gaits=(None,), names=("a",), weights=(0.0,))  # type: ignore[arg-type]
    with pytest.raises(GaitError, match="no such gait file"):
        gait_files([tmp_path / "missing.csv"])
    with pytest.raises(GaitError, match="holds no"):
        gait_files([tmp_path])


def _stride_folder(tmp_path):
    src = resources.files("mjleg").joinpath("data/winter2009_stride.csv")
    folder = tmp_path / "gaits"
    folder.mkdir()
    for name in ("a.csv", "b.csv"):
        with resources.as_file(src) as path:
            shutil.copy(path, folder / name)
    return folder


def test_cli_folder_of_gaits_and_one_gait_commands(tmp_path, capsys):
    folder = _stride_folder(tmp_path)
    assert len(gait_files([folder])) == 2
    assert main(["replay", "--gait", str(folder / "a.csv"), str(folder / "b.csv")]) == 2
    assert "simulates one gait" in capsys.readouterr().err
    assert main(["optimize", "--joint", "knee", "--config", "lps", "--gait", str(folder),
                 "--data-mass", "56.7", "--gait-weight", "1", "--no-progress",
                 "--out", str(tmp_path / "x.json")]) == 2
    assert "1 weight(s) for 2 gait(s)" in capsys.readouterr().err


def test_cli_optimize_on_a_gait_set_with_robustness(tmp_path, capsys):
    out = tmp_path / "knee.json"
    args = ["optimize", "--joint", "knee", "--config", "lps", "--gait-variant", "period=0.95", "--swarm", "3",
            "--iterations", "2", "--timestep", "0.002", "--workers", "1", "--no-progress", "--robustness",
            "--out", str(out)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        code = main(args)
    text = capsys.readouterr().out
    assert code in (0, 1)
    assert "design on each gait" in text and "winter2009-T0.95s" in text
    rows = (tmp_path / "knee.json.robustness.csv").read_text().splitlines()
    assert len(rows) == 1 + 3 * 2  # (weighted set, each gait alone) × each gait
    assert {r.split(",")[0] for r in rows[1:]} == {"weighted set", "winter2009", "winter2009-T0.95s"}
