"""Kinematic modes: segment kinematics are one consistent set with the pose, and the foot rests on the floor
where the force plate says (heel strike to toe-off)."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from mjleg.errors import GaitError
from mjleg.params import default_design
from mjleg.sim.gait import default_gait, read_table
from mjleg.sim.kinematics import (
    GROUNDED_FOOT,
    ankle_offset,
    condition_channel,
    foot_heights,
    load_stride,
    marker_foot_geometry,
)
from mjleg.sim.model import build_model
from mjleg.sim.rollout import contact_schedule, stride_grid, thigh_pose


@pytest.fixture(scope="module")
def segments():
    return load_stride(kinematics="segments")


def _raw(name):
    _, header, data, _ = read_table(None)
    return data[:, header.index(name)]


def _raw_time(gait):
    pct = _raw("percent_stride") / 100.0
    return pct * gait.period


def test_condition_channel_reproduces_the_loaders_own_conditioning():
    """The segment channels are conditioned exactly as load_gait conditions its own (guards against drift)."""
    gait = default_gait()
    again = condition_channel(
        _raw_time(gait), np.radians(_raw("knee_flexion_deg")), gait=gait, closure_fraction=0.05
    )
    np.testing.assert_allclose(again, gait.channels["knee_angle"], atol=1e-12)


def test_segment_joint_angles_are_differences_of_the_segment_angles(segments):
    t = _raw_time(segments)
    leg = condition_channel(t, np.radians(_raw("leg_angle_deg")), gait=segments, closure_fraction=0.05)
    foot = condition_channel(t, np.radians(_raw("foot_angle_deg")), gait=segments, closure_fraction=0.05)
    offset = ankle_offset(
        leg_angle=np.radians(_raw("leg_angle_deg")),
        foot_angle=np.radians(_raw("foot_angle_deg")),
        ankle_angle=np.radians(_raw("ankle_dorsiflexion_deg")),
    )
    np.testing.assert_allclose(
        segments.channels["knee_angle"], segments.channels["thigh_angle"] - leg, atol=1e-12
    )
    np.testing.assert_allclose(segments.channels["ankle_angle"], foot - leg - offset, atol=1e-12)
    assert math.degrees(offset) == pytest.approx(61.96, abs=0.01)


def test_mujoco_pose_has_the_segment_angles(segments):
    """Posed in MuJoCo, the shank points along the leg angle and the foot frame along foot − c: pose, joint
    angles (and the torques computed from them) are one set."""
    lm = build_model(default_design(), geometry=GROUNDED_FOOT)
    m, d = lm.model, mujoco.MjData(lm.model)
    s = segments.sample(segments.knots[:-1])
    pos, quat = thigh_pose(s)
    t = _raw_time(segments)[:-1]
    assert np.allclose(segments.knots[:-1], t) or segments.cutoff_hz is not None
    for k in range(0, s.time.size, 7):
        d.mocap_pos[lm.mocap_ids[0]], d.mocap_quat[lm.mocap_ids[0]] = pos[k], quat[k]
        d.qpos[lm.hinges[0]["knee"][0]] = s.knee_angle[k]
        d.qpos[lm.hinges[0]["ankle"][0]] = s.ankle_angle[k]
        mujoco.mj_kinematics(m, d)
        shank_z = d.xmat[m.body("shank").id].reshape(3, 3)[:, 2]
        foot_z = d.xmat[m.body("foot").id].reshape(3, 3)[:, 2]
        shank_angle = math.atan2(shank_z[2], shank_z[0])
        foot_angle = math.atan2(foot_z[2], foot_z[0])
        assert shank_angle == pytest.approx(s.thigh_angle[k] - s.knee_angle[k], abs=1e-9)
        assert foot_angle == pytest.approx(s.thigh_angle[k] - s.knee_angle[k] + s.ankle_angle[k], abs=1e-9)


def test_foot_rests_on_the_floor_from_heel_strike_to_toe_off(segments):
    """Lowest point within 5 mm of the floor in stance, contact margin ≤ 2 mm, MuJoCo heel contact and toe-off
    within one gait frame of the force plate's GRF onset and offset, contact through the whole stance."""
    frame = segments.period / (segments.knots.size - 1)
    contacts = contact_schedule(segments)
    t = contacts.time
    toe_off = segments.events.toe_off
    stance = t < toe_off
    lowest = np.min(np.vstack(list(foot_heights(segments, t).values())), axis=0)
    assert np.max(np.abs(lowest[stance])) <= 5e-3
    assert GROUNDED_FOOT.contact_margin <= 2e-3
    lm = build_model(default_design(), geometry=GROUNDED_FOOT)
    for name in ("heel", "forefoot", "toe"):
        assert lm.model.geom_margin[lm.model.geom(name).id] == pytest.approx(GROUNDED_FOOT.contact_margin)
    on = contacts.heel | contacts.toe
    assert on[t < toe_off - frame].all()  # in contact through stance (toe-off itself may come a frame early)
    rise = t[np.flatnonzero(contacts.heel & ~np.roll(contacts.heel, 1))]
    fall = t[np.flatnonzero(~on & np.roll(on, 1))]
    assert rise.size == 1 and fall.size == 1
    assert abs((rise[0] - segments.period) if rise[0] > 0.5 * segments.period else rise[0]) <= frame
    assert abs(fall[0] - toe_off) <= frame
    # MuJoCo's contact agrees with the planar sphere heights it is computed from.
    assert not np.any(on & (lowest > GROUNDED_FOOT.contact_margin + 1e-6))


