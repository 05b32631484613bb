"""The feasibility verdict (mjleg.electrical.feasibility): limit sets, JSON contract, one code path for the
optimiser, replay and check-lock."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mjleg.cli import main
from mjleg.electrical.energy import run_electrical, summary_dict
from mjleg.electrical.feasibility import (
    LIMIT_SETS,
    design_feasibility,
    gearhead_output_torque,
    limit_set,
    trace_metrics,
)
from mjleg.electrical.pipeline import resolve_motors
from mjleg.errors import LimitsError, OptimiseError
from mjleg.motors import get_motor
from mjleg.optimise.objective import evaluate_cost, joint_metrics, make_problem, verdict
from mjleg.optimise.swarm import convergence
from mjleg.params import default_design
from mjleg.sim.rollout import simulate_design

EC30 = get_motor("EC30-4p")


def _metrics(**over: float) -> dict[str, float]:
    base = {
        "peak_voltage": 20.0,
        "rms_lossy_motor_torque": 0.05,
        "peak_motor_speed": 700.0,
        "peak_winding_temperature": 80.0,
        "rms_gearhead_torque": 0.2,
        "peak_gearhead_torque": 0.5,
        "reduction": 300.0,
    }
    return base | over


def test_paper_set_is_the_papers_four_limits_and_strict_adds_the_gearhead():
    assert LIMIT_SETS["paper"] == ("voltage", "rms_torque", "motor_speed", "winding_temperature")
    assert LIMIT_SETS["strict"][:4] == LIMIT_SETS["paper"]
    assert set(LIMIT_SETS["strict"]) - set(LIMIT_SETS["paper"]) == {
        "gearhead_speed", "gearhead_torque_rms", "gearhead_torque_peak"}
    strict = limit_set("strict")
    lim = strict.limit_values(EC30, 300.0)
    assert lim["voltage"] == 24.0 and lim["rms_torque"] == EC30.nominal_torque_Nm
    assert lim["motor_speed"] == EC30.max_speed_rad_s
    assert lim["winding_temperature"] == EC30.max_winding_temperature_C
    assert lim["gearhead_speed"] == pytest.approx(837.76)  # maxon GP 32 HP, 8000 rpm [S2]
    assert lim["gearhead_torque_rms"] == 8.0 and lim["gearhead_torque_peak"] == 12.0
    # no gearhead at N_red = 150 (ball screw alone): the gearhead limits do not apply
    direct = strict.check(EC30, _metrics(reduction=150.0, peak_motor_speed=2000.0), joint="ankle")
    assert direct.feasible and not direct.check("gearhead_speed").applies
    geared = strict.check(EC30, _metrics(peak_motor_speed=2000.0), joint="ankle")
    assert not geared.feasible and geared.line.startswith("INFEASIBLE: gearhead_speed +139 %")
    assert limit_set("paper").check(EC30, _metrics(peak_motor_speed=2000.0), joint="ankle").feasible


def test_verdict_json_contract_and_line():
    v = limit_set("paper").check(
        EC30, _metrics(peak_voltage=24.0 * 1.14, rms_lossy_motor_torque=0.0946 * 1.37), joint="ankle"
    )
    d = json.loads(json.dumps(v.to_dict(), allow_nan=False))
    assert d["feasible"] is False and d["limits"] == "paper"
    assert [c["name"] for c in d["constraints"]] == list(LIMIT_SETS["paper"])
    for c in d["constraints"]:
        assert {"name", "value", "limit", "margin", "satisfied"} <= set(c)
        assert c["margin"] == pytest.approx(c["limit"] - c["value"])
        assert c["satisfied"] == (c["value"] <= c["limit"])
    assert v.line == "INFEASIBLE: rms_torque +37 %, voltage +14 %"  # worst first
    hot = limit_set("paper").check(EC30, _metrics(peak_winding_temperature=167.0), joint="knee")
    assert hot.line == "INFEASIBLE: winding_temperature +12 K"
    assert limit_set("paper").check(EC30, _metrics(), joint="knee").line == "FEASIBLE"
    # a figure that could not be computed (thermal runaway) is a violation, written as null
    runaway = limit_set("paper").check(EC30, _metrics(peak_winding_temperature=math.inf), joint="knee")
    assert not runaway.feasible
    assert json.loads(json.dumps(runaway.to_dict(), allow_nan=False))["constraints"][3]["value"] is None


def test_relaxation_acts_on_either_set_and_bad_names_are_refused():
    over = _metrics(rms_lossy_motor_torque=0.0946 * 1.1)
    for name in ("paper", "strict"):
        assert not limit_set(name).check(EC30, over, joint="ankle").feasible
        relaxed = limit_set(name, relax={"rms_torque": 1.2}).check(EC30, over, joint="ankle")
        assert relaxed.feasible and relaxed.check("rms_torque").relaxation == 1.2
        assert relaxed.check("rms_torque").limit == pytest.approx(1.2 * 0.0946)
    assert limit_set("strict", relax={"gearhead_speed": 3.0}).check(
        EC30, _metrics(peak_motor_speed=2000.0), joint="ankle").feasible
    with pytest.raises(LimitsError, match=r"for limit set 'paper' \(it is in limit set 'strict'"):
        limit_set("paper", relax={"gearhead_speed": 2.0})
    with pytest.raises(LimitsError, match="unknown limit set 'loose'; limit sets: \\['paper', 'strict'\\]"):
        limit_set("loose")
    with pytest.raises(LimitsError, match=r"relax.rms_torque = 0.9 must be ≥ 1"):
        limit_set("strict", relax={"rms_torque": 0.9})
    with pytest.raises(OptimiseError, match="unknown limit set"):  # LimitsError is an OptimiseError
        make_problem("ankle", "lps", limits="loose")


@settings(max_examples=60, deadline=None)
@given(
    v=st.floats(5.0, 40.0), tau=st.floats(0.01, 0.2), w=st.floats(100.0, 3000.0), t=st.floats(30.0, 250.0),
    red=st.sampled_from([150.0, 300.0, 900.0]), limits=st.sampled_from(["paper", "strict"]),
)
def test_optimiser_penalty_and_verdict_are_one_decision(v, tau, w, t, red, limits):
    """The optimiser's cost is feasible exactly when the verdict is, and its penalty sums the verdict's
    excesses (the same code decides both)."""
    m = _metrics(peak_voltage=v, rms_lossy_motor_torque=tau, peak_motor_speed=w, peak_winding_temperature=t,
                 reduction=red)
    problem = make_problem("ankle", "lps", "EC30-4p", limits=limits)
    full = m | {"electrical_energy": 50.0, "peak_electrical_power": 300.0}
    arrays = {k: np.array([x]) for k, x in full.items()}
    _, _, violation = evaluate_cost(problem, arrays)
    ver = verdict(problem, m)
    assert (violation[0] == 0.0) == ver.feasible
    assert violation[0] == pytest.approx(sum(c.excess for c in ver.checks), rel=1e-12)


def test_gearhead_output_torque_is_the_series_torque_through_the_screw():
    tau = np.array([-120.0, 0.0, 60.0])
    np.testing.assert_allclose(gearhead_output_torque(tau, screw_efficiency=0.86), np.abs(tau) / (150 * 0.86))


@pytest.fixture(scope="module")
def replayed(gait):
    design = default_design()
    trace = simulate_design(design, gait, timestep=1e-3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        summary = summary_dict(run_electrical(trace, design))
    return design, trace, summary


@pytest.mark.parametrize("limits", ["paper", "strict"])
def test_replay_and_optimiser_give_the_same_verdict(replayed, limits):
    """The verdict replay prints (pipeline figures) equals the optimiser's (its own metrics) on one stride."""
    design, trace, summary = replayed
    verdicts = design_feasibility(trace, summary, resolve_motors(design), limit_set(limits))
    for joint, v in verdicts.items():
        problem = make_problem(joint, design.joint(joint).config.value, design.joint(joint).motor,
                               limits=limits)
        opt = verdict(problem, joint_metrics(trace, design, joint))
        assert [c.name for c in opt.checks] == [c.name for c in v.checks] == list(LIMIT_SETS[limits])
        assert [c.satisfied for c in opt.checks] == [c.satisfied for c in v.checks]
        assert opt.line == v.line
        for a, b in zip(opt.checks, v.checks, strict=True):
            tol = 0.01 if a.name == "winding_temperature" else 1e-9 * max(abs(b.value), 1.0)  # thermal blocks
            assert a.value == pytest.approx(b.value, abs=tol)
        assert trace_metrics(trace, joint)["reduction"] == design.joint(joint).reduction


