"""Terminal conveniences: --version, help texts, --csv, --strides, compare, plot, the example design."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

from mjleg import __version__
from mjleg.cli import build_parser, main

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "design.toml"


def _help(*argv: str) -> str:
    parser = build_parser()
    with pytest.raises(SystemExit):
        parser.parse_args([*argv, "--help"])
    return ""


def test_version_names_mjleg_and_its_libraries(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"mjleg {__version__}") and "mujoco" in out


def test_help_says_gait_columns_and_angle_units(capsys):
    _help("replay")
    text = " ".join(capsys.readouterr().out.split())
    for column in ("time_s", "percent_stride", "knee_flexion_deg", "ankle_dorsiflexion_deg", "hip_x_m"):
        assert column in text
    assert "angles rad, not degrees" in text
    _help("optimize")
    assert "angles rad, not degrees" in " ".join(capsys.readouterr().out.split())


def test_replay_explains_its_abbreviations(capsys):
    assert main(["replay", "--timestep", "0.002"]) == 0
    out = capsys.readouterr().out
    legend = out.split("Abbreviations:")[1]
    for abbreviation in ("gamma k/a", "u_ft", "G_cap", "eta_g", "T_w", "drift", "E_batt", "eta_s"):
        assert abbreviation in out.split("Abbreviations:")[0]  # used in the tables ...
        assert abbreviation in legend  # ... and explained under them


def test_replay_csv_has_one_row_per_sample_and_units_in_the_header(tmp_path, capsys):
    from mjleg.sim.trace import StrideTrace

    path, npz = tmp_path / "stride.csv", tmp_path / "stride.npz"
    assert main(["replay", "--timestep", "0.002", "--csv", str(path), "--out", str(npz)]) == 0
    rows = list(csv.reader(io.StringIO(path.read_text())))
    header, body = rows[0], rows[1:]
    trace = StrideTrace.load(npz)
    assert len(body) == trace.time.size
    assert header[:2] == ["time_s", "percent_stride"] and "knee_angle_deg" in header
    units = ("_s", "_deg", "_rad_s", "_Nm", "_code", "_contact", "percent_stride", "_A", "_V", "_W", "_C")
    assert all(h.endswith(units) for h in header), [h for h in header if not h.endswith(units)]
    col = {h: i for i, h in enumerate(header)}
    np.testing.assert_allclose([float(r[col["ankle_angle_deg"]]) for r in body],
                               np.degrees(trace.ankle.angle), rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose([float(r[col["time_s"]]) for r in body], trace.time, rtol=1e-8, atol=1e-12)


def test_strides_must_be_a_whole_number_at_least_one(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["replay", "--strides", "0"])
    assert exc.value.code == 2
    assert "--strides" in capsys.readouterr().err


def test_example_design_is_the_built_in_design():
    from mjleg.params import default_design, load_design

    assert load_design(EXAMPLE) == default_design()


def test_compare_two_designs_lists_the_differences(tmp_path, capsys):
    other = tmp_path / "b.toml"
    from mjleg.params import load_design

    ankle = load_design(EXAMPLE).ankle
    other.write_text(f"[ankle]\nreduction = {ankle.reduction - 50.0!r}\nengagement_angle = -0.2\n")
    assert main(["compare", str(EXAMPLE), str(other)]) == 0
    out = capsys.readouterr().out
    lines = {line.split()[0]: line for line in out.splitlines() if line.strip()}
    assert "-50" in lines["ankle.reduction"]
    assert f"{-50.0 / ankle.reduction * 100:.1f} %" in lines["ankle.reduction"]
    assert f"{math.degrees(-0.2 - ankle.engagement_angle):+.1f}°" in lines["ankle.engagement_angle"]
    assert "knee.reduction" not in lines  # unchanged parameters are left out without --all
    assert main(["compare", str(EXAMPLE), str(EXAMPLE)]) == 0
    assert "identical" in capsys.readouterr().out


def test_compare_two_result_files_compares_their_metrics(tmp_path, capsys):
    from mjleg.params import default_design

    design = default_design().to_dict()
    for name, energy in (("a", 10.0), ("b", 12.5)):
        (tmp_path / f"{name}.json").write_text(json.dumps(
            {"joint": "ankle", "design": design, "metrics": {"electrical_energy": energy}}))
    assert main(["compare", str(tmp_path / "a.json"), str(tmp_path / "b.json")]) == 0
    out = capsys.readouterr().out
    (row,) = [line for line in out.splitlines() if line.startswith("ankle.electrical_energy")]
    assert "+2.5" in row and "+25.0 %" in row and " J " in row
    assert main(["compare", str(tmp_path / "a.json"), str(tmp_path / "missing.json")]) == 2


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_compare_simulate_marks_figures_outside_the_models_validity(capsys):
    """B's knee runs away thermally and empties the capacitor: its figures are marked, never differenced,
    the uncomputed battery energy says so, and the flags are listed with their cause."""
    depleting = Path(__file__).parent / "depleting_design.toml"
    assert main(["compare", str(EXAMPLE), str(depleting), "--simulate", "--timestep", "0.002"]) == 0
    out = capsys.readouterr().out.split("replayed on the gait:")[1]
    rows = {line.split("  ")[0].strip(): line for line in out.splitlines() if line.strip()}
    assert "not computed !" in rows["battery energy (transfer)"]
    knee = rows["knee E_elec"].split()
    assert knee[-2:] == ["!", "-"]  # B's figure marked, no difference taken from it
    listed = out.split("OUTSIDE THE MODEL'S VALIDITY")[1]
    assert "B: supply with transfer capacitor_depleted" in listed and "B: knee winding_temperature" in listed


def test_plot_writes_a_png_of_the_stride(tmp_path, capsys):
    from PIL import Image

    out = tmp_path / "stride.png"
    assert main(["plot", "--timestep", "0.002", "--out", str(out), "--dpi", "60"]) == 0
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size[0] > 500
    assert not list(tmp_path.glob(".*.tmp"))
