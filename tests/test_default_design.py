"""The embedded default design: an optimised LPS knee + LPS ankle design that is feasible and reproducible."""

from __future__ import annotations

import warnings

import pytest

from mjleg.electrical.energy import run_electrical
from mjleg.motors import get_motor
from mjleg.optimise.objective import joint_metrics, make_problem, verdict
from mjleg.params import Config, default_design, default_design_record, load_design
from mjleg.sim.gait import default_gait
from mjleg.sim.rollout import simulate_design


@pytest.fixture(scope="module")
def replay():
    """What ``mjleg replay`` computes with no arguments, with every warning it raises."""
    design = default_design()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        trace = simulate_design(design, default_gait())
        electrical = run_electrical(trace, design)
    return design, trace, electrical, caught


def test_default_design_uses_the_ec30_4p_lps_at_both_joints():
    design = default_design()
    for unit in (design.knee, design.ankle):
        assert unit.config is Config.LPS
        assert get_motor(unit.motor) == get_motor("EC30_4p")


def test_default_design_file_records_its_provenance():
    record = default_design_record()
    prov = record["provenance"]
    for key in ("knee_command", "ankle_command", "seed", "mjleg_version", "objective", "limits", "date"):
        assert prov[key] != "", key
    for joint in ("knee", "ankle"):
        cmd = prov[f"{joint}_command"]
        assert f"--joint {joint} --config lps" in cmd and "--swarm 40 --iterations 100" in cmd, cmd
    # The file loads as an ordinary design file too.
    from importlib import resources

    from mjleg.params import DEFAULT_DESIGN_FILE

    with resources.as_file(resources.files("mjleg").joinpath(DEFAULT_DESIGN_FILE)) as path:
        assert load_design(path) == default_design()


def test_default_design_is_feasible_under_the_paper_limits(replay):
    """Feasible by the replay's verdict and by the optimiser's (the same limit set, ``paper``)."""
    from mjleg.electrical.energy import summary_dict
    from mjleg.electrical.feasibility import design_feasibility
    from mjleg.electrical.pipeline import resolve_motors

    design, trace, electrical, _ = replay
    verdicts = design_feasibility(trace, summary_dict(electrical), resolve_motors(design))
    for joint, v in verdicts.items():
        assert v.feasible, (joint, v.to_dict())
    for joint in ("knee", "ankle"):
        unit = design.joint(joint)
        problem = make_problem(joint, unit.config.value, unit.motor, limits="paper")
        assert verdict(problem, joint_metrics(trace, design, joint)).feasible, joint


def test_replay_reproduces_the_recorded_energies(replay):
    _, _, electrical, _ = replay
    recorded = default_design_record()["replay"]
    for joint in ("knee", "ankle"):
        want = recorded[f"{joint}_electrical_energy_J"]
        got = electrical["energy"].joint(joint).electrical_energy
        assert got == pytest.approx(want, rel=0.005), joint
    supply = electrical["supply"]
    assert supply.with_transfer.battery_energy == pytest.approx(
        recorded["battery_energy_with_transfer_J"], rel=0.005)


def test_replaying_the_default_design_raises_no_overheating_or_saturation_with_transfer(replay):
    *_, caught = replay
    messages = [f"{w.category.__name__}: {w.message}" for w in caught]
    assert not [m for m in messages if "without transfer" not in m], messages


def test_replaying_the_default_design_raises_no_warning(replay):
    """Neither supply saturates a driver or overheats a motor: the ankle was optimised against the 21.5 V the
    battery bus sags to without transfer (diode + R_s at its peak current), not the 24 V battery."""
    *_, caught = replay
    assert not caught, [f"{w.category.__name__}: {w.message}" for w in caught]


def test_hand_tuned_example_still_loads():
    from pathlib import Path

    old = load_design(Path(__file__).parents[1] / "examples" / "hand-tuned-lps.toml")
    assert old.knee.series_stiffness == 1500.0 and old.ankle.reduction == 400.0