def test_replay_json_has_a_verdict_per_joint_and_honours_limits(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["replay", "--json", str(out), "--limits", "strict", "--relax", "rms_torque=1.5"]) == 0
    text = capsys.readouterr().out
    assert "knee verdict: " in text and "ankle verdict: " in text
    assert "RMS actuator torque, lossless [N·m]" in text and "RMS tau_loss mN·m" in text
    d = json.loads(out.read_text())
    assert d["limits"]["name"] == "strict"
    for joint in ("knee", "ankle"):
        f = d["feasibility"][joint]
        assert f["limits"] == "strict" and isinstance(f["feasible"], bool)
        assert [c["name"] for c in f["constraints"]] == list(LIMIT_SETS["strict"])
        rms_c = next(c for c in f["constraints"] if c["name"] == "rms_torque")
        assert rms_c["limit"] == pytest.approx(1.5 * 0.0946)
        assert rms_c["value"] == pytest.approx(d["electrical"]["energy"][joint]["rms_lossy_motor_torque"])
        assert f["verdict"].startswith("FEASIBLE" if f["feasible"] else "INFEASIBLE: ")
    assert "rms_actuator_torque_lossless_Nm" in d["joints"]["ankle"]
    assert main(["replay", "--limits", "paper", "--relax", "gearhead_speed=2"]) == 2
    assert "use --limits strict" in capsys.readouterr().err


