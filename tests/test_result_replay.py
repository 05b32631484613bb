"""One design, one number: every kind of result replays to its own joint energies (1e-9 relative), its
verdict and its relaxation, restored from the result alone; what cannot be restored is named."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from mjleg.cli import main
from mjleg.config.held_design import read_design

TINY = ["--workers", "1", "--no-progress"]
LOOSE = ["--relax", "voltage=3", "--relax", "rms_torque=3", "--relax", "motor_speed=3",
         "--relax", "winding_temperature=3"]


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> dict[str, str]:
    """Every kind of result with tiny settings, by kind (the path with its ``#`` selector)."""
    d = tmp_path_factory.mktemp("kinds")
    runs = {
        "replay": (["replay", "--json", str(d / "replay.json"), "--no-fallback"], str(d / "replay.json")),
        "check-lock": (["check-lock", "--json", str(d / "cl.json")], str(d / "cl.json")),
        "optimize": (["optimize", "--joint", "ankle", "--actuator", "lps", "--swarm", "4",
                      "--iterations", "2", *TINY, "--out", str(d / "opt.json")], str(d / "opt.json")),
        "optimize --seeds": (["optimize", "--joint", "ankle", "--actuator", "sea", "--swarm", "4",
                              "--iterations", "2", "--seeds", "2", "--relax", "rms_torque=1.4", *TINY,
                              "--out", str(d / "seeds.json")], str(d / "seeds.json")),
        "study#case": (["study", "--quick", "--no-sensitivity", "--motor", "EC30_4p", "--workers", "2",
                        "--no-progress", "--out", str(d / "study")],
                       f"{d / 'study' / 'study.json'}#case=ankle/sea/EC30_4p"),
        "sweep#row": (["sweep", "--joint", "ankle", "--actuator", "lps", "--bound", "reduction=300:600",
                       "--grid", "2", *TINY, "--out", str(d / "sweep")],
                      f"{d / 'sweep' / 'sweep.csv'}#row=1"),
        "pareto#row": (["pareto", "--joint", "knee", "--actuator", "sea", "--population", "6",
                        "--generations", "2", "--timestep", "0.002", *LOOSE, *TINY,
                        "--out", str(d / "pareto")], f"{d / 'pareto.json'}#row=0"),
    }
    out = {}
    for kind, (argv, target) in runs.items():
        assert main(argv) in (0, 1), kind
        out[kind] = target
    out["study#case (knee)"] = f"{d / 'study' / 'study.json'}#case=knee/lps/EC30_4p"
    return out


KINDS = ("replay", "check-lock", "optimize", "optimize --seeds", "study#case", "study#case (knee)",
         "sweep#row", "pareto#row")


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("how", ["positional", "--config"])
def test_a_replay_of_a_result_gives_its_energies_verdict_and_relaxation(results, kind, how, tmp_path, capsys):
    source = results[kind]
    held = read_design(source)
    out = tmp_path / "r.json"
    given = [source] if how == "positional" else ["--config", source]
    assert main(["replay", *given, "--json", str(out), "--no-fallback"]) == 0
    err = capsys.readouterr().err
    assert f"repeating {source}" in err
    replay = json.loads(out.read_text())
    energies = {k.partition(".")[0]: v for k, v in held.metrics.items() if k.endswith(".electrical_energy")}
    if kind != "check-lock":
        assert energies, kind
    for joint, energy in energies.items():
        assert replay["electrical"]["energy"][joint]["electrical_energy"] == pytest.approx(energy, rel=1e-9)
    for joint, verdict in (held.verdicts or {}).items():
        mine = replay["feasibility"][joint]
        assert mine["feasible"] == verdict["feasible"], (joint, mine["verdict"], verdict["verdict"])
        assert mine["relax"] == verdict["relax"]
    assert replay["configuration"]["motors"]["data"] == "table1"


def test_the_study_and_its_case_replay_record_one_motor_data(results, tmp_path, capsys):
    study = json.loads(Path(results["study#case"].partition("#")[0]).read_text())
    out = tmp_path / "r.json"
    assert main(["replay", "--config", results["study#case"], "--json", str(out), "--no-fallback"]) == 0
    printed = capsys.readouterr()
    assert "rms_torque x1.4" in printed.err
    replay = json.loads(out.read_text())
    assert study["settings"]["motor_data"] == replay["configuration"]["motors"]["data"]
    assert study["motor_data"] == replay["motor_data"] == "table1"


def test_a_flag_beside_a_result_overrides_that_setting_and_says_so(results, tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["replay", results["study#case"], "--timestep", "0.001", "--motor-data", "datasheet",
                 "--json", str(out), "--no-fallback"]) == 0
    err = capsys.readouterr().err
    assert "[rollout] timestep: 0.002 in the result, 0.001 here" in err
    assert "[motors] data: 'table1' in the result, 'datasheet' here" in err
    data = json.loads(out.read_text())
    assert data["configuration"]["rollout"]["timestep"] == 0.001
    assert data["configuration"]["limits"]["rms_torque"] == 1.4  # the rest is the result's


def test_a_gait_file_that_is_gone_or_changed_is_named(tmp_path, capsys):
    gait = tmp_path / "g.csv"
    shutil.copy(Path(__file__).resolve().parents[1] / "mjleg" / "data" / "winter2009_stride.csv", gait)
    result = tmp_path / "r.json"
    assert main(["replay", "--gait", str(gait), "--json", str(result), "--no-fallback"]) == 0
    with gait.open("a") as f:
        f.write("# an edit\n")
    capsys.readouterr()
    assert main(["replay", str(result), "--no-fallback"]) == 0
    assert "changed since the result was made" in capsys.readouterr().err
    gait.unlink()
    assert main(["replay", str(result), "--no-fallback"]) == 2
    err = capsys.readouterr().err
    assert "is gone" in err and "--gait FILE" in err


def test_the_sensitivity_takes_each_joints_own_lock_angle():
    from mjleg.params import default_design
    from mjleg.sim.kinematics import load_stride
    from mjleg.sim.rollout import simulate_design
    from mjleg.study.sensitivity import lock_angle

    trace = simulate_design(default_design(), load_stride(None), timestep=2e-3)
    for joint in ("knee", "ankle"):
        first = next(e for e in trace.events if e.joint == joint and e.target == "locked")
        assert lock_angle(trace, joint) == first.angle
    assert lock_angle(trace, "knee") != lock_angle(trace, "ankle")
    assert lock_angle(None, "knee") is None
