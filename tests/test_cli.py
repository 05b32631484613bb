"""The command line: replay outputs, exit codes and atomic writes."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from mjleg.cli import main
from mjleg.sim.trace import StrideTrace


def test_replay_writes_summary_and_trace(tmp_path, capsys):
    out, js = tmp_path / "trace.npz", tmp_path / "summary.json"
    assert main(["replay", "--out", str(out), "--json", str(js)]) == 0
    printed = capsys.readouterr().out
    assert "torque delivery error RMS" in printed and "ankle" in printed
    summary = json.loads(js.read_text())
    trace = StrideTrace.load(out)
    ankle = summary["joints"]["ankle"]
    assert ankle["peak_actuator_torque_lossless_Nm"] == float(np.max(np.abs(trace.ankle.motor_torque)))
    assert ankle["torque_error_rms_percent_of_peak"] < 1.0
    assert [e["to"] for e in ankle["lock_events"]] == ["locked", "free", "armed"]
    assert not list(tmp_path.glob(".*.tmp"))  # no temporary files left behind


def test_replay_reports_the_contact_against_the_force_plate(tmp_path, capsys):
    """summary["contact"]: on the segment kinematics the MuJoCo events are within one gait frame of the force
    plate's and the foot stays on the floor in stance; on the tabulated ones it floats."""
    frame_ms = 1.06 / 69 * 1e3
    figures = {}
    for kinematics in ("segments", "tabulated"):
        js = tmp_path / f"{kinematics}.json"
        argv = ["replay", "--kinematics", kinematics, "--set", "knee.engagement_angle=0.14",
                "--json", str(js)]
        assert main(argv) == 0
        figures[kinematics] = json.loads(js.read_text())["contact"]
    assert "foot contact (segments kinematics" in capsys.readouterr().out
    seg, tab = figures["segments"], figures["tabulated"]
    assert set(seg) == {"heel_strike_error_ms", "toe_off_error_ms", "stance_max_foot_height_mm",
                        "stance_contact_fraction"}
    assert abs(seg["heel_strike_error_ms"]) <= frame_ms and abs(seg["toe_off_error_ms"]) <= frame_ms
    assert seg["stance_max_foot_height_mm"] <= 5.0 and seg["stance_contact_fraction"] > 0.99
    assert abs(tab["toe_off_error_ms"]) > frame_ms and tab["stance_max_foot_height_mm"] > 30.0


def test_bad_design_parameter_exits_2_and_writes_nothing(tmp_path, capsys):
    js = tmp_path / "summary.json"
    code = main(["replay", "--set", "ankle.series_stiffness=-3", "--json", str(js)])
    assert code == 2
    assert "ankle.series_stiffness = -3 is out of range" in capsys.readouterr().err
    assert not js.exists()


def test_unknown_override_field_is_named(capsys):
    assert main(["replay", "--set", "knee.stiffness=3"]) == 2
    assert "unknown field 'stiffness'" in capsys.readouterr().err


def test_bad_gait_file_exits_2(tmp_path, capsys):
    bad = tmp_path / "g.csv"
    bad.write_text("time_s,knee_flexion_deg\n0,1\n")
    assert main(["replay", "--gait", str(bad)]) == 2
    assert "g.csv" in capsys.readouterr().err


def test_core_modules_do_not_import_rerun_or_viz():
    code = ("import sys, mjleg, mjleg.sim.gait, mjleg.sim.model, mjleg.sim.lock, mjleg.sim.rollout, "
            "mjleg.params, mjleg.sim.trace; "
            "bad = [m for m in sys.modules "
            "if m.split('.')[0] in ('rerun', 'viz') or m.startswith('mjleg.viz')]; "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_lock_module_does_not_import_mujoco():
    code = "import sys, mjleg.sim.lock; assert 'mujoco' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)
