"""The study against the paper: Table I motors, the gait's work, the lock engagement, verdicts and the
sensitivity table (mjleg.study.sensitivity)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mjleg.errors import DesignError, GaitError, MotorError, OptimiseError
from mjleg.motors import TABLE_I, builtin_catalogue, paper_motors, table1_catalogue
from mjleg.sim.gait import PAPER_NET_WORK_J, default_gait, with_net_work
from mjleg.sim.lock import LockSettings, spring_slack
from mjleg.study.report import differences_section
from mjleg.study.runner import PAPER, StudySettings
from mjleg.study.sensitivity import (
    CAUSES,
    SENSITIVITY_COMMAND,
    VARIANTS,
    SensitivityResult,
    gait_work_candidates,
    verdicts,
)

#: The paper's Table I, in its own units (mN·m, mN·m/A, ohm, g cm², g).
PAPER_TABLE_I = {
    "EC30_4p": (94.6, 13.5, 0.102, 33.3, 300),
    "EC22_4p": (53.9, 10.2, 0.209, 8.91, 175),
    "FH3274_BP4": (111.2, 28.4, 0.250, 48, 320),
}


def test_the_study_uses_table_i_by_default_and_the_datasheets_on_request():
    cat = StudySettings().catalogue
    for key, (tau_n, kt, r, inertia, mass) in PAPER_TABLE_I.items():
        m = cat[key]
        assert (1e3 * m.nominal_torque_Nm, 1e3 * m.torque_constant_Nm_per_A, m.resistance_ohm,
                1e7 * m.rotor_inertia_kg_m2, 1e3 * m.mass_kg) == pytest.approx((tau_n, kt, r, inertia, mass))
        assert m.max_speed_rad_s == builtin_catalogue()[key].max_speed_rad_s  # Table I does not give it
    assert StudySettings(motor_data="datasheet").catalogue is None  # the built-in catalogue
    assert paper_motors("datasheet")["FH3274_BP4"].nominal_torque_Nm == pytest.approx(0.158)
    assert set(table1_catalogue()) == set(TABLE_I)
    with pytest.raises(OptimiseError, match="motor_data 'x'"):
        StudySettings(motor_data="x")
    with pytest.raises(MotorError, match="must be one of"):
        paper_motors("x")


def test_a_user_motor_overrides_table_i():
    user = dataclasses.replace(builtin_catalogue()["EC30_4p"], nominal_torque_Nm=0.2)
    assert StudySettings(user_motors=(user,)).catalogue["EC30_4p"].nominal_torque_Nm == 0.2


def test_gait_scaled_to_the_papers_work():
    g = default_gait()
    scaled = with_net_work(g, PAPER_NET_WORK_J)
    assert scaled.net_work("ankle") == pytest.approx(16.0)
    assert scaled.net_work("knee") == pytest.approx(-12.0)
    assert g.net_work("ankle") == pytest.approx(24.86, abs=0.05)  # the original is untouched
    t = np.linspace(0.0, g.period, 50)
    assert np.array_equal(scaled.sample(t).ankle_angle, g.sample(t).ankle_angle)
    assert "x0.644" in scaled.source
    with pytest.raises(GaitError, match="other sign"):
        with_net_work(g, {"ankle": -1.0})


def test_gait_work_candidates_show_none_gives_the_papers_work():
    rows = {r["processing"]: r for r in gait_work_candidates()}
    whole = rows["whole stride, 75 kg"]
    assert whole["ankle_J"] == pytest.approx(24.86, abs=0.05)
    assert whole["knee_J"] == pytest.approx(-19.5, abs=0.1)
    winter = rows["whole stride, Winter's 56.7 kg unscaled"]
    assert winter["ankle_J"] == pytest.approx(whole["ankle_J"] * 56.7 / 75.0)
    assert not any(abs(r["ankle_J"] - 16) < 1 and abs(r["knee_J"] + 12) < 1 for r in rows.values())


def test_lock_engagement_mechanism_clamps_and_eq3_preloads():
    theta_r, anchor = np.array([-0.2, 0.1]), np.array([-0.1, -0.1])
    assert spring_slack(theta_r, anchor, LockSettings()).tolist() == pytest.approx([0.0, 0.2])
    eq3 = LockSettings(engagement="eq3")
    assert spring_slack(theta_r, anchor, eq3).tolist() == pytest.approx([-0.1, 0.2])
    with pytest.raises(DesignError, match="lock engagement 'x'"):
        LockSettings(engagement="x")


def test_eq3_preloads_an_lps_spring_whose_theta_r_lies_beyond_the_lock():
    from mjleg.params import default_design
    from mjleg.sim.rollout import RolloutSettings, simulate_design

    d = default_design()
    design = d.replace_joint(d.ankle.replace(engagement_angle=-0.3))  # far beyond maximum plantarflexion
    g = default_gait()
    mech = simulate_design(design, g)
    eq3 = simulate_design(design, g, settings=RolloutSettings(lock=LockSettings(engagement="eq3")))
    lock = next(e for e in mech.events if e.joint == "ankle" and e.target == "locked")
    assert lock.angle > -0.3  # the anchor is above theta_r: the mechanism engages at the anchor
    assert np.max(np.abs(eq3.ankle.parallel_torque)) > np.max(np.abs(mech.ankle.parallel_torque)) + 5.0


def _rows(ours: dict[str, float]) -> list[dict]:
    return [{"figure": k, "paper_change": PAPER[k], "our_change": ours.get(k, PAPER[k]), "note": ""}
            for k in PAPER]


def _sens(values: dict[str, dict[str, float]]) -> SensitivityResult:
    rows = tuple({"variant": v.key, "choice": v.choice, "value": v.value, "method": v.method,
                  "ratios": values.get(v.key, {}), "note": ""} for v in VARIANTS)
    return SensitivityResult(rows=rows, swarm_size=16, iterations=30, wall_time_s=1.0)


def test_verdicts_reproduced_explained_and_differs():
    rows = _rows({"knee_harvest_lps_vs_sea": 1.33, "ankle_peak_power_lps_vs_sea": 0.04,
                  "ankle_energy_lps_vs_sea": -0.20})
    sens = _sens({"baseline": {"knee_harvest_lps_vs_sea": 1.20, "ankle_peak_power_lps_vs_sea": 0.05},
                  "gait_8hz": {"knee_harvest_lps_vs_sea": 0.28, "ankle_peak_power_lps_vs_sea": -0.01}})
    v = verdicts(rows, sens)
    assert set(v) == set(PAPER)
    assert v["ankle_energy_lps_vs_sea"]["verdict"] == "reproduced"  # 4 points off
    knee = v["knee_harvest_lps_vs_sea"]
    assert knee["verdict"] == "explained"  # 1.33 + (0.28 - 1.20) = 0.41, 3 points from +38 %
    assert SENSITIVITY_COMMAND in knee["evidence"] and "+41 %" in knee["evidence"]
    assert knee["cause"].startswith("gait treatment")
    power = v["ankle_peak_power_lps_vs_sea"]
    assert power["verdict"] == "differs" and "tried" in power["evidence"] and power["cause"]
    nan = verdicts(_rows({"ankle_peak_power_lps_vs_sea": math.nan}), None)["ankle_peak_power_lps_vs_sea"]
    assert nan["verdict"] == "differs"
    assert SENSITIVITY_COMMAND in verdicts(rows, None)["knee_harvest_lps_vs_sea"]["evidence"]


def test_every_row_names_causes_that_are_variants():
    keys = {v.key for v in VARIANTS}
    assert set(CAUSES) == set(PAPER)
    for causes, why in CAUSES.values():
        assert set(causes) <= keys and why


def test_differences_section_says_what_the_paper_leaves_open():
    rows = _rows({})
    v = verdicts(rows, None)
    text = differences_section([{**r, **v[r["figure"]]} for r in rows],
                               dataclasses.make_dataclass("R", [("sensitivity", object, None)])())
    assert text.startswith("## Where mjleg differs from the paper, and why")
    assert "9 reproduced" in text and "PSO budget" in text and "objective weights" in text


def test_no_text_attributes_to_the_paper_a_budget_weights_or_a_window():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    docs = root / "docs"
    texts = [p.read_text(encoding="utf-8") for p in (docs / "paper.md", docs / "optimise.md")]
    texts += [p.read_text(encoding="utf-8") for p in (root / "mjleg" / "search").glob("study*.py")]
    texts.append((root / "mjleg" / "cli" / "study.py").read_text(encoding="utf-8"))
    for text in texts:
        flat = " ".join(text.split()).lower()
        for phrase in ("paper's budget", "the paper's 10 ms", "paper's weights", "100, the paper's"):
            assert phrase not in flat


def test_the_sensitivity_help_states_its_budget():
    """``mjleg study --help`` names the budget the sensitivity variants are optimised at."""
    from mjleg.cli import build_parser
    from mjleg.study.sensitivity import SENSITIVITY_ITERATIONS, SENSITIVITY_SWARM

    study = build_parser()._subparsers._group_actions[0].choices["study"]  # noqa: SLF001
    text = " ".join(study.format_help().split())
    assert f"{SENSITIVITY_SWARM} particles x {SENSITIVITY_ITERATIONS} iterations" in text


def _study(delta: dict[str, float]) -> dict[str, float]:
    """The paper's ratios, each moved by ``delta[row]`` (NaN: not computed)."""
    return {k: PAPER[k] + delta.get(k, 0.0) for k in PAPER}


