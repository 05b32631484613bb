"""One-joint gaits: a file with only ankle (or only knee) columns simulates that joint alone; the other
joint is absent from every output (not zeros); the supply says which joints it covers; the study runs that
joint's optimisations only; check-lock refuses."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest
from winter import table_text

from mjleg.cli import main
from mjleg.errors import GaitError, MjlegError
from mjleg.params import default_design
from mjleg.sim.gait import load_gait
from mjleg.sim.rollout import RolloutSettings, simulate_design

COLUMNS = {"ankle": ["percent_stride", "ankle_dorsiflexion_deg", "ankle_plantarflexor_moment_Nm"],
           "knee": ["percent_stride", "knee_flexion_deg", "knee_extensor_moment_Nm"]}


ONE_JOINT_META = "# subject_mass_kg = 56.7\n# period_s = 1.06\n# toe_off_percent = 60.9\n"


def one_joint_file(tmp_path, joint, meta=ONE_JOINT_META):
    rows = list(csv.reader(io.StringIO(table_text())))
    idx = [rows[0].index(c) for c in COLUMNS[joint]]
    buf = io.StringIO()
    csv.writer(buf).writerows([[r[i] for i in idx] for r in rows])
    path = tmp_path / f"{joint}.csv"
    path.write_text(meta + buf.getvalue())
    return path


@pytest.mark.parametrize("joint", ["ankle", "knee"])
def test_one_joint_gait_simulates_that_joint_as_in_the_full_stride(tmp_path, joint):
    """The joints are prescribed, so a joint's unit barely feels the other (the knee through the tiny inertias
    the ankle unit adds to the shank, ≤ 1e-8 relative): the one-joint stride equals the full stride's series
    of that joint; the ankle lock here sees the stance-phase contact (heel contact to the data's toe-off)
    instead of MuJoCo's, and switches at the same steps."""
    gait = load_gait(one_joint_file(tmp_path, joint))
    assert gait.joints == (joint,) and "thigh_angle" in gait.standins
    with pytest.raises(GaitError, match="has no"):
        gait.net_work("knee" if joint == "ankle" else "ankle")
    full = load_gait()
    assert gait.net_work(joint) == pytest.approx(full.net_work(joint), rel=0.05)  # no kinematic closure diff
    settings = RolloutSettings(max_strides=2)
    one = simulate_design(default_design(), gait, timestep=2e-3, settings=settings)
    assert getattr(one, "knee" if joint == "ankle" else "ankle") is None
    both = simulate_design(default_design(), full, timestep=2e-3, settings=settings)
    a, b = one.joint(joint).motor_torque, both.joint(joint).motor_torque
    assert np.max(np.abs(a - b)) <= 1e-6 * np.max(np.abs(b))


def test_without_thigh_hip_or_toe_off_the_contact_is_refused(tmp_path):
    with pytest.raises(GaitError, match=r"toe_off_percent"):
        load_gait(one_joint_file(tmp_path, "ankle", meta="# subject_mass_kg = 56.7\n# period_s = 1.06\n"))


def test_a_joint_with_only_one_column_is_refused(tmp_path):
    path = one_joint_file(tmp_path, "ankle")
    text = path.read_text().replace("ankle_plantarflexor_moment_Nm", "knee_extensor_moment_Nm")
    path.write_text(text)
    with pytest.raises(GaitError, match=r"missing column for knee angle \(the file has the knee torque\)"):
        load_gait(path)


@pytest.mark.timeout(300)
def test_replay_of_an_ankle_only_gait_has_no_knee_anywhere(tmp_path, capsys):
    gait = one_joint_file(tmp_path, "ankle")
    out = tmp_path / "a.json"
    assert main(["replay", "--gait", str(gait), "--timestep", "0.002", "--json", str(out),
                 "--out", str(tmp_path / "a.npz")]) == 0
    text = capsys.readouterr().out
    assert "note: ankle only" in text and "energy transfer between the knee and the ankle needs both" in text
    data = json.loads(out.read_text())
    assert data["joints_simulated"] == ["ankle"] and list(data["joints"]) == ["ankle"]
    e = data["electrical"]
    for stage in ("drivetrain", "motor", "thermal", "energy"):
        assert "ankle" in e[stage] and "knee" not in e[stage], stage
    assert e["energy"]["joints"] == ["ankle"] and e["supply"]["joints"] == ["ankle"]
    assert e["energy"]["total_electrical_energy"] == pytest.approx(e["energy"]["ankle"]["electrical_energy"])
    assert e["supply"]["with_transfer"]["peak_driver_gain_knee"] is None
    assert not [k for k in np.load(tmp_path / "a.npz").files if k.startswith("knee")]
    with pytest.raises(MjlegError):  # nothing half-done: the recorder refuses a one-joint gait up front
        from mjleg.cli.output_flags import recorder

        recorder(load_gait(gait))


@pytest.mark.timeout(300)
def test_optimize_on_a_one_joint_gait(tmp_path, capsys):
    gait = one_joint_file(tmp_path, "ankle")
    base = ["optimize", "--gait", str(gait), "--swarm", "3", "--iterations", "1", "--workers", "1",
            "--no-progress", "--timestep", "0.002"]
    assert main([*base, "--joint", "knee", "--actuator", "sea", "--out", str(tmp_path / "k.json")]) == 2
    assert "the gait has no knee columns" in capsys.readouterr().err
    main([*base, "--joint", "ankle", "--actuator", "sea", "--out", str(tmp_path / "a.json")])
    data = json.loads((tmp_path / "a.json").read_text())
    assert "knee" not in data["electrical"]["energy"] and data["electrical"]["energy"]["joints"] == ["ankle"]


def test_check_lock_says_it_needs_both_joints(tmp_path):
    from mjleg.checks.lock_timing import check_lock

    gait = load_gait(one_joint_file(tmp_path, "ankle"))
    with pytest.raises(MjlegError, match="check-lock needs a gait with both joints"):
        check_lock(default_design(), gait)


def _keys(obj, path=()):
    """Every (path, key) of a JSON document."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield path, k
            yield from _keys(v, (*path, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _keys(v, (*path, i))


@pytest.mark.timeout(900)
@pytest.mark.parametrize("joint", ["ankle", "knee"])
def test_study_of_a_one_joint_gait_covers_that_joint_only(tmp_path, capsys, joint):
    """mjleg study on an ankle-only (the shipped example) or a knee-only gait: that joint's optimisations
    only, its table and figure only, no supply numbers, the paper rows that need the other joint or the supply
    omitted with a note, and the report says what it covers."""
    from pathlib import Path

    from mjleg.study.runner import CASES, PAPER, SUPPLY_NEEDS_BOTH_JOINTS

    other = "knee" if joint == "ankle" else "ankle"
    example = Path(__file__).resolve().parents[1] / "docs" / "examples" / "winter2009-ankle-only.csv"
    gait = example if joint == "ankle" else one_joint_file(tmp_path, "knee")
    out = tmp_path / "s"
    assert main(["study", "--quick", "--gait", str(gait), "--motor", "EC30-4p", "--compare-limits", "none",
                 "--workers", "1", "--no-progress", "--out", str(out)]) == 0
    printed = capsys.readouterr()
    assert f"{joint} only" in printed.err and "need both joints" in printed.err
    data = json.loads((out / "study.json").read_text())
    assert data["joints"] == [joint] and list(data["net_work_J"]) == [joint]
    expected = [(c, label) for j, c, label in CASES if j == joint]
    assert [(c["config"], c["label"]) for c in data["cases"]] == expected
    assert data["tasks_run"] == len(expected)
    assert all(c["joint"] == joint for group in data["summaries"].values() for c in group)
    assert data["supply"] == [] and data["supply_note"] == SUPPLY_NEEDS_BOTH_JOINTS
    # the other joint appears nowhere as a key (the run configuration, the input, keeps its [knee]/[ankle])
    results = {k: v for k, v in data.items() if k != "configuration"}
    assert not [(p, k) for p, k in _keys(results) if k == other], f"{other} in study.json"
    supply_keys = {"battery_energy", "battery_rms_current", "battery_peak_current", "dumped_energy",
                   "with_transfer", "without_transfer"}
    assert not [k for _, k in _keys(results) if k in supply_keys]  # no supply numbers
    for c in data["cases"]:
        assert list(c["result"]["design"]) == [joint]
    compared = [r["figure"] for r in data["comparison"]]
    omitted = {r["figure"]: r["note"] for r in data["comparison_omitted"]}
    assert compared and set(compared) | set(omitted) == set(PAPER) and not set(compared) & set(omitted)
    assert all(f.startswith(joint) for f in compared)
    assert all(n.startswith("omitted: ") for n in omitted.values())
    assert "needs both joints" in omitted["total_energy_transfer_lps_vs_sea"]
    files = {p.name for p in out.iterdir()}
    tables = {"ankle": ("table2_ankle", "fig8_ankle.png"), "knee": ("table3_knee", "fig9_knee.png")}
    mine, figure = tables[joint]
    absent = {f"{tables[other][0]}.md", tables[other][1]}
    assert {f"{mine}.md", f"{mine}.csv", figure} <= files
    assert not files & (absent | {"supply.md", "supply.csv", "fig10_battery_current.png",
                                  "fig11_total_energy.png"})
    report = (out / "report.md").read_text()
    assert f"Joints covered: **{joint} only** (the gait has no {other} columns)" in report
    assert "## Supply: not computed (one joint)" in report and "Fig. 10-11 not drawn" in report
    assert f"net {joint} work" in report and f"net {other} work" not in report
    for key in omitted:
        assert f"* {key}: omitted: " in report


@pytest.mark.timeout(300)
def test_done_when_b_from_one_config_file(tmp_path, capsys):
    """Issue 13 (b): a constant-efficiency, eta_me-free, ideal-regeneration ankle SEA on an ankle-only gait
    with a user motor, from the command line and one configuration file."""
    from pathlib import Path

    cfg = Path(__file__).resolve().parents[1] / "docs" / "examples" / "constant-efficiency.toml"
    out = tmp_path / "b.json"
    assert main(["replay", "--config", str(cfg), "--timestep", "0.002", "--json", str(out)]) == 0
    capsys.readouterr()
    data = json.loads(out.read_text())
    e = data["electrical"]
    assert data["joints_simulated"] == ["ankle"]
    assert e["drivetrain"]["options"]["gearhead_model"] == "constant"
    assert e["drivetrain"]["ankle"]["chain_efficiency"] == pytest.approx(0.9)
    assert e["motor"]["options"]["efficiency_factor"] is False
    assert e["supply"]["options"]["boost_efficiency"] == 1.0
    assert data["configuration"]["ankle"]["motor"] == "EC45flat_70W"
    assert data["configuration"]["gait"]["cutoff_hz"] == 0.0
    # eta_me-free: the motor's mechanical + copper energy is its electrical energy (no eta_me loss term)
    ank = e["energy"]["ankle"]
    assert ank["efficiency_factor_loss_energy"] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.timeout(300)
def test_replay_of_a_knee_only_gait(tmp_path, capsys):
    out = tmp_path / "k.json"
    assert main(["replay", "--gait", str(one_joint_file(tmp_path, "knee")), "--timestep", "0.002",
                 "--json", str(out)]) == 0
    capsys.readouterr()
    data = json.loads(out.read_text())
    assert list(data["joints"]) == ["knee"] and "ankle" not in data["electrical"]["energy"]


def test_gait_check_of_an_ankle_only_file(tmp_path, capsys):
    path = one_joint_file(tmp_path, "ankle")
    assert main(["gait", "check", str(path), "--json", str(tmp_path / "f.json")]) == 0
    out = capsys.readouterr().out
    assert "joints: ankle" in out and "held fixed" in out and "stance phase" in out
    f = json.loads((tmp_path / "f.json").read_text())
    assert list(f["joints"]) == ["ankle"] and f["joints_present"] == ["ankle"]
