"""One time base, stated: a gait file's period, where it came from, and files that hold no single stride."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from winter import table_text

from mjleg.cli import main
from mjleg.errors import GaitError
from mjleg.sim.gait import PAPER_PERIOD_S, default_gait, load_gait

HEADER, *ROWS = list(csv.reader(io.StringIO(table_text())))
TIME = HEADER.index("time_s")


def _file(path, columns, *, meta="# subject_mass_kg = 56.7\n", time_scale=1.0, rows=None):
    rows = ROWS if rows is None else rows
    idx = [HEADER.index(c) for c in columns]
    buf = io.StringIO()
    buf.write(meta)
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        cells = [r[i] for i in idx]
        if "time_s" in columns:
            k = columns.index("time_s")
            cells[k] = f"{float(cells[k]) * time_scale:.6g}"
        w.writerow(cells)
    path.write_text(buf.getvalue(), encoding="utf-8")
    return path


ALL = [c for c in HEADER if c != "percent_stride"]


def test_the_embedded_gait_is_the_papers_1_06_s_and_says_why():
    g = default_gait()
    assert g.period == pytest.approx(PAPER_PERIOD_S)
    assert "period_s" in g.period_source and g.file_span_s == pytest.approx(0.987)


def test_a_time_file_runs_at_its_own_span(tmp_path):
    g = load_gait(_file(tmp_path / "s.csv", ALL, time_scale=2.0 / 0.987))
    assert g.period == pytest.approx(2.0, rel=1e-4) and g.period_source == "the file's time_s span"


def test_replay_of_a_2_s_file_runs_at_2_s(tmp_path, capsys):
    path = _file(tmp_path / "s.csv", ALL, time_scale=2.0 / 0.987)
    js = tmp_path / "r.json"
    assert main(["replay", "--gait", str(path), "--no-fallback", "--json", str(js)]) == 0
    out = capsys.readouterr().out
    summary = json.loads(js.read_text())
    assert summary["period_s"] == pytest.approx(2.0, rel=1e-4)
    assert summary["gait"]["period_source"] == "the file's time_s span"
    assert "stride period 2.000 s (the file's time_s span)" in out


@pytest.mark.parametrize("scale", [10.0 / 0.987, 0.1 / 0.987])
def test_a_span_that_is_no_stride_is_refused_naming_the_flag(tmp_path, scale, capsys):
    path = _file(tmp_path / "s.csv", ALL, time_scale=scale)
    with pytest.raises(GaitError, match=r"spans .* s, but a stride lasts 0.4 to 3 s: give the stride's "
                                        r"period with --period"):
        load_gait(path)
    assert main(["replay", "--gait", str(path), "--no-fallback"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--period" in err
    assert load_gait(path, period_s=1.1).period == pytest.approx(1.1)  # an explicit period rescales it


def test_a_percent_file_says_its_period_is_assumed(tmp_path):
    cols = [c for c in HEADER if c != "time_s"]
    g = load_gait(_file(tmp_path / "p.csv", cols))
    assert g.period == pytest.approx(PAPER_PERIOD_S) and g.period_source.startswith("assumed")
    g = load_gait(_file(tmp_path / "q.csv", cols, meta="# subject_mass_kg = 56.7\n# period_s = 1.2\n"))
    assert g.period == pytest.approx(1.2) and "header" in g.period_source


def test_one_and_a_half_strides_in_one_file_are_refused(tmp_path):
    span = float(ROWS[-1][TIME])
    half = [list(r) for r in ROWS[1: len(ROWS) // 2 + 1]]
    for r in half:
        r[TIME] = f"{float(r[TIME]) + span:.6g}"
    path = _file(tmp_path / "one-and-a-half.csv", ALL, rows=[*ROWS, *half])
    with pytest.raises(GaitError, match=r"repeat after 6\d % of the file: it seems to hold 1.5 strides"):
        load_gait(path)


def test_two_strides_in_one_file_are_refused(tmp_path):
    span = float(ROWS[-1][TIME])
    second = [list(r) for r in ROWS[1:]]
    for r in second:
        r[TIME] = f"{float(r[TIME]) + span:.6g}"
    path = _file(tmp_path / "two.csv", ALL, rows=[*ROWS, *second])
    with pytest.raises(GaitError, match=r"repeat after 50 % of the file: it seems to hold 2.0 strides"):
        load_gait(path)
    pct = [c for c in HEADER if c != "time_s"]
    doubled = [list(r) for r in ROWS] + [[*r] for r in ROWS[1:]]
    k = pct.index("percent_stride")
    rows = [[r[HEADER.index(c)] for c in pct] for r in doubled]
    for r in rows[len(ROWS):]:
        r[k] = f"{float(r[k]) + 100.0:.6g}"
    path = tmp_path / "pct.csv"
    text = ",".join(pct) + "\n" + "\n".join(",".join(r) for r in rows)
    path.write_text("# subject_mass_kg = 56.7\n" + text)
    with pytest.raises(GaitError, match=r"'percent_stride' reaches 200 % .*more than one stride"):
        load_gait(path)


def test_a_gap_in_time_is_refused_naming_the_rows(tmp_path):
    rows = ROWS[:20] + ROWS[40:]  # 28 % of the stride missing
    path = _file(tmp_path / "gap.csv", ALL, rows=rows)
    # the first kept row is on line 3 (metadata line, header), so rows[19] is line 22 and rows[20] line 23
    with pytest.raises(GaitError, match=r"jumps from .* \(row 22\) to .* \(row 23\), 21.4 times the median"):
        load_gait(path)


def test_the_single_stride_test_passes_every_real_stride():
    """Winter's knee and ankle angles each do not repeat within the stride (and a file without a time column
    error is not what refuses them)."""
    g = default_gait()
    assert g.joints == ("knee", "ankle")


# ----------------------------------------------------------------------------- generated gait files, by CLI
_COLUMN_CHOICES = [c for c in HEADER if c not in ("time_s", "percent_stride")]


@st.composite
def gait_files(draw):
    """A gait file from Winter's stride: a column subset, a time span, a moment scaling, maybe a gap."""
    time_col = draw(st.sampled_from(["time_s", "percent_stride"]))
    keep = draw(st.lists(st.sampled_from(_COLUMN_CHOICES), min_size=0, max_size=12, unique=True))
    span = draw(st.sampled_from([0.05, 0.5, 0.987, 1.7, 2.9, 5.0]))
    scale = draw(st.sampled_from([0.0, 1e-3, 1.0, 3.0]))
    gap = draw(st.none() | st.integers(min_value=2, max_value=40))
    toe_off = draw(st.booleans())
    columns = [time_col, *[c for c in HEADER if c in keep]]
    rows = [list(r) for r in ROWS]
    if gap is not None:
        rows = rows[:gap] + rows[gap + draw(st.integers(min_value=1, max_value=20)):]
    lines = ["# subject_mass_kg = 56.7"] + (["# toe_off_percent = 60.9"] if toe_off else [])
    lines.append(",".join(columns))
    for r in rows:
        cells = []
        for c in columns:
            v = r[HEADER.index(c)]
            if c == "time_s" and v:
                v = f"{float(v) * span / 0.987:.6g}"
            elif c.endswith("_moment_Nm") and v:
                v = f"{float(v) * scale:.6g}"
            cells.append(v)
        lines.append(",".join(cells))
    return "\n".join(lines) + "\n"


