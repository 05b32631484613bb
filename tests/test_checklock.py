"""``mjleg check-lock``: lock timing vs the MuJoCo foot contact, the paper's criteria, contact sensitivity."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from mjleg.checks.lock_timing import (
    CheckLockSettings,
    check_lock,
    evaluate_criteria,
    foot_events,
    format_report,
    report_dict,
    rerun_entries,
    shift_heel_contact,
)
from mjleg.cli import main
from mjleg.errors import DesignError
from mjleg.params import Config, LegDesign, default_design
from mjleg.sim.gait import default_gait
from mjleg.sim.kinematics import load_stride
from mjleg.sim.lock import LockSettings
from mjleg.sim.rollout import ContactSchedule, RolloutSettings
from mjleg.sim.trace import LockEvent

DOC = Path(__file__).resolve().parents[1] / "docs" / "check-lock.md"
LOCK_CRITERIA = ("lock_at_extremum", "unlock_unloaded", "transitions_per_stride")


@pytest.fixture(scope="module")
def walk():
    return default_gait()


@pytest.fixture(scope="module")
def report(walk):
    """The default LPS design on the default gait, with the default ±10 ms sensitivity (3 rollouts)."""
    return check_lock(default_design(), walk)


def _failed(rep) -> set[tuple[str, str]]:
    return {(c.joint, c.name) for c in rep.failed}


def _sea(unit):
    return unit.replace(config=Config.SEA, parallel_stiffness=0.0)


# ------------------------------------------------------------------------------------------ default design


def test_default_design_passes_every_criterion_but_fails_on_the_floating_contact(report):
    """On the tabulated kinematics every lock criterion holds, but the MuJoCo contact is not where the force
    plate says (the foot floats): the verdict fails instead of printing "no" and then PASS."""
    assert all(c.passed is True for c in report.criteria)  # both joints are LPS: nothing is n/a
    assert not report.contact_agrees and not report.passed
    text = format_report(report)
    assert "FAIL: contact events disagree with the force plate (heel contact -25 ms, toe-off -31 ms" in text
    assert report_dict(report)["passed"] is False and report_dict(report)["contact_agrees"] is False
    assert {(c.joint, c.name) for c in report.criteria} == {
        ("knee", "lock_at_extremum"),
        ("knee", "lock_before_heel_contact"),
        ("knee", "unlock_unloaded"),
        ("knee", "no_swing_torque"),
        ("knee", "transitions_per_stride"),
        ("ankle", "lock_after_heel_contact"),
        ("ankle", "lock_at_extremum"),
        ("ankle", "unlock_unloaded"),
        ("ankle", "no_swing_torque"),
        ("ankle", "transitions_per_stride"),
    }


def test_default_lock_sequence_follows_the_paper(report):
    """Ankle: armed at heel contact, locked at the plantarflexion minimum, released unloaded before toe-off.
    Knee: armed in late swing, locked at maximum extension before heel contact, released unloaded in stance.
    """
    period = report.period
    trace = report.trace
    by = {(t.joint, t.target): t for t in report.transitions}
    assert len(report.transitions) == 6
    hc = report.event("heel contact").simulated
    toe_off = report.event("toe-off").simulated
    assert by["ankle", "armed"].time == pytest.approx(hc)
    ankle_lock = by["ankle", "locked"]
    # The lock angle is the minimum of the ankle angle over early stance (to within one sample's change).
    early = (trace.time < 0.2 * period) | (trace.time >= hc)
    assert ankle_lock.angle == pytest.approx(trace.ankle.angle[early].min(), abs=math.radians(0.05))
    assert by["ankle", "free"].offset < 0 and by["ankle", "free"].time < toe_off  # released before toe-off
    assert by["ankle", "free"].load < 1.0
    knee_lock = by["knee", "locked"]
    assert knee_lock.offset < 0  # before heel contact
    late_swing = trace.time > 0.8 * period
    assert knee_lock.angle == pytest.approx(trace.knee.angle[late_swing].min(), abs=math.radians(0.05))
    assert by["knee", "free"].load < 1.0
    assert "at the maximum plantarflexion" in ankle_lock.description
    assert "before heel contact" in knee_lock.description


def test_criterion_values_are_the_measurements(report):
    trace = report.trace
    knee_margin = report.criterion("knee", "lock_before_heel_contact")
    lock = next(t for t in report.transitions if t.joint == "knee" and t.target == "locked")
    assert knee_margin.value == pytest.approx(-1e3 * lock.offset)
    swing = report.criterion("ankle", "no_swing_torque")
    assert swing.value <= np.max(np.abs(trace.ankle.parallel_torque))
    assert swing.threshold == CheckLockSettings().swing_torque_threshold
    unload = report.criterion("knee", "unlock_unloaded")
    assert unload.value == max(e.load for e in trace.events if e.joint == "knee" and e.target == "free")
    assert report.criterion("ankle", "transitions_per_stride").value == 3.0


def test_contact_events_against_the_data(report, walk):
    """The MuJoCo heel contact and toe-off are earlier than the data's by more than one 14 ms frame: the rigid
    chain puts the foot 1–2.5 cm above the floor in mid-stance, so contacts use a 15 mm margin (documented
    in docs/check-lock.md with these numbers)."""
    hc, flat, heel_off, toe_off = (
        report.event(n) for n in ("heel contact", "foot flat", "heel-off", "toe-off")
    )
    assert hc.data == 0.0 and toe_off.data == pytest.approx(walk.events.toe_off)
    assert hc.offset * 1e3 == pytest.approx(-25.0, abs=2.0)
    assert toe_off.offset * 1e3 == pytest.approx(-31.0, abs=2.0)
    assert hc.within_tolerance is False and toe_off.within_tolerance is False
    assert flat.simulated is None  # heel and toe are never in contact together with this kinematics
    assert heel_off.simulated is not None and heel_off.data is None
    doc = DOC.read_text(encoding="utf-8")
    for e in (hc, toe_off):
        assert f"{1e3 * e.offset:.0f} ms" in doc, (
            f"docs/check-lock.md must state the measured {e.name} offset"
        )


def test_heel_contact_sensitivity_of_the_default_design(report):
    """A ±10 ms error of the heel-contact signal only moves the ankle's arming: the ratchet still locks at the
    plantarflexion minimum, so no criterion and no energy changes."""
    assert [r.shift_ms for r in report.sensitivity] == [-10.0, 10.0]
    for row in report.sensitivity:
        assert row.changed == ()
        moved = {k: v for k, v in row.time_changes.items() if v != 0.0}
        assert set(moved) == {"ankle armed"}
        assert moved["ankle armed"] == pytest.approx(row.applied_shift)
        assert row.energy.motor_mechanical == pytest.approx(report.energy.motor_mechanical, rel=1e-9)
    w = report.arming_window
    assert w is not None and w.delay > 0.05 and w.advance > 0.01


def test_energy_per_stride(report):
    e = report.energy
    assert e.motor_mechanical >= e.motor_positive_work > 0.0
    try:
        from mjleg.electrical.energy import run_electrical  # noqa: F401
    except ImportError:
        assert e.electrical is None and e.note
    else:
        assert (
            e.electrical is not None and math.isfinite(e.electrical) and e.electrical > 0.0 and e.note == ""
        )


def test_report_dict_is_json_and_rerun_entries_are_ordered(report):
    data = json.loads(json.dumps(report_dict(report), allow_nan=False))
    assert data["passed"] is False and data["contact_agrees"] is False  # tabulated: the foot floats
    assert len(data["criteria"]) == len(report.criteria)
    assert {t["description"] for t in data["transitions"]} == {t.description for t in report.transitions}
    entries = rerun_entries(report)
    assert [e.time for e in entries] == sorted(e.time for e in entries)
    assert sum(e.path.startswith("events/lock/") for e in entries) == len(report.transitions)
    assert all(e.level == "INFO" for e in entries)


# ------------------------------------------------------------------------------------------ wrong designs


def test_ankle_armed_too_late_fails_the_extremum_criterion(walk):
    """A heel-contact detector 120 ms late arms the ankle after its plantarflexion minimum: it locks late."""
    rep = check_lock(default_design(), walk, heel_shift_ms=120.0, shifts_ms=(), electrical=False)
    assert _failed(rep) == {("ankle", "lock_at_extremum")}
    assert rep.criterion("ankle", "lock_at_extremum").value > 10.0


def test_ankle_armed_too_early_locks_before_heel_contact(walk):
    """Armed 150 ms early (still dorsiflexing in swing) the ankle locks at once: before heel contact, away
    from the minimum, and the spring then loads in swing."""
    rep = check_lock(default_design(), walk, heel_shift_ms=-150.0, shifts_ms=(), electrical=False)
    assert _failed(rep) == {
        ("ankle", "lock_after_heel_contact"),
        ("ankle", "lock_at_extremum"),
        ("ankle", "no_swing_torque"),
    }
    assert rep.criterion("ankle", "lock_after_heel_contact").value < 0.0


def test_knee_lock_released_under_load_fails_the_unload_criterion(walk):
    base = default_design()
    design = LegDesign(knee=base.knee, ankle=_sea(base.ankle))
    lock = LockSettings(engage_load=20.0, unload_load=10.0)
    rep = check_lock(
        design, walk, rollout_settings=RolloutSettings(lock=lock), shifts_ms=(), electrical=False
    )
    assert _failed(rep) == {("knee", "unlock_unloaded")}
    assert rep.criterion("knee", "unlock_unloaded").value > 5.0
    assert all(rep.criterion("ankle", n).passed is None for n in ("lock_after_heel_contact", *LOCK_CRITERIA))


def test_fss_engaging_in_swing_fails_the_swing_torque_criterion(walk):
    base = default_design()
    design = base.replace_joint(base.ankle.replace(config=Config.FSS, engagement_angle=math.radians(-25.0)))
    rep = check_lock(design, walk, shifts_ms=(), electrical=False)
    assert _failed(rep) == {("ankle", "no_swing_torque")}
    assert rep.criterion("ankle", "no_swing_torque").value > 100.0
    assert rep.criterion("ankle", "lock_at_extremum").status == "n/a"
    assert rep.arming_window is None


def test_fss_engaging_only_in_stance_passes(walk):
    base = default_design()
    design = base.replace_joint(base.ankle.replace(config=Config.FSS, engagement_angle=math.radians(5.0)))
    rep = check_lock(design, walk, shifts_ms=(), electrical=False)
    # Every criterion holds (the tabulated contact fails the verdict).
    assert not rep.failed, format_report(rep)


def test_knee_spring_still_loaded_in_swing_fails_the_swing_torque_criterion(walk):
    """theta_r = 0 keeps the knee spring loaded in mid-stance, so the lock never unloads before swing."""
    base = default_design()
    design = base.replace_joint(base.knee.replace(engagement_angle=0.0))
    rep = check_lock(design, walk, shifts_ms=(), electrical=False)
    assert _failed(rep) == {("knee", "no_swing_torque")}


def test_chatter_fails_the_transition_count(report, walk):
    """A lock that toggles twice more in the stride fails the transition count, and only that."""
    trace = report.trace
    extra = tuple(
        LockEvent(time=0.3 + 0.001 * i, joint="ankle", source=s, target=t, cause="test", load=0.0, angle=0.0)
        for i, (s, t) in enumerate((("locked", "armed"), ("armed", "locked")))
    )
    chattering = dataclasses.replace(trace, events=tuple(sorted(trace.events + extra, key=lambda e: e.time)))
    crit = evaluate_criteria(chattering, default_design(), report.foot_events, CheckLockSettings())
    failed = {(c.joint, c.name) for c in crit if c.passed is False}
    assert failed == {("ankle", "transitions_per_stride")}
    assert next(c for c in crit if c.joint == "ankle" and c.name == "transitions_per_stride").value == 5.0


def test_thresholds_are_overridable(report):
    strict = CheckLockSettings(unload_threshold=0.3)
    crit = evaluate_criteria(report.trace, default_design(), report.foot_events, strict)
    assert {(c.joint, c.name) for c in crit if c.passed is False} == {("knee", "unlock_unloaded")}


def test_sensitivity_row_reports_the_criterion_a_large_shift_breaks(report, walk):
    delay_ms = 1e3 * report.arming_window.delay
    rep = check_lock(default_design(), walk, shifts_ms=(delay_ms - 5.0, delay_ms + 10.0), electrical=False)
    inside, beyond = rep.sensitivity
    assert inside.changed == ()
    assert beyond.changed == ("ankle lock_at_extremum",)
    assert beyond.time_changes["ankle locked"] > 0.0


def test_all_sea_design_has_only_the_swing_criterion(walk):
    base = default_design()
    design = LegDesign(knee=_sea(base.knee), ankle=_sea(base.ankle))
    rep = check_lock(design, walk, shifts_ms=(), electrical=False)
    assert not rep.failed
    applicable = {(c.joint, c.name) for c in rep.criteria if c.passed is not None}
    assert applicable == {("knee", "no_swing_torque"), ("ankle", "no_swing_torque")}


# ------------------------------------------------------------------------------------------ units


def test_foot_events_of_a_synthetic_contact(walk):
    """Heel on 1.000 s → 0.200 s (wrapping), toe on 0.150 → 0.600 s: flat at 0.150, heel-off 0.200."""
    n = 1060
    t = np.arange(n) * walk.period / n
    heel = (t >= 1.0) | (t < 0.2)
    toe = (t >= 0.15) & (t < 0.6)
    ev = {
        e.name: e for e in foot_events(ContactSchedule(time=t, heel=heel, toe=toe), walk, CheckLockSettings())
    }
    assert ev["heel contact"].simulated == pytest.approx(1.0)
    assert ev["heel contact"].offset == pytest.approx(-0.06)  # wraps: 1.000 s is 60 ms before the next 0
    assert ev["foot flat"].simulated == pytest.approx(0.15)
    assert ev["heel-off"].simulated == pytest.approx(0.2)
    assert ev["toe-off"].simulated == pytest.approx(0.6)
    assert ev["toe-off"].offset == pytest.approx(0.6 - walk.events.toe_off)


def test_shift_heel_contact_rolls_whole_samples():
    t = np.arange(10) * 0.01
    heel = np.zeros(10, bool)
    heel[[0, 1]] = True
    toe = np.arange(10) > 5
    delayed = shift_heel_contact(ContactSchedule(time=t, heel=heel, toe=toe), 0.021)
    np.testing.assert_array_equal(np.flatnonzero(delayed.heel), [2, 3])
    np.testing.assert_array_equal(delayed.toe, toe)
    advanced = shift_heel_contact(ContactSchedule(time=t, heel=heel, toe=toe), -0.01)
    np.testing.assert_array_equal(np.flatnonzero(advanced.heel), [0, 9])


@pytest.mark.parametrize(
    "kwargs",
    [
        {"unload_threshold": 0.0},
        {"swing_torque_threshold": -1.0},
        {"max_transitions": 0},
        {"extremum_tolerance_steps": 1.5},
        {"extremum_window": 0.5},
        {"knee_lock_margin_ms": float("nan")},
    ],
)
def test_settings_are_validated(kwargs):
    with pytest.raises(DesignError):
        CheckLockSettings(**kwargs)


# ------------------------------------------------------------------------------------------ CLI


def test_grounded_contact_agrees_and_the_default_design_passes():
    """On the segment kinematics (the check-lock default) the contact events agree with the force plate and
    the default design passes every criterion (its knee engages at 7.4°, above the segment knee's mid-stance
    minimum of 7.3°); a knee engaging at 6.3°, below that minimum, never unloads in stance."""
    walk = load_stride(kinematics="segments")
    design = default_design()
    rep = check_lock(design, walk, shifts_ms=(), electrical=False)
    assert rep.contact_agrees and rep.passed, format_report(rep)
    for name in ("heel contact", "toe-off"):
        assert abs(rep.event(name).offset) <= 1e-3 * CheckLockSettings().contact_tolerance_ms
    low = check_lock(design.replace_joint(design.knee.replace(engagement_angle=0.11)), walk, shifts_ms=(),
                     electrical=False)
    assert low.contact_agrees and _failed(low) == {("knee", "no_swing_torque")}


def test_cli_writes_json_and_exits_0_when_the_design_passes(tmp_path, capsys):
    out = tmp_path / "lock.json"
    rrd = tmp_path / "check.rrd"
    argv = ["check-lock", "--shift-ms", "0", "--set", "knee.engagement_angle=0.14", "--json", str(out),
            "--rrd", str(rrd)]
    assert main(argv) == 0
    chunk_module = pytest.importorskip("rerun.chunk")
    entities = {c.entity_path for c in chunk_module.RrdReader(rrd).store().stream()}
    assert {"/events/foot", "/events/lock/ankle", "/events/lock/knee"} <= entities
    assert {"/world/ground_reaction", "/state/force_plate_contact"} <= entities
    data = json.loads(out.read_text(encoding="utf-8"))
    assert data["passed"] is True and data["sensitivity"] == []
    assert "PASS" in capsys.readouterr().out


def test_cli_exits_1_when_a_criterion_fails(capsys):
    code = main(
        [
            "check-lock",
            "--shift-ms",
            "0",
            "--set",
            "knee.engagement_angle=0.14",
            "--set",
            "ankle.config=fss",
            "--set",
            "ankle.engagement_angle=-0.44",
        ]
    )
    assert code == 1
    assert "FAIL: ankle no_swing_torque" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv",
    [
        ["check-lock", "--threshold", "nonsense=1"],
        ["check-lock", "--threshold", "unload_threshold=-1"],
        ["check-lock", "--shift-ms", "900"],
    ],
)
def test_cli_exits_2_on_bad_input(argv, capsys):
    assert main(argv) == 2
    assert "mjleg: error:" in capsys.readouterr().err