def test_tabulated_kinematics_float_the_foot():
    gait = load_stride(kinematics="tabulated")
    t, _ = stride_grid(gait, 1e-3)
    lowest = np.min(np.vstack(list(foot_heights(gait, t).values())), axis=0)
    assert np.max(lowest[t < gait.events.toe_off]) > 0.03


def test_hip_correction_is_small_smooth_and_reported(segments):
    corr = segments.hip_correction
    assert corr is not None and corr.shape == segments.knots.shape
    assert 0.005 < np.max(np.abs(corr)) < 0.02
    # Smooth: its spectrum stops near the correction's cut-off.
    spectrum = np.abs(np.fft.rfft(corr[:-1]))
    f = np.fft.rfftfreq(corr.size - 1, d=segments.period / (corr.size - 1))
    assert np.max(spectrum[f > 20.0], initial=0.0) < 0.01 * np.max(spectrum)


def test_grounded_foot_is_placed_from_the_markers():
    shapes = marker_foot_geometry()
    for name, point, radius in (
        ("heel", GROUNDED_FOOT.heel_point, GROUNDED_FOOT.heel_radius),
        ("forefoot", GROUNDED_FOOT.forefoot_point, GROUNDED_FOOT.forefoot_radius),
        ("toe", GROUNDED_FOOT.toe_point, GROUNDED_FOOT.toe_radius),
    ):
        assert shapes[name].point == pytest.approx(point, abs=1e-4)
        assert shapes[name].radius == pytest.approx(radius, abs=1e-4)


def test_ground_reaction_is_attached_and_scaled(segments):
    g = segments.ground
    assert g is not None
    force, _ = g.sample(np.array([0.3 * segments.period, 0.8 * segments.period]))
    assert force[1, 1] == 0.0  # swing
    peak = float(np.max(_raw("grf_y_N")))
    assert np.max(g.force_y) == pytest.approx(peak * 75.0 / 56.7)


def test_unknown_mode_and_missing_columns_are_named(tmp_path):
    with pytest.raises(GaitError, match="kinematics must be one of"):
        load_stride(kinematics="joints")
    with pytest.raises(GaitError, match="torques must be one of"):
        load_stride(torques="winter")
    src = tmp_path / "no_segments.csv"
    _, header, data, _ = read_table(None)
    keep = [h for h in header if h not in ("leg_angle_deg", "foot_angle_deg")]
    rows = [",".join(keep)] + [
        ",".join("" if np.isnan(v) else repr(float(v)) for v, h in zip(r, header, strict=True) if h in keep)
        for r in data
    ]
    src.write_text("# subject_mass_kg = 56.7\n" + "\n".join(rows) + "\n", encoding="utf-8")
    load_stride(src)  # tabulated needs no segment angles
    with pytest.raises(GaitError, match="leg angle"):
        load_stride(src, kinematics="segments")
    with pytest.raises(GaitError, match="ground reaction"):
        load_stride(src, torques="dynamics")


def test_a_missing_centre_of_pressure_in_stance_is_named(tmp_path):
    _, header, data, _ = read_table(None)
    data = data.copy()
    data[10, header.index("cop_x_m")] = np.nan
    rows = [",".join(header)] + [",".join("" if np.isnan(v) else repr(float(v)) for v in r) for r in data]
    src = tmp_path / "cop.csv"
    src.write_text("# subject_mass_kg = 56.7\n" + "\n".join(rows) + "\n", encoding="utf-8")
    # line 1 the '#' line, line 2 the header: data row 10 is the file's line 13
    with pytest.raises(GaitError, match=r"'cop_x_m' is missing at row 13, in stance"):
        load_stride(src)


def test_kinematics_messages_give_the_files_line_numbers_with_comment_lines(tmp_path):
    """Comment and blank lines before and inside the data: every row number is the line an editor shows."""
    _, header, data, _ = read_table(None)
    cells = [",".join("" if np.isnan(v) else repr(float(v)) for v in r) for r in data]

    def write(name: str, column: str, row: int) -> tuple[Path, int]:
        bad = [c.split(",") for c in cells]
        bad[row][header.index(column)] = ""
        body = [",".join(c) for c in bad]
        lines = ["# a stride with notes", "# subject_mass_kg = 56.7", "", "# columns below", ",".join(header),
                 *body[:5], "# a note between data rows", *body[5:]]
        path = tmp_path / name
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")
        marked = [i for i, line in enumerate(lines, start=1) if line == ",".join(bad[row])]
        return path, marked[0]

    path, line = write("leg.csv", "leg_angle_deg", 8)
    with pytest.raises(GaitError, match=rf"leg angle has a missing value at row {line}$"):
        load_stride(path, kinematics="segments")
    assert line == 15  # 4 header lines + the header + 5 rows + the note, then row 8 (0-based) is line 15
    path, line = write("cop.csv", "cop_x_m", 12)
    with pytest.raises(GaitError, match=rf"'cop_x_m' is missing at row {line}, in stance"):
        load_stride(path)