def _check_cli(code: int, err: str) -> None:
    assert code in (0, 2), err
    assert "Traceback" not in err and "internal error" not in err
    if code == 2:
        errors = [line for line in err.splitlines() if line.startswith("mjleg: error")]
        assert len(errors) == 1 and len(errors[0]) < 600, err


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=gait_files())
def test_gait_check_on_generated_files_refuses_cleanly_or_accepts(tmp_path, capsys, text):
    path = tmp_path / "g.csv"
    path.write_text(text, encoding="utf-8")
    code = main(["gait", "check", str(path)])
    _check_cli(code, capsys.readouterr().err)


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=gait_files())
def test_replay_on_generated_files_refuses_cleanly_or_reports(tmp_path, capsys, text):
    path = tmp_path / "g.csv"
    path.write_text(text, encoding="utf-8")
    js = tmp_path / "r.json"
    js.unlink(missing_ok=True)
    code = main(["replay", "--gait", str(path), "--no-fallback", "--json", str(js)])
    _check_cli(code, capsys.readouterr().err)
    if code == 0:
        summary = json.loads(js.read_text(), parse_constant=lambda name: pytest.fail(f"{name} in the JSON"))
        assert np.isfinite(summary["period_s"]) and summary["gait"]["period_source"]
    else:
        assert not js.exists()
