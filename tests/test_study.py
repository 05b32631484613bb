"""Tests of the paper's study (mjleg.search.study) in its quick mode, and of ``mjleg study``."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from mjleg.cli import main
from mjleg.errors import OptimiseError
from mjleg.search.study import CASES, MOTORS, PAPER, StudySettings, quick_settings, run_study
from mjleg.search.study_report import FIGURES, TABLES, write_report
from mjleg.sim.gait import default_gait


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    result = run_study(default_gait(), settings=quick_settings())
    out = tmp_path_factory.mktemp("study")
    return result, write_report(result, out), out


def test_quick_study_runs_every_optimisation_and_supply_combination(report):
    result, _, _ = report
    assert {(c.joint, c.config, c.motor) for c in result.cases} == {
        (j, c, m) for j, c, _ in CASES for m in MOTORS
    }
    assert [s.name for s in result.supply] == ["SEA", "FSS", "LPS"]
    for c in result.cases:
        assert c.result.trace is not None
        assert c.attempts[0][0] == {}  # the nominal limits are always tried first
        assert c.attempts[-1][1] == c.result.feasible
        assert len(c.attempts) == 1 or not c.attempts[0][1]  # relaxed only when the previous step failed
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
        assert len(list(csv.reader(fh))) == 1 + 3 * len(MOTORS)
    with (out / "table3_knee.csv").open() as fh:
        assert len(list(csv.reader(fh))) == 1 + 2 * len(MOTORS)
    for fig in FIGURES:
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
    ):
        assert needle in text
    comp = (out / "comparison.md").read_text()
    for key in PAPER:
        assert key in comp
    data = json.loads((out / "study.json").read_text())
    assert len(data["cases"]) == len(CASES) * len(MOTORS)
    assert {r["figure"] for r in data["comparison"]} == set(PAPER)
    assert set(written) >= {f"{t}.md" for t in TABLES} | {f"{t}.csv" for t in TABLES} | set(FIGURES)


def test_study_settings_refuse_bad_input():
    with pytest.raises(OptimiseError, match="unknown motor 'EC99'"):
        StudySettings(motors=("EC99",))
    with pytest.raises(OptimiseError, match="workers"):
        StudySettings(workers=0)
    with pytest.raises(OptimiseError, match="unknown constraint"):
        StudySettings(relax_steps=({"torque": 2.0},))
    with pytest.raises(OptimiseError, match="power_weight"):
        StudySettings(power_weight=-1.0)


def test_cli_study_quick_wires_settings_and_writes_the_report(report, tmp_path, monkeypatch, capsys):
    """``mjleg study --quick``: the CLI builds the quick settings and writes the report (the study itself is
    the module fixture's, so the suite runs the quick study once)."""
    import mjleg.search.study as study

    result, _, _ = report
    seen = {}

    def fake_run_study(gait, *, settings, on_case=None):
        seen["settings"] = settings
        return result

    monkeypatch.setattr(study, "run_study", fake_run_study)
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
