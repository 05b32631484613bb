"""Tests of the PSO design optimiser (mjleg.optimise.optimiser) and the ``mjleg optimize`` command."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mjleg.cli import main
from mjleg.errors import OptimiseError
from mjleg.optimise.optimiser import (
    CONSTRAINTS,
    LIMIT_SETS,
    PENALTY_OFFSET,
    DesignSpace,
    Parameter,
    Problem,
    PSOSettings,
    RolloutEvaluator,
    checkpoint_history,
    default_space,
    evaluate_cost,
    make_problem,
    optimise,
    parse_bound,
    run_pso,
)
from mjleg.params import Config, JointName
from mjleg.sim.gait import default_gait

FAST_TS = 2e-3  # tests only: a 2 ms timestep halves the rollouts (the library default is 1 ms)


@pytest.fixture(scope="module")
def gait():
    return default_gait()


# ------------------------------------------------------------------------------------------ design space
def test_space_vector_roundtrip_and_bound_override():
    space = default_space("knee", "lps", "EC22-4p")
    assert space.names == (
        "series_stiffness",
        "reduction",
        "parallel_stiffness",
        "engagement_angle",
        "limit_stiffness",
    )
    x = 0.3 * space.lower + 0.7 * space.upper
    unit = space.to_design(x)
    assert unit.config is Config.LPS and unit.joint is JointName.KNEE and unit.motor == "EC22_4p"
    np.testing.assert_array_equal(space.vector(unit), x)
    narrowed = space.with_bounds({"knee.series_stiffness": (200.0, 2000.0), "reduction": (300.0, 600.0)})
    assert (narrowed.parameters[0].low, narrowed.parameters[0].high) == (200.0, 2000.0)
    assert (narrowed.parameters[1].low, narrowed.parameters[1].high) == (300.0, 600.0)
    assert parse_bound("ankle.series_stiffness=200:2000") == ("ankle.series_stiffness", (200.0, 2000.0))
    assert default_space("ankle", "sea").names == ("series_stiffness", "reduction")
    assert "limit_stiffness" in default_space("knee", "sea").names


@pytest.mark.parametrize(
    ("bounds", "match"),
    [
        ({"series_stiffness": (2000.0, 200.0)}, r"series_stiffness .*inverted"),
        ({"series_stiffness": (500.0, 500.0)}, r"series_stiffness .*empty"),
        ({"parallel_stiffness": (0.0, 100.0)}, r"parallel_stiffness low = 0 .*infeasible"),
        ({"reduction": (1.0, 100.0)}, r"reduction low = 1 .*infeasible"),
        ({"engagement_angle": (0.0, 3.0)}, r"engagement_angle high = 3 .*infeasible"),
        ({"limit_stiffness": (1.0, 2.0)}, r"'limit_stiffness' is not optimised"),
        ({"knee.series_stiffness": (100.0, 200.0)}, r"names joint 'knee'"),
        ({"series_stiffness": (float("nan"), 200.0)}, r"series_stiffness.low must be a finite"),
    ],
)
def test_bad_bounds_are_refused_by_name(bounds, match):
    with pytest.raises(OptimiseError, match=match):
        make_problem("ankle", "lps", bounds=bounds)


@pytest.mark.parametrize("text", ["ankle.series_stiffness", "series_stiffness=1:", "x=a:b", "=1:2"])
def test_parse_bound_refuses_malformed(text):
    with pytest.raises(OptimiseError, match="bound"):
        parse_bound(text)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(energy_weight=-1.0), "energy_weight must be finite and ≥ 0"),
        (dict(power_weight=float("nan")), "power_weight must be finite"),
        (dict(energy_weight=0.0, power_weight=0.0), "both 0"),
        (dict(energy_weight="heavy"), "energy_weight must be a number"),
        (dict(relax={"torque": 1.2}), "unknown constraint 'torque'"),
        (dict(relax={"rms_torque": 0.8}), r"relax.rms_torque = 0.8 must be ≥ 1"),
        (dict(limits="loose"), "unknown limit set 'loose'"),
        (dict(supply_voltage=0.0), "supply_voltage"),
        (dict(timestep=0.1), "timestep"),
    ],
)
def test_bad_settings_are_refused(kwargs, match):
    with pytest.raises(OptimiseError, match=match):
        make_problem("ankle", "sea", **kwargs)


def test_unknown_motor_joint_and_config_are_refused():
    with pytest.raises(OptimiseError, match=r"motor: unknown motor 'EC99'.*known motors"):
        make_problem("ankle", "sea", "EC99")
    with pytest.raises(OptimiseError, match="config 'fss' is not available for the knee"):
        make_problem("knee", "fss")
    with pytest.raises(OptimiseError, match="joint must be one of"):
        make_problem("hip", "sea")
    with pytest.raises(OptimiseError, match="swarm_size must be an int in \\[2, 10000\\]"):
        PSOSettings(swarm_size=1)


# ----------------------------------------------------------------------------------------- cost/penalty
def _metrics(**over):
    base = dict(
        electrical_energy=[50.0],
        peak_electrical_power=[300.0],
        peak_voltage=[20.0],
        rms_lossy_motor_torque=[0.05],
        peak_motor_speed=[700.0],
        peak_winding_temperature=[80.0],
        rms_gearhead_torque=[0.2],
        peak_gearhead_torque=[0.5],
        reduction=[300.0],
    )
    base.update(over)
    return {k: np.asarray(v, dtype=float) for k, v in base.items()}


def test_cost_is_objective_when_feasible_and_penalised_otherwise():
    p = make_problem("ankle", "lps", "EC30-4p", energy_weight=1.0, power_weight=0.01)
    cost, obj, viol = evaluate_cost(p, _metrics())
    assert cost[0] == pytest.approx(50.0 + 3.0) and viol[0] == 0.0 and obj[0] == cost[0]
    # knee harvesting: negative energy lowers the cost (maximising the harvest)
    cost_h, _, _ = evaluate_cost(p, _metrics(electrical_energy=[-10.0]))
    assert cost_h[0] == pytest.approx(-10.0 + 3.0)
    # 10 % over the RMS torque limit: infeasible, ranked by the relative violation
    over = _metrics(rms_lossy_motor_torque=[0.0946 * 1.1])
    c1, _, v1 = evaluate_cost(p, over)
    assert v1[0] == pytest.approx(0.1) and c1[0] == pytest.approx(PENALTY_OFFSET + 100.0 * 0.1)
    # ... and feasible again with the limit relaxed by 20 %
    relaxed = make_problem("ankle", "lps", "EC30-4p", relax={"rms_torque": 1.2})
    assert evaluate_cost(relaxed, over)[2][0] == 0.0
    # the gearhead input-speed limit is in the strict set only, and applies only with a gearhead (N_red > 150)
    fast = _metrics(peak_motor_speed=[1000.0])
    assert evaluate_cost(p, fast)[2][0] == 0.0
    strict = make_problem("ankle", "lps", "EC30-4p", limits="strict")
    assert evaluate_cost(strict, fast)[2][0] == pytest.approx(1000.0 / 837.76 - 1.0)
    assert evaluate_cost(strict, fast | {"reduction": np.array([150.0])})[2][0] == 0.0
    # a failed rollout is the worst
    bad = evaluate_cost(p, _metrics(electrical_energy=[math.inf]))[0][0]
    assert bad > c1[0]


# ------------------------------------------------------------------------------------------- PSO wrapper
def _sphere(optimum):
    def f(x):
        return np.sum((x - optimum) ** 2, axis=1)

    return f


def test_pso_finds_quadratic_optimum_and_is_seeded():
    opt = np.array([0.3, -1.2, 2.5])
    lo, hi = np.array([-1.0, -2.0, 0.0]), np.array([1.0, 0.0, 5.0])
    s = PSOSettings(swarm_size=16, iterations=60, seed=3)
    a = run_pso(_sphere(opt), lo, hi, settings=s)
    b = run_pso(_sphere(opt), lo, hi, settings=s)
    c = run_pso(_sphere(opt), lo, hi, settings=PSOSettings(swarm_size=16, iterations=60, seed=4))
    np.testing.assert_allclose(a.best_position, opt, atol=1e-3)
    assert a.best_position.tobytes() == b.best_position.tobytes()
    assert [h.best_cost for h in a.history] == [h.best_cost for h in b.history]
    assert a.best_position.tobytes() != c.best_position.tobytes()


def test_pso_leaves_the_global_random_state_alone():
    np.random.seed(123)
    expected = np.random.get_state()[1].copy()
    run_pso(_sphere(np.zeros(2)), [-1, -1], [1, 1], settings=PSOSettings(swarm_size=4, iterations=3))
    assert np.array_equal(np.random.get_state()[1], expected)


class _Stop(Exception):
    pass


def test_pso_resume_is_bit_identical(tmp_path):
    opt = np.array([0.2, 0.7])
    s = PSOSettings(swarm_size=8, iterations=12, seed=7)
    straight = run_pso(_sphere(opt), [0, 0], [1, 1], settings=s)
    ckpt = tmp_path / "run.ckpt.npz"

    def stop_at_5(rec):
        if rec.iteration == 5:
            raise _Stop

    with pytest.raises(_Stop):
        run_pso(_sphere(opt), [0, 0], [1, 1], settings=s, checkpoint=ckpt, on_iteration=stop_at_5)
    assert len(checkpoint_history(ckpt)) == 5
    np.random.seed(999)  # the caller's global state must not matter
    resumed = run_pso(_sphere(opt), [0, 0], [1, 1], settings=s, checkpoint=ckpt, resume=True)
    assert resumed.resumed_from == 5
    assert resumed.best_position.tobytes() == straight.best_position.tobytes()
    assert [h.best_cost for h in resumed.history] == [h.best_cost for h in straight.history]
    with pytest.raises(OptimiseError, match="different optimisation"):
        run_pso(_sphere(opt), [0, 0], [1, 2], settings=s, checkpoint=ckpt, resume=True)


# ------------------------------------------------------------------- closed-form optimum on the rollout
def test_pso_on_rollout_finds_closed_form_parallel_spring(gait):
    """Ankle FSS, only K_p free, objective = RMS of (gait torque − parallel-spring torque) from MuJoCo.

    The spring torque is linear in K_p (tau_ps = K_p·phi with phi the unit-stiffness profile of the dead-band
    tendon, which depends on the prescribed kinematics only), so the RMS is minimised in closed form by
    K* = −Σ tau_g·phi / Σ phi² with phi = −(theta − theta_r)+ from the gait alone. The objective is a parabola
    in K_p; 6 particles × 12 iterations of global-best PSO contract the swarm to well under 0.5 % of K*.
    """
    theta_r = 0.05
    base = default_space("ankle", "fss").base.replace(engagement_angle=theta_r)
    space = DesignSpace(
        joint=JointName.ANKLE,
        config=Config.FSS,
        motor="EC30_4p",
        parameters=(Parameter(name="parallel_stiffness", low=10.0, high=2000.0, unit="N·m/rad"),),
        base=base,
    )
    problem = Problem(space=space, timestep=FAST_TS)

    def residual(trace, design, joint):
        jt = trace.joint(joint)
        return {
            "residual": float(np.sqrt(np.mean((jt.gait_torque - jt.parallel_torque) ** 2))),
            "phi_check": float(
                np.max(
                    np.abs(
                        jt.parallel_torque / design.ankle.parallel_stiffness
                        + np.maximum(jt.angle - theta_r, 0.0)
                    )
                )
            ),
        }

    with RolloutEvaluator(problem, gait, swarm_size=6, metric=residual) as ev:
        run = run_pso(
            lambda x: ev.metrics(x)["residual"],
            space.lower,
            space.upper,
            settings=PSOSettings(swarm_size=6, iterations=12, seed=0),
        )
        check = ev.metrics(run.best_position[None, :])["phi_check"][0]
    from mjleg.sim.rollout import stride_grid

    t, _ = stride_grid(gait, FAST_TS)
    s = gait.sample(t)
    phi = -np.maximum(s.angle("ankle") - theta_r, 0.0)
    k_star = float(np.sum(s.torque("ankle") * phi) / np.sum(phi * phi))
    assert 10.0 < k_star < 2000.0
    assert check < 1e-3  # MuJoCo's spring is the dead-band spring to within 1 mrad (soft anchor equality)
    assert run.best_position[0] == pytest.approx(k_star, rel=5e-3)


# ------------------------------------------------------------------------------------- full optimise
def test_optimise_small_run_reports_and_is_worker_independent(gait, tmp_path):
    problem = make_problem("ankle", "lps", "EC30-4p", timestep=FAST_TS)
    s = PSOSettings(swarm_size=4, iterations=2, seed=1)
    one = optimise(problem, gait, settings=s, workers=1, log_path=tmp_path / "log.jsonl")
    two = optimise(problem, gait, settings=s, workers=2)
    assert one.parameters == two.parameters and one.cost == two.cost
    assert [c.name for c in one.constraints] == list(LIMIT_SETS["paper"])
    assert set(LIMIT_SETS["strict"]) <= set(CONSTRAINTS)
    for c in one.constraints:
        assert c.margin == pytest.approx(c.limit - c.value) or not math.isfinite(c.limit)
        assert c.satisfied == (c.value <= c.limit)
    assert one.feasible == all(c.satisfied for c in one.constraints)
    assert ("NO FEASIBLE DESIGN" in one.message) != one.feasible
    lines = (tmp_path / "log.jsonl").read_text().splitlines()
    assert [json.loads(x)["iteration"] for x in lines] == [1, 2]
    assert set(json.loads(lines[-1])["best_design"]) == set(problem.space.names)
    out = one.write_json(tmp_path / "r.json")
    data = json.loads(out.read_text())
    for key in (
        "design",
        "objective",
        "metrics",
        "constraints",
        "seed",
        "versions",
        "wall_time_s",
        "electrical",
    ):
        assert key in data
    assert data["design"]["ankle"]["series_stiffness"] == one.parameters["series_stiffness"]
    assert data["electrical"]["energy"]["ankle"]["electrical_energy"] == pytest.approx(
        one.metrics["electrical_energy"], rel=1e-3
    )


# ------------------------------------------------------------------------------------------------- CLI
def _cli(tmp_path, *extra):
    return main(
        [
            "optimize",
            "--joint",
            "knee",
            "--config",
            "sea",
            "--motor",
            "EC22-4p",
            "--swarm",
            "4",
            "--iterations",
            "3",
            "--seed",
            "2",
            "--timestep",
            str(FAST_TS),
            "--workers",
            "1",
            "--no-progress",
            "--out",
            str(tmp_path / "knee.json"),
            *extra,
        ]
    )


def test_cli_optimize_interrupt_and_resume_match_a_straight_run(tmp_path, monkeypatch, capsys):
    straight_dir = tmp_path / "straight"
    straight_dir.mkdir()
    assert _cli(straight_dir) in (0, 1)
    straight = json.loads((straight_dir / "knee.json").read_text())
    assert straight["limits"] == "paper" and straight["feasibility"]["knee"]["limits"] == "paper"
    assert straight["feasibility"]["knee"]["feasible"] == straight["feasible"]
    assert 0.0 <= straight["convergence"]["relative_improvement"] <= 1.0

    import mjleg.optimise.optimiser as opt

    real = opt._append_log
    calls = {"n": 0}

    def interrupt_after_two(path, record, names):
        real(path, record, names)
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(opt, "_append_log", interrupt_after_two)
    assert _cli(tmp_path) == 130
    assert "--resume" in capsys.readouterr().err
    assert not (tmp_path / "knee.json").exists()
    monkeypatch.setattr(opt, "_append_log", real)
    assert _cli(tmp_path, "--resume") in (0, 1)
    resumed = json.loads((tmp_path / "knee.json").read_text())
    assert resumed["parameters"] == straight["parameters"]
    assert resumed["objective"] == straight["objective"]
    assert resumed["pso"]["resumed_from"] == 2
    log_lines = (tmp_path / "knee.json.log.jsonl").read_text().splitlines()
    assert [json.loads(x)["iteration"] for x in log_lines] == [1, 2, 3]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--motor", "EC99"], "unknown motor 'EC99'"),
        (["--bound", "series_stiffness=900:100"], "inverted"),
        (["--power-weight", "-1"], "power_weight"),
        (["--relax", "torque=1.2"], "unknown constraint 'torque'"),
        (["--relax", "gearhead_speed=2"], "use --limits strict"),
    ],
)
def test_cli_optimize_refuses_bad_input(tmp_path, capsys, extra, message):
    argv = ["optimize", "--joint", "ankle", "--config", "sea", "--out", str(tmp_path / "x.json"), *extra]
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_pyswarms_does_not_touch_logging_or_the_working_directory(tmp_path):
    """pyswarms' Reporter reconfigures the root logger and opens ./report.log unless kept out of it."""
    import subprocess
    import sys

    code = (
        "import logging, os\n"
        "logging.basicConfig(level=logging.WARNING)\n"
        "handlers = list(logging.getLogger().handlers)\n"
        "from mjleg.optimise.optimiser import PSOSettings, run_pso\n"
        "run_pso(lambda x: (x**2).sum(axis=1), [-1], [1], settings=PSOSettings(swarm_size=3, iterations=2))\n"
        "assert logging.getLogger().level == logging.WARNING\n"
        "assert logging.getLogger().handlers == handlers\n"
        "assert not os.path.exists('report.log')\n"
    )
    subprocess.run([sys.executable, "-c", code], cwd=tmp_path, check=True, timeout=120)