def test_the_sensitivity_table_applies_every_variant_to_the_nine_rows_and_counts_them():
    from mjleg.study.sensitivity import sensitivity_rows

    keys = list(PAPER)
    sens = _sens({"baseline": _study({}),  # 9 of 9
                  "gait_8hz": _study({keys[0]: 0.10, keys[1]: -0.06, keys[2]: 0.049,
                                      keys[3]: math.nan, keys[4]: math.nan})})  # 5 of 9, 2 not computed
    study = _study({keys[5]: 0.08})  # the study reproduces 8 of 9
    header, table = sensitivity_rows(sens, study)
    assert header[3:12] == keys and header[12:] == ["rows within 5 points",
                                                    "rows within 5 points, applied to this study"]
    assert len(table) == 1 + len(VARIANTS)  # the paper's row, then one per variant
    assert all(len(r) == len(header) for r in table)
    by_key = dict(zip([v.key for v in VARIANTS], table[1:], strict=True))
    assert by_key["baseline"][12:] == ["9 of 9", "8 of 9"]  # its own ratios; its zero shift on the study's
    assert by_key["gait_8hz"][12:] == ["5 of 9 (2 not computed)", "4 of 9 (2 not computed)"]
    assert by_key["gait_8hz"][3:12].count("-") == 2
    assert by_key["motor_datasheet"][12] == "0 of 9 (9 not computed)"  # a variant with no ratio says so
    header, table = sensitivity_rows(sens)  # without the study: its own count only
    assert header[-1] == "rows within 5 points" and len(table[1]) == len(header)