def test_check_lock_report_carries_the_same_verdict(gait, replayed):
    from mjleg.checks.lock_timing import check_lock, report_dict

    design, trace, summary = replayed
    report = check_lock(design, gait, shifts_ms=(), limits=limit_set("strict"))
    d = report_dict(report)
    assert d["limits"] == "strict"
    expected = design_feasibility(trace, summary, resolve_motors(design), limit_set("strict"))
    for joint in ("knee", "ankle"):
        assert d["feasibility"][joint]["verdict"] == expected[joint].line
        assert d["feasibility"][joint]["feasible"] == expected[joint].feasible


def test_convergence_figure_is_the_relative_improvement_over_the_last_fifth():
    costs = [10.0] * 8 + [9.0, 8.0]  # 10 iterations: window = last 2; best before it 10, after 8
    assert convergence(costs) == (pytest.approx(0.2), 9)
    assert convergence([5.0] * 10)[0] == 0.0
    assert convergence([1e6 + 3.0] * 9 + [4.0])[0] == pytest.approx((1e6 - 1.0) / (1e6 + 3.0))
    assert convergence([2.0])[0] == 1.0  # one iteration: everything happened in the window
    assert math.isnan(convergence([])[0])


def test_the_limit_set_is_part_of_the_problem_and_its_fingerprint():
    paper = make_problem("ankle", "lps", "EC30-4p")
    strict = make_problem("ankle", "lps", "EC30-4p", limits="strict")
    assert paper.limits == "paper" and strict.limits == "strict"
    assert paper.fingerprint() != strict.fingerprint()  # a paper checkpoint cannot resume a strict run
    assert list(paper.limit_values(300.0)) == list(LIMIT_SETS["paper"])
    assert np.isinf(strict.limit_values(150.0)["gearhead_speed"])
