"""What users read: flags taken as typed, numbers as an engineer writes them, a CSV with the electrical
series, messages that name the flag the user gave."""

from __future__ import annotations

import csv
import json
import re

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mjleg.cli import build_parser, main
from mjleg.electrical.feasibility import _excess
from mjleg.study.comparison import signed_percent


def test_no_abbreviation_of_a_long_option_is_taken(capsys):
    for argv in (["replay", "--motor", "EC22-4p", "--no-fallback"], ["replay", "--no-fall"]):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2
        assert "unrecognized arguments: --" in capsys.readouterr().err


def test_every_help_is_plain_text_and_names_only_its_own_flags():
    parser = build_parser()
    assert "``" not in parser.format_help()
    commands = parser._subparsers._group_actions[0].choices  # noqa: SLF001 - argparse's own
    for name, sub in commands.items():
        text = sub.format_help()
        assert "``" not in text, name
        own = {o for a in sub._actions for o in a.option_strings}  # noqa: SLF001
        if "--config" not in own and name not in ("config", "gait"):  # those two: per action
            assert "--config" not in text, name


@pytest.mark.parametrize(("excess", "text"), [(0.0026, "0.0026"), (0.26, "0.26"), (0.51, "1"), (6.3, "6"),
                                              (49.0, "49")])
def test_an_excess_never_prints_as_zero(excess, text):
    assert _excess(excess) == text


def test_the_replay_excess_and_the_csv(tmp_path, capsys):
    out = tmp_path / "t.csv"
    assert main(["replay", "--set", "ankle.series_stiffness=800", "--no-fallback", "--csv", str(out)]) == 0
    printed = capsys.readouterr().out
    line = next(x for x in printed.splitlines() if "ankle verdict" in x)
    assert "+0 %" not in line and re.search(r"rms_torque \+0\.\d+ %", line), line
    assert "(limit 1 -)" not in printed and " - (" not in printed
    rows = list(csv.reader(out.open()))
    header = rows[0]
    for joint in ("knee", "ankle"):
        for column in ("motor_current_A", "motor_voltage_V", "electrical_power_W"):
            assert f"{joint}_{column}" in header
    assert not any(cell == "-0" or cell.startswith("-0e") for row in rows[1:] for cell in row)
    assert all(len(r) == len(header) for r in rows)


def test_a_refused_flag_value_names_the_flag(capsys):
    assert main(["replay", "--data-mass", "5", "--no-fallback"]) == 2
    err = capsys.readouterr().err
    assert "--data-mass 5" in err and "data_mass_kg" not in err


def test_an_optimum_of_another_problem_is_refused_on_a_front(tmp_path, capsys):
    opt = tmp_path / "o.json"
    assert main(["optimize", "--joint", "ankle", "--actuator", "lps", "--swarm", "4", "--iterations", "1",
                 "--workers", "1", "--no-progress", "--out", str(opt)]) in (0, 1)
    capsys.readouterr()
    assert main(["pareto", "--joint", "ankle", "--actuator", "lps", "--population", "4", "--generations", "1",
                 "--workers", "1", "--no-progress", "--optimum", str(opt), "--relax", "rms_torque=1.2",
                 "--out", str(tmp_path / "p")]) == 2
    assert "computed for another problem: relax" in capsys.readouterr().err
    assert json.loads(opt.read_text())["relax"] == {}


def test_a_pareto_plot_shows_the_front_and_the_optimum_not_every_design():
    import numpy as np

    from mjleg.motors import paper_name
    from mjleg.optimise.pareto import _front_view

    front = np.array([[-5.0, 86.0], [-4.0, 89.0], [-3.5, 92.0]])
    (x0, x1), (y0, y1) = _front_view(front, {"electrical_energy": -4.5, "peak_electrical_power": 95.0})
    assert x0 < -5.0 and x1 > -3.5 and y0 < 86.0 and 95.0 < y1 < 120.0  # not the 0-350 W of every design
    assert _front_view(np.zeros((0, 2)), None) is None
    assert paper_name("FH3274_BP4") == "BP3274-4p" and paper_name("EC30_4p") == "EC30-4p"


def test_an_optimum_of_the_same_problem_is_accepted_whatever_the_order_of_its_relaxations():
    from mjleg.cli.pareto import _check_same_problem
    from mjleg.optimise.objective import make_problem

    problem = make_problem("ankle", "lps", relax={"rms_torque": 1.2, "voltage": 1.1})
    same = {"joint": "ankle", "config": "lps", "motor": "EC30_4p", "limits": "paper",
            "relax": {"voltage": 1.1, "rms_torque": 1.2}}
    _check_same_problem("o.json", same, problem)  # no refusal
    with pytest.raises(Exception, match="relax"):
        _check_same_problem("o.json", {**same, "relax": {"voltage": 1.1}}, problem)


@given(st.floats(min_value=-10.0, max_value=10.0, allow_nan=False))
def test_a_change_prints_with_its_sign_and_never_as_zero_unless_it_is(fraction):
    text = signed_percent(fraction)
    number = float(text.removesuffix(" %"))
    if fraction == 0.0:
        assert text == "0 %"
        return
    assert number != 0.0 and text[0] == ("+" if fraction > 0 else "-"), text
    assert abs(number - 100 * fraction) <= max(0.5, 0.5 * abs(100 * fraction)), text


def test_the_studys_tables_print_no_signed_zero():
    from pathlib import Path

    docs = Path(__file__).resolve().parents[1] / "docs"
    for page in [*(docs / "study").glob("*.md"), docs / "paper.md"]:
        assert not re.search(r"(?<![\d.])[-+]0 (%|points)", page.read_text(encoding="utf-8")), page
