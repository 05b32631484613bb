"""Tests of the paper's study (mjleg.study.runner) in its quick mode, and of ``mjleg study``."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from mjleg.cli import main
from mjleg.electrical.feasibility import LIMIT_SETS
from mjleg.errors import OptimiseError
from mjleg.params import motor_key
from mjleg.sim.gait import default_gait
from mjleg.study.report import FIGURES, POWER_FIGURES, TABLES, comparison, write_report
from mjleg.study.runner import CASES, MOTORS, PAPER, StudySettings, quick_settings, run_study

#: The fixture's study: every case from two seeds, two motors (keeps the suite's one quick study short).
STUDY_MOTORS = ("EC30-4p", "BP3274-4p")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    result = run_study(default_gait(), settings=quick_settings(seeds=2, motors=STUDY_MOTORS))
    out = tmp_path_factory.mktemp("study")
    return result, write_report(result, out), out


def test_quick_study_runs_every_optimisation_and_supply_combination(report):
    result, _, _ = report
    assert {(c.joint, c.config, c.motor) for c in result.cases} == {
        (j, c, motor_key(m)) for j, c, _ in CASES for m in STUDY_MOTORS  # stored by their catalogue keys
    }
    assert [s.name for s in result.supply] == ["SEA", "FSS", "LPS"]
    for c in result.cases:
        assert c.result.trace is not None
        assert c.attempts[0][0] == {}  # the nominal limits are always tried first
        assert c.attempts[-1][1] == c.result.feasible
        assert len(c.attempts) == 1 or not c.attempts[0][1]  # relaxed only when the previous step failed
        assert len(c.attempt_verdicts) == len(c.attempts)  # each step's verdict, e.g. what binds at nominal
        assert all(line.startswith("INFEASIBLE: ") for line in c.attempt_verdicts[:-1])
    for s in result.supply:
        for mode in ("with_transfer", "without_transfer"):
            assert s.summary["supply"][mode]["battery_energy"] > 0
    gait = default_gait()
    t = np.linspace(0.0, gait.period, 4001)[:-1]
    s = gait.sample(t)
    for joint in ("ankle", "knee"):  # net joint work of the gait, independent of the design and the rollout
        work = float(np.sum(s.torque(joint) * s.velocity(joint)) * gait.period / t.size)
        assert result.net_work[joint] == pytest.approx(work, rel=0.01)
    assert result.net_work["ankle"] > 20.0 and result.net_work["knee"] < -15.0


def test_report_has_every_table_and_figure(report):
    _, written, out = report
    for name in TABLES:
        assert (out / f"{name}.md").read_text().startswith("| ")
        with (out / f"{name}.csv").open() as fh:
            rows = list(csv.reader(fh))
        assert len(rows) > 1
    with (out / "table2_ankle.csv").open() as fh:
        assert len(list(csv.reader(fh))) == 1 + 3 * len(STUDY_MOTORS)
    with (out / "table3_knee.csv").open() as fh:
        assert len(list(csv.reader(fh))) == 1 + 2 * len(STUDY_MOTORS)
    for fig in FIGURES + POWER_FIGURES:
        data = (out / fig).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    text = (out / "report.md").read_text()
    for needle in (
        "Table II",
        "Table III",
        "Supply",
        "Comparison",
        "Why absolute values differ",
        "net ankle work",
        "Autonomy per charge",
        "Passive fallback",
    ):
        assert needle in text
    comp = (out / "comparison.md").read_text()
    for key in PAPER:
        assert key in comp
    data = json.loads((out / "study.json").read_text())
    assert len(data["cases"]) == len(CASES) * len(STUDY_MOTORS)
    assert {r["figure"] for r in data["comparison"]} == set(PAPER)
    assert set(written) >= {f"{t}.md" for t in TABLES} | {f"{t}.csv" for t in TABLES} | set(FIGURES)
    with (out / "autonomy.csv").open() as fh:
        assert len(list(csv.reader(fh))) == 1 + 2 * 3  # every combination, with and without transfer
    with (out / "fallback.csv").open() as fh:
        assert len(list(csv.reader(fh))) == 1 + 3 * 2 * 2  # combination × winding × joint


def test_study_power_budget_per_combination(report):
    result, _, out = report
    data = {s["name"]: s for s in json.loads((out / "study.json").read_text())["supply"]}
    toggles = {name: s["lock_actuation"]["total_toggles"] for name, s in data.items()}
    assert toggles["SEA"] == 0 and toggles["FSS"] == 0 and toggles["LPS"] == 4  # engage + release per lock
    for s in result.supply:
        a = s.summary["autonomy"]
        assert a["with_transfer"]["strides"] == pytest.approx(a["usable_energy"] /
                                                              a["with_transfer"]["energy_per_stride"])
        assert s.fallback is not None
        assert data[s.name]["passive_fallback"]["shorted"]["knee_holds"] is not None
    # (the quick study's designs are arbitrary, e.g. K_p at its lower bound: the LPS-vs-SEA claim is tested on
    # fixed designs in test_fallback.py)
    for s_ in result.supply:
        for mode in (s_.fallback.open, s_.fallback.shorted):
            assert all(0.0 <= mode.joint(j).stance_support <= 1.0 for j in ("knee", "ankle"))


def test_study_settings_refuse_bad_input():
    with pytest.raises(OptimiseError, match="unknown motor 'EC99'"):
        StudySettings(motors=("EC99",))
    with pytest.raises(OptimiseError, match="workers"):
        StudySettings(workers=0)
    with pytest.raises(OptimiseError, match="unknown constraint"):
        StudySettings(relax_steps=({"torque": 2.0},))
    with pytest.raises(OptimiseError, match="power_weight"):
        StudySettings(power_weight=-1.0)
    with pytest.raises(OptimiseError, match="seeds must be an int in \\[1, 1000\\]"):
        StudySettings(seeds=0)
    with pytest.raises(OptimiseError, match="unknown limit set 'loose'"):
        StudySettings(compare_limits=("loose",))
    with pytest.raises(OptimiseError, match="it is in limit set 'strict'"):  # no set of this study holds it
        StudySettings(compare_limits=(), relax_steps=({"gearhead_speed": 2.0},))
    assert StudySettings().iterations == 100 and StudySettings().swarm_size == 40  # the paper's budget


def test_cli_study_quick_wires_settings_and_writes_the_report(report, tmp_path, monkeypatch, capsys):
    """``mjleg study --quick``: the CLI builds the quick settings and writes the report (the study itself is
    the module fixture's, so the suite runs the quick study once)."""
    import mjleg.study.runner as study

    result, _, _ = report
    seen = {}

    def fake_run_studies(studies, *, on_study_case=None, **executor_store_and_fallback):
        (_, settings), = studies  # --quick runs no sensitivity
        seen["settings"] = settings
        return [result]

    monkeypatch.setattr(study, "run_studies", fake_run_studies)
    argv = [
        "study",
        "--quick",
        "--motor",
        "EC30-4p",
        "--motor",
        "EC22-4p",
        "--motor",
        "BP3274-4p",
        "--seed",
        "3",
        "--workers",
        "2",
        "--no-progress",
        "--out",
        str(tmp_path / "r"),
    ]
    assert main(argv) == 0
    assert seen["settings"] == quick_settings(seed=3, workers=2, motors=tuple(MOTORS))
    assert "report written to" in capsys.readouterr().out
    assert all((tmp_path / "r" / f).exists() for f in FIGURES)
    assert main(["study", "--quick", "--motor", "EC99", "--out", str(tmp_path / "x")]) == 2
    assert "unknown motor 'EC99'" in capsys.readouterr().err
    # --relax applies to every step; a factor the step also relaxes multiplies it.
    assert main([*argv, "--relax", "gearhead_speed=2", "--relax", "rms_torque=1.1"]) == 0
    steps = seen["settings"].relax_steps
    assert steps == ({"gearhead_speed": 2.0, "rms_torque": 1.1},
                     {"gearhead_speed": 2.0, "rms_torque": 1.1 * 1.4})
    assert main(["study", "--quick", "--relax", "bogus=2", "--out", str(tmp_path / "y")]) == 2
    assert "unknown constraint 'bogus'" in capsys.readouterr().err


def test_seeds_give_best_spread_and_winning_seed(report):
    result, _, out = report
    main_set = result.summaries["paper"]
    assert len(main_set) == len(CASES) * len(STUDY_MOTORS)
    for cs in main_set:
        assert [r.seed for r in cs.runs] == [0, 1] and all(r.limits == "paper" for r in cs.runs)
        assert cs.best.result.cost == min(r.result.cost for r in cs.runs)
        assert cs.best is result.case(cs.joint, cs.config, cs.motor)
        for metric in ("objective", "electrical_energy"):
            lo, med, hi = cs.spread(metric)
            assert lo <= med <= hi
        for r in cs.runs:  # one convergence figure per optimisation, in [0, 1]
            assert 0.0 <= r.result.convergence <= 1.0
    data = json.loads((out / "study.json").read_text())
    first = data["summaries"]["paper"][0]
    assert first["seeds"] == [0, 1] and first["best_seed"] in (0, 1)
    assert set(first["spread"]["objective"]) == {"min", "median", "max"}
    assert {"relative_improvement", "window_fraction"} <= set(data["cases"][0]["result"]["convergence"])
    assert data["cases"][0]["result"]["limits"] == "paper"
    assert data["limits"] == "paper" and data["compare_limits"] == ["strict"]


def test_strict_is_reported_side_by_side_and_reoptimised_only_where_needed(report):
    result, _, out = report
    assert list(result.summaries) == ["paper", "strict"]
    for paper, strict in zip(result.summaries["paper"], result.summaries["strict"], strict=True):
        assert (paper.joint, paper.config, paper.motor) == (strict.joint, strict.config, strict.motor)
        assert [c.name for c in strict.verdict.checks] == list(LIMIT_SETS["strict"])
        if strict.reused:  # not re-optimised: the paper optimum satisfies strict, or paper was not met
            assert strict.best is paper.best
            assert strict.verdict.feasible or not paper.verdict.feasible
        else:
            assert paper.verdict.feasible and not paper.best.result.problem.limits == "strict"
            assert all(r.limits == "strict" for r in strict.runs)
            # strict starts at the relaxation step paper was first met at (earlier steps cannot be met)
            first = min(len(r.attempts) for r in paper.runs) - 1
            assert all(r.attempts[0][0] == result.settings.relax_steps[first] for r in strict.runs)
    n = len(CASES) * len(STUDY_MOTORS) * 2
    assert result.tasks_run == n + 2 * sum(not s.reused for s in result.summaries["strict"])
    table = (out / "feasibility.md").read_text()
    assert "paper: verdict" in table and "strict: verdict" in table and "binding limit" in table


def test_comparison_uses_feasible_designs_only_and_states_the_knee_energy_flow(report):
    result, _, _ = report
    rows = {r["figure"]: r for r in comparison(result)}
    for r in rows.values():
        if not r["feasible_designs_only"]:
            assert math.isnan(r["our_change"]) and "not compared" in r["note"]
    knee = rows["knee_harvest_lps_vs_sea"]
    assert "harvested" not in knee["unit"] and "returned to the supply" in knee["unit"]
    assert "knee SEA+FSS " in knee["note"] and ("returns" in knee["note"] or "draws" in knee["note"])


def test_a_looser_compared_set_is_always_reoptimised():
    """Under strict, compared with paper: a strict optimum is paper-feasible but need not be paper-optimal, so
    every case runs again under paper (nothing is reused)."""
    settings = quick_settings(swarm_size=2, iterations=1, motors=("EC30-4p",), relax_steps=({},),
                              limits="strict", compare_limits=("paper",), workers=1)
    result = run_study(default_gait(), settings=settings)
    assert list(result.summaries) == ["strict", "paper"]
    assert not any(cs.reused for cs in result.summaries["paper"])
    assert all(r.limits == "paper" for cs in result.summaries["paper"] for r in cs.runs)
    assert result.tasks_run == 2 * len(CASES)


def test_studies_run_as_one_batch_give_each_studys_own_results():
    """run_studies puts several studies' optimisations into one batch of tasks (the sensitivity's variants):
    each study's cases, compared-set follow-ups and supply equal those of the study run alone, and two studies
    with the same inputs run once and share their result (their tasks would share keys)."""
    import dataclasses

    from mjleg.study.runner import run_studies

    base = quick_settings(swarm_size=3, iterations=2, motors=("EC30-4p",), relax_steps=({},), workers=2)
    other = dataclasses.replace(base, energy_weight=0.5, compare_limits=())
    together = run_studies([(default_gait(), base), (default_gait(), other)], fallback=False)
    for settings, batched in zip((base, other), together, strict=True):
        alone = run_study(default_gait(), settings=settings, fallback=False)
        assert list(batched.summaries) == list(alone.summaries)
        for name in alone.summaries:
            for a, b in zip(alone.summaries[name], batched.summaries[name], strict=True):
                assert (a.joint, a.config, a.motor, a.reused) == (b.joint, b.config, b.motor, b.reused)
                assert [r.result.cost for r in a.runs] == [r.result.cost for r in b.runs]
        assert batched.tasks_run == alone.tasks_run
        assert [s.summary["energy"]["total_electrical_energy"] for s in batched.supply] == \
            [s.summary["energy"]["total_electrical_energy"] for s in alone.supply]
    assert list(together[0].summaries) == ["paper", "strict"] and list(together[1].summaries) == ["paper"]
    seen: list[int] = []
    twice = run_studies([(default_gait(), base), (default_gait(), base)],
                        on_study_case=lambda study, case, done, total: seen.append(study))
    assert twice[0] is twice[1] and set(seen) == {0}
    assert len(seen) == twice[0].tasks_run


def test_figure_peaks_equal_the_tables_peaks(report):
    """Fig. 8/9 draw the 10 ms running mean the tables use: the peaks drawn are the tables' peaks."""
    from mjleg.study.figures import joint_figure_series
    from mjleg.study.report import comparison
    from mjleg.study.runner import FIGURE_MOTOR

    result, _, _ = report
    for joint, config, _ in CASES:
        s = joint_figure_series(result, joint, config, FIGURE_MOTOR)
        metrics = result.case(joint, config, FIGURE_MOTOR).result.metrics
        assert s.peak_electrical_power == pytest.approx(metrics["peak_electrical_power"], rel=1e-9)
        assert s.window_s == pytest.approx(0.01, abs=result.settings.timestep)
        assert s.peak_electrical_power <= metrics["peak_electrical_power_raw"] + 1e-9
    rows = {r["figure"]: r for r in comparison(result)}
    ankle_lps = joint_figure_series(result, "ankle", "lps", FIGURE_MOTOR)
    assert ankle_lps.peak_reflected_torque == pytest.approx(rows["ankle_peak_torque_lps_vs_sea"]["our_value"])
    knee_sea = joint_figure_series(result, "knee", "sea", FIGURE_MOTOR)
    ref = rows["knee_peak_torque_lps_vs_sea"]["our_reference"]
    assert knee_sea.peak_reflected_torque == pytest.approx(ref)


def test_figures_are_print_resolution_with_one_colour_per_configuration(report):
    from PIL import Image

    from mjleg.study.figures import CONFIG_COLORS, DPI

    _, _, out = report
    assert DPI >= 200
    for fig in FIGURES:
        with Image.open(out / fig) as im:
            dpi = im.info.get("dpi", (0, 0))
            assert round(dpi[0]) >= 200, fig
    assert len(set(CONFIG_COLORS.values())) == len(CONFIG_COLORS)  # no colour means two configurations


def test_fig10_shows_the_current_flows_of_the_supply(report):
    """Battery, boost-converter and bus currents close Kirchhoff's law at the bus (eq. 26) per combination."""
    result, _, _ = report
    for s in result.supply:
        i_bus = s.bus_current["with_transfer"]
        assert i_bus.shape == s.battery_current["with_transfer"].shape
        rms = float(np.sqrt(np.mean(s.battery_current["with_transfer"] ** 2)))
        assert rms == pytest.approx(s.summary["supply"]["with_transfer"]["battery_rms_current"], rel=0.02)


def test_quick_report_explains_identical_designs_across_motors(report):
    from mjleg.study.report import identical_designs_note

    result, _, out = report
    same = [
        (j, c) for j, c, _ in CASES
        if len({str(result.case(j, c, m).result.design.joint(j).to_dict() | {"motor": None})
                for m in STUDY_MOTORS}) == 1
    ]
    note = identical_designs_note(result)
    assert bool(note) == bool(same)
    for joint, _ in same:
        assert joint in note and "seeded swarm" in note
    if note:
        assert note in (out / "report.md").read_text()


def test_a_depleted_capacitor_is_not_compared_nor_drawn_as_a_number(report, tmp_path):
    """If a combination's capacitor ran empty, its with-transfer figures are null: the comparison says it
    did not compare them and the report and figures are still written (no TypeError, no invented bar)."""
    import copy
    import dataclasses

    result, _, _ = report
    lps = next(s for s in result.supply if s.name == "LPS")
    summary = copy.deepcopy(lps.summary)
    mode = summary["supply"]["with_transfer"]
    for key in ("battery_energy", "battery_rms_current", "battery_peak_current", "capacitor_min_voltage",
                "capacitor_max_voltage", "bus_energy"):
        mode[key] = None
    mode.update(depleted=True, depleted_stride=2, depleted_time=0.5, converged=False)
    for key in summary["autonomy"]["with_transfer"]:
        if key != "transfer":
            summary["autonomy"]["with_transfer"][key] = None
    nan = np.full_like(lps.battery_current["with_transfer"], np.nan)
    depleted = dataclasses.replace(lps, summary=summary,
                                   battery_current={**lps.battery_current, "with_transfer": nan},
                                   bus_current={**lps.bus_current, "with_transfer": nan})
    broken = dataclasses.replace(result, supply=tuple(depleted if s is lps else s for s in result.supply))
    rows = {r["figure"]: r for r in comparison(broken)}
    row = rows["battery_rms_current_lps_vs_sea"]
    assert math.isnan(row["our_change"]) and "not computed" in row["note"]
    write_report(broken, tmp_path)
    supply_md = (tmp_path / "report.md").read_text()
    assert "LPS" in supply_md


def test_every_comparison_row_has_a_verdict_and_the_report_says_where_and_why(report):
    _, _, out = report
    data = json.loads((out / "study.json").read_text())
    rows = data["comparison"]
    assert {r["figure"] for r in rows} == set(PAPER)
    for r in rows:
        assert r["verdict"] in ("reproduced", "explained", "differs")
        assert isinstance(r["cause"], str) and r["evidence"]
        assert "same_sign" not in r
    text = (out / "report.md").read_text()
    assert text.splitlines()[2].startswith("**Smoke test (`--quick`)**")  # right under the title
    assert "## Where mjleg differs from the paper, and why" in text
    assert "What the paper leaves open" in text and "same sign" not in text
    assert data["settings"]["motor_data"] == "table1"
    assert data["sensitivity"] is None