def test_an_explanation_says_how_many_rows_its_variant_keeps_and_which_it_breaks():
    knee = "knee_harvest_lps_vs_sea"
    rows = _rows({knee: 1.35, "ankle_peak_power_lps_vs_sea": 0.04, "ankle_energy_lps_vs_sea": -0.18})
    study = {r["figure"]: r["our_change"] for r in rows}  # 6 rows reproduced (the other 3 at the paper's)
    # gait_8hz_paper_work brings the knee row to +33 % but moves three reproduced rows out of the band
    away = {"battery_rms_current_lps_vs_sea": 0.14, "total_energy_transfer_lps_vs_sea": 0.19,
            "total_energy_transfer_fss_vs_sea": 0.21}
    base = dict(study)
    costly = {**study, knee: 0.33, **{k: study[k] + d for k, d in away.items()}}
    sens = _sens({"baseline": base, "gait_8hz_paper_work": costly})
    v = verdicts(rows, sens)[knee]
    assert v["verdict"] == "explained" and v["cause"].startswith("gait treatment and work")
    assert v["variant_rows_within"] == 4  # 3 of the 9 left the band and the 2 that differed still differ
    assert sorted(v["variant_moves_out"]) == sorted(away)
    assert "keeps 4 of 9 within 5 points" in v["evidence"]
    assert "moves 3 reproduced row(s) out" in v["evidence"]
    # a second cause that explains the row as well and breaks nothing is preferred
    clean = {**study, knee: 0.36}
    v = verdicts(rows, _sens({"baseline": base, "gait_8hz_paper_work": costly, "closure_10pct": clean}))[knee]
    assert v["cause"].startswith("end closure") and v["variant_rows_within"] == 7
    assert v["variant_moves_out"] == [] and "every reproduced row among them" in v["evidence"]
    for other in verdicts(rows, sens).values():
        if other["verdict"] != "explained":
            assert other["variant_rows_within"] is None and other["variant_moves_out"] == []
    rows_v = [{**r, **verdicts(rows, sens)[r["figure"]]} for r in rows]
    text = differences_section(rows_v, dataclasses.make_dataclass("R", [("sensitivity", object, sens)])())
    assert "1 explained by a named cause (1 of them by a variant that moves reproduced rows out" in text