def test_objective_metrics_agree_with_the_electrical_plugins(rollout):
    """The objective's figures are the plugin pipeline's (default options), except the thermal network, which
    the objective drives with 50 ms block means of i² (≤ 0.01 K here)."""
    import warnings

    from mjleg.electrical.energy import run_electrical
    from mjleg.optimise.optimiser import joint_metrics
    from mjleg.params import default_design
    from mjleg.sim.signals import peak_abs, rms, stride_integral

    design = default_design()
    trace = rollout(design)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        full = run_electrical(trace, design)
    dt = trace.period / trace.time.size
    for joint in ("knee", "ankle"):
        m = joint_metrics(trace, design, joint)
        motor, drive = full["motor"].joint(joint), full["drivetrain"].joint(joint)
        assert m["electrical_energy"] == pytest.approx(stride_integral(motor.electrical_power, dt), rel=1e-12)
        assert m["mechanical_energy"] == pytest.approx(stride_integral(drive.mechanical_power, dt), rel=1e-12)
        assert m["peak_voltage"] == pytest.approx(peak_abs(motor.voltage), rel=1e-12)
        assert m["rms_lossy_motor_torque"] == pytest.approx(rms(drive.motor_torque), rel=1e-12)
        assert m["peak_motor_speed"] == pytest.approx(peak_abs(trace.joint(joint).motor_speed), rel=1e-12)
        assert m["peak_electrical_power_raw"] == pytest.approx(peak_abs(motor.electrical_power), rel=1e-12)
        assert m["peak_electrical_power"] <= m["peak_electrical_power_raw"]
        thermal = full["thermal"].joint(joint).peak_winding_temperature
        assert abs(m["peak_winding_temperature"] - thermal) < 0.01
