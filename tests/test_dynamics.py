"""Joint torques from inverse dynamics: Winter's anthropometrics reproduce his tabulated moments, the ground
reaction acts at the centre of pressure, and the rollout delivers the prosthesis's own torques."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from mjleg.cli import main
from mjleg.motors import get_motor
from mjleg.params import default_design
from mjleg.sim.dynamics import inverse_dynamics, joint_torques, prosthesis_segments, validate, winter_segments
from mjleg.sim.kinematics import GROUNDED_FOOT, foot_frame, load_stride
from mjleg.sim.model import JOINTS
from mjleg.sim.rollout import simulate_design, stride_grid

MOTORS = {j: get_motor(default_design().joint(j).motor) for j in JOINTS}


@pytest.fixture(scope="module")
def walk():
    return load_stride(kinematics="segments", torques="dynamics")


def test_winter_segments_reproduce_the_tabulated_moments_within_3_percent():
    """Winter (2009) Table 4.1 segments, his acceleration formula, the GRF at the CoP: the computed knee and
    ankle moments match his tabulated ones within 3 % RMS of each joint's peak (docs/model.md gives the
    figures)."""
    result = validate(geometry=GROUNDED_FOOT, motors=MOTORS)
    for j in JOINTS:
        assert result.joints[j].rms_error_percent_of_peak < 3.0, j
    assert result.joints["ankle"].rms_error_percent_of_peak < 0.5
    assert result.joints["ankle"].max_error_percent_of_peak < 1.0
    assert result.joints["knee"].max_error_percent_of_peak < 5.0
    # The rigid chain (constant segment lengths) cannot follow the markers' 3 cm shank-length change.
    assert (
        result.rigid_chain["knee"].rms_error_percent_of_peak > result.joints["knee"].rms_error_percent_of_peak
    )


def test_ground_reaction_acts_at_the_centre_of_pressure(walk):
    """The torque change from the GRF is minus its moment about each joint axis, through the CoP point."""
    t = np.linspace(0.1, 0.5, 9) * walk.period
    with_grf = inverse_dynamics(walk, t, geometry=GROUNDED_FOOT, motors=MOTORS)
    ground = dataclasses.replace(
        walk.ground, force_x=0.0 * walk.ground.force_x, force_y=0.0 * walk.ground.force_y
    )
    without = inverse_dynamics(
        dataclasses.replace(walk, ground=ground, _splines={}), t, geometry=GROUNDED_FOOT, motors=MOTORS
    )
    s = walk.sample(t)
    force, _ = walk.ground.sample(t)
    hip = np.column_stack([s.hip_x, s.hip_y])
    ankle, _ = foot_frame(
        hip=hip,
        thigh_angle=s.thigh_angle,
        knee_angle=s.knee_angle,
        ankle_angle=s.ankle_angle,
        geometry=GROUNDED_FOOT,
    )
    knee = hip - GROUNDED_FOOT.thigh_length * np.column_stack([np.cos(s.thigh_angle), np.sin(s.thigh_angle)])
    r = with_grf.cop_world
    for joint, centre, sign in (("knee", knee, -1.0), ("ankle", ankle, 1.0)):
        arm = r - centre
        moment_ccw = arm[:, 0] * force[:, 1] - arm[:, 1] * force[:, 0]  # about the viewer's axis (−y)
        # Knee axis +y (flexion is clockwise seen from the subject's right), ankle axis −y (dorsiflexion is
        # counter-clockwise): the GRF's generalised force is ±(its counter-clockwise moment about the joint).
        expected = sign * moment_ccw
        np.testing.assert_allclose(
            without.torque(joint) - with_grf.torque(joint), expected, rtol=1e-9, atol=1e-9
        )
    # The CoP lies on the floor (the foot is grounded) within the stance foot-height tolerance.
    assert np.max(np.abs(r[:, 1])) < 0.01


def test_torques_scale_with_the_segments(walk):
    """Swing torques follow the shank and foot inertia: Winter's heavier segments need more."""
    t, _ = stride_grid(walk, 2e-3)
    own = inverse_dynamics(walk, t, geometry=GROUNDED_FOOT, motors=MOTORS)
    winter = inverse_dynamics(
        walk, t, geometry=GROUNDED_FOOT, motors=MOTORS, segments=winter_segments(75.0, GROUNDED_FOOT)
    )
    swing = t > walk.events.toe_off + 0.02
    segs = prosthesis_segments(GROUNDED_FOOT, MOTORS)
    assert segs["shank"].mass + segs["foot"].mass < 0.0610 * 75.0
    assert np.max(np.abs(own.knee[swing])) < np.max(np.abs(winter.knee[swing]))


def test_rollout_delivers_the_dynamics_torques(walk):
    design = default_design()
    trace = simulate_design(design.replace_joint(design.knee.replace(engagement_angle=0.14)), walk)
    expected = joint_torques(walk, trace.time, geometry=GROUNDED_FOOT, motors=MOTORS)
    for j in JOINTS:
        jt = trace.joint(j)
        np.testing.assert_allclose(jt.gait_torque, expected.torque(j))
        assert jt.torque_error_rms / np.max(np.abs(jt.gait_torque)) < 0.02
    assert trace.meta["gait"]["torques"] == "dynamics" and trace.meta["gait"]["kinematics"] == "segments"


def test_cli_validate_dynamics_writes_the_contract(tmp_path, capsys):
    out = tmp_path / "v.json"
    assert main(["validate-dynamics", "--json", str(out)]) == 0
    data = json.loads(out.read_text(encoding="utf-8"))
    for j in JOINTS:
        assert data["joints"][j]["rms_error_percent_of_peak"] < 3.0
        assert (
            data["joints"][j]["max_error_percent_of_peak"] >= data["joints"][j]["rms_error_percent_of_peak"]
        )
    assert "PASS" in capsys.readouterr().out