def test_the_end_closure_variants_change_the_gait_only_near_its_ends():
    from mjleg.sim.gait import close_periodic
    from mjleg.study.sensitivity import end_samples_fraction

    g = default_gait()
    assert g.closure_fraction == 0.05
    by_key = {v.key: v for v in VARIANTS}
    for key, fraction in (("closure_end_samples", end_samples_fraction(g)), ("closure_10pct", 0.10)):
        other = by_key[key].gait(g)
        assert other.closure_fraction == pytest.approx(fraction)
        assert np.array_equal(other.knots, g.knots)
        reach = max(fraction, 0.05) * g.period  # where either closure's ramps reach
        inner = (g.knots > reach) & (g.knots < g.period - reach)
        for name in ("knee_torque", "ankle_torque", "knee_angle", "ankle_angle"):
            a, b = g.channels[name], other.channels[name]
            assert np.array_equal(a[inner], b[inner]), name  # the samples between the ramps untouched
            assert a[0] == a[-1] and b[0] == b[-1] and b[0] == pytest.approx(a[0])  # both close at the mean
        assert not np.array_equal(g.channels["knee_torque"], other.channels["knee_torque"])
    ends = by_key["closure_end_samples"].gait(g)
    raw = ends.channels["knee_torque"]
    assert np.count_nonzero(raw != close_periodic(g.knots, raw, fraction=end_samples_fraction(g))) == 0
    assert ends.net_work("knee") == pytest.approx(-19.04, abs=0.05)  # -19.50 J with the 5 % closure
    assert by_key["closure_10pct"].gait(g).net_work("knee") == pytest.approx(-21.44, abs=0.05)


def test_the_paper_page_lists_every_variant_and_the_end_closure_as_left_open():
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "paper.md").read_text(encoding="utf-8")
    variants = text[text.index("| row | choice | value | method |"):]
    variants = variants[:variants.index("\n\n")]
    listed = {k.strip(" `") for line in variants.splitlines()[2:] for k in line.split("|")[1].split(",")}
    assert listed == {v.key for v in VARIANTS}
    left_open = text[text.index("| left open by the paper |"):]
    left_open = left_open[:left_open.index("\n\n")]
    assert "end closure" in left_open and "closure_fraction" in left_open


def _pct_cell(cell: str) -> float | None:
    return None if cell == "-" else float(cell.removesuffix(" %"))


def test_the_shipped_sensitivity_table_has_every_variant_on_nine_rows_and_counts_them():
    """docs/paper.md's generated table (docs/make_figures.py): one row per variant, nine ratio cells each, and
    a count of the cells within 5 points of the paper's row that the printed (rounded) cells bear out."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "paper.md").read_text(encoding="utf-8")
    block = text[text.index("<!-- begin sensitivity"):text.index("<!-- end sensitivity -->")]
    lines = [[c.strip() for c in line.strip("|").split("|")] for line in block.splitlines()[1:] if line]
    header, rows = lines[0], lines[2:]
    assert header[3:12] == list(PAPER) and header[12] == "rows within 5 points"
    paper, variants = rows[0], rows[1:]
    assert [_pct_cell(c) for c in paper[3:12]] == [round(100 * v) for v in PAPER.values()]
    assert [r[1] for r in variants] == [v.value for v in VARIANTS]
    for r in variants:
        assert len(r) == len(header)
        gaps = [None if (o := _pct_cell(c)) is None else abs(o - _pct_cell(p))
                for c, p in zip(r[3:12], paper[3:12], strict=True)]
        sure = sum(g is not None and g <= 4 for g in gaps)  # the cells are rounded to 1 point
        edge = sum(g == 5 for g in gaps)
        count, _, rest = r[12].partition(" of 9")
        assert sure <= int(count) <= sure + edge, r[:2]
        missing = gaps.count(None)
        assert rest == (f" ({missing} not computed)" if missing else ""), r[:2]
