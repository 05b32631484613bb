"""Published gait datasets (LocoHub Parquet, Camargo et al. 2021 folders) and the activity mix, on fixtures in
the published layouts made from the embedded Winter (2009) stride (tests/dataset_fixtures.py): the readers
reproduce the stride exactly (signs, units, mass, period, stance), replay gives the reference energies, a
mix's day is the share-weighted sum of its activities, and every malformed input is refused in one line
naming the file and the column or key."""

from __future__ import annotations

import json
import math
from pathlib import Path

import jsonschema
import numpy as np
import pytest

pytest.importorskip("pyarrow")
pytest.importorskip("matio")

import dataset_fixtures as fx  # noqa: E402

from mjleg.cli import main  # noqa: E402
from mjleg.datasets import open_gait_source  # noqa: E402
from mjleg.datasets.mix import load_mix  # noqa: E402
from mjleg.errors import GaitError  # noqa: E402
from mjleg.sim.gait import read_table  # noqa: E402

SCHEMA = json.loads((Path(__file__).resolve().parents[1] / "docs" / "reference" / "replay.schema.json")
                    .read_text(encoding="utf-8"))
TWO = (("level_walking", "GT21_AB06", 70.0, 3, 1.0), ("stair_ascent", "GT21_AB07", 82.5, 2, 1.4))


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("datasets")
    fx.write_reference_csv(d / "reference.csv")
    fx.write_locohub(d / "current.parquet", TWO, wobble=0.02)
    fx.write_locohub(d / "earlier.parquet", TWO, spelling="earlier")
    fx.write_camargo(d / "camargo", "AB06", 70.0)
    return d


def _replay(tmp: Path, *argv: str) -> dict:
    out = tmp / f"r{len(list(tmp.glob('r*.json')))}.json"
    assert main(["replay", *argv, "--no-fallback", "--json", str(out)]) == 0
    return json.loads(out.read_text())


def _energies(summary: dict) -> dict[str, float]:
    e = summary["electrical"]["energy"]
    keys = ("electrical_energy", "mechanical_energy")
    return {f"{j}.{k}": e[j][k] for j in ("knee", "ankle") for k in keys}


def test_the_readers_give_the_reference_stride_in_mjlegs_signs_and_units(data):
    _, header, reference, meta = read_table(data / "reference.csv")
    sources = [f"{data / 'current.parquet'}#task=level_walking",
               f"{data / 'earlier.parquet'}#task=level_walking",
               f"{data / 'camargo' / 'AB06'}#mode=levelground"]
    for source in sources:
        table = open_gait_source(source)
        assert list(table.header) == header
        np.testing.assert_allclose(table.data, reference, rtol=0, atol=1e-12)
        assert float(table.meta["period_s"]) == pytest.approx(fx.PERIOD_S, rel=1e-12)
        assert float(table.meta["toe_off_percent"]) == pytest.approx(float(meta["toe_off_percent"]), abs=1e-9)
        assert table.origin.cycles == 3
    # the three wobbled cycles average to Winter's stride; one of them alone does not
    one = open_gait_source(f"{data / 'current.parquet'}#task=level_walking&step=1")
    assert one.origin.cycles == 1
    assert np.max(np.abs(one.data[:, 1] - reference[:, 1])) == pytest.approx(0.02, rel=1e-9)


def test_absolute_moments_are_divided_by_each_subjects_mass(data):
    current = open_gait_source(f"{data / 'current.parquet'}#task=stair_ascent")
    earlier = open_gait_source(f"{data / 'earlier.parquet'}#task=stair_ascent&subject=AB07")
    np.testing.assert_allclose(earlier.data, current.data, rtol=0, atol=1e-12)
    assert earlier.origin.subjects == ("GT21_AB07",) and earlier.origin.subject_masses_kg == (82.5,)
    _, _, reference, _ = read_table(data / "reference.csv")
    np.testing.assert_allclose(current.data[:, 2], 1.4 * reference[:, 2], rtol=1e-12)  # the stairs' x1.4


def test_replay_on_each_layout_gives_the_reference_energies_to_1e_6(data, tmp_path):
    reference = _energies(_replay(tmp_path, "--gait", str(data / "reference.csv")))
    for source in (f"{data / 'current.parquet'}#task=level_walking",
                   f"{data / 'camargo' / 'AB06'}#mode=levelground"):
        summary = _replay(tmp_path, "--gait", source)
        for key, value in _energies(summary).items():
            assert value == pytest.approx(reference[key], rel=1e-6), (source, key)
        assert summary["gait"]["dataset"]["cycles"] == 3
        jsonschema.validate(summary, SCHEMA)
    # against the embedded stride itself the 150-point resampling costs < 0.1 %
    winter = _energies(_replay(tmp_path))
    for key, value in reference.items():
        assert value == pytest.approx(winter[key], rel=1e-3), key


def test_a_result_made_from_a_dataset_replays(data, tmp_path):
    first = _replay(tmp_path, "--gait", f"{data / 'current.parquet'}#task=stair_ascent")
    again = _replay(tmp_path, str(sorted(tmp_path.glob("r*.json"))[0]))
    assert _energies(again) == pytest.approx(_energies(first), rel=1e-12)
    assert again["gait"]["source"].endswith("current.parquet#task=stair_ascent")
    assert again["input_sha256"]["gait"] == first["input_sha256"]["gait"]


def _refusal(capsys, source: str) -> str:
    assert main(["replay", "--gait", source, "--no-fallback"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    return err


@pytest.mark.parametrize(("change", "selector", "says"), [
    ("drop knee_flexion_moment_ipsi_Nm_kg", "task=level_walking", "'knee_flexion_moment_ipsi_Nm_kg'"),
    ("none", "task=stairs", "no task 'stairs'; the file holds ['level_walking', 'stair_ascent']"),
    ("none", "", "name a task with #task=..."),
    ("nan ankle_dorsiflexion_angle_ipsi_rad", "task=level_walking",
     "'ankle_dorsiflexion_angle_ipsi_rad' has a missing"),
    ("cut 10", "task=level_walking", "not a whole number of 150-point cycles"),
    ("text grf_vertical_ipsi_BW", "task=level_walking", "column 'grf_vertical_ipsi_BW' holds string"),
    ("degrees knee_flexion_angle_ipsi_rad", "task=level_walking", "'knee_flexion_angle_ipsi_rad' reaches"),
    ("none", "task=level_walking&subject=AB99", "no rows of task 'level_walking' with subject=AB99"),
    ("none", "task=level_walking&step", "selector item 'step' is not key=value"),
])
def test_a_malformed_locohub_file_is_refused_in_one_line_naming_the_column(tmp_path, capsys, change, selector,
                                                                           says):
    cols = fx.locohub_table(TWO)
    verb, _, column = change.partition(" ")
    if verb == "drop":
        del cols[column]
    elif verb == "nan":
        cols[column][200] = math.nan
    elif verb == "cut":
        cols = {k: v[10:] for k, v in cols.items()}
    elif verb == "text":
        cols[column] = [str(v) for v in cols[column]]
    elif verb == "degrees":
        cols[column] = [v * 180 / math.pi for v in cols[column]]
    path = fx.write_parquet(tmp_path / "bad.parquet", cols)
    err = _refusal(capsys, f"{path}#{selector}" if selector else str(path))
    assert str(path) in err and says in err


def test_absolute_moments_without_the_subjects_weight_are_refused(tmp_path, capsys):
    cols = fx.locohub_table(TWO, spelling="earlier")
    del cols["subject_metadata"]
    path = fx.write_parquet(tmp_path / "noweight.parquet", cols)
    assert "'subject_metadata' gives no weight_kg for subject 'GT21_AB06'" in _refusal(
        capsys, f"{path}#task=level_walking")


@pytest.mark.parametrize(("damage", "says"), [
    ("SubjectInfo.mat", "no SubjectInfo.mat"),
    ("AB06/10_09_18/levelground/gcRight/levelground_ccw_normal_01_01.mat", "gcRight"),
    ("column", "missing column 'ankle_angle_r_moment'"),
    ("mode", "no mode 'stair' (the subject folder holds ['levelground'])"),
])
def test_a_malformed_camargo_folder_is_refused_in_one_line(tmp_path, capsys, damage, says):
    import matio
    import pandas as pd

    subject = fx.write_camargo(tmp_path, "AB06", 70.0)
    selector = "mode=levelground"
    if damage == "column":
        p = subject / "10_09_18" / "levelground" / "id" / "levelground_ccw_normal_01_01.mat"
        table = matio.load_from_mat(str(p))["data"]
        matio.save_to_mat(str(p), {"data": pd.DataFrame(table).drop(columns=["ankle_angle_r_moment"])},
                          version="v7")
    elif damage == "mode":
        selector = "mode=stair"
    else:
        (tmp_path / damage).unlink()
    err = _refusal(capsys, f"{subject}#{selector}")
    assert says in err


def _mix(tmp: Path, name: str, text: str) -> Path:
    path = tmp / name
    path.write_text(text, encoding="utf-8")
    return path


def test_a_two_activity_day_is_the_share_weighted_sum_of_its_activities(data, tmp_path):
    mix = _mix(data, "two.toml", 'shares_source = "ASSUMPTION: test"\n'
               '[[activity]]\nname = "level"\ngait = "current.parquet#task=level_walking"\nshare = 0.7\n'
               '[[activity]]\nname = "stairs"\ngait = "earlier.parquet#task=stair_ascent"\nshare = 0.3\n')
    out = tmp_path / "day.json"
    assert main(["replay", "--activities", str(mix), "--no-fallback", "--json", str(out)]) == 0
    day = json.loads(out.read_text())
    singles = [_replay(tmp_path, "--gait", f"{data / 'current.parquet'}#task=level_walking"),
               _replay(tmp_path, "--gait", f"{data / 'earlier.parquet'}#task=stair_ascent")]
    for record, single in zip(day["activities"], singles, strict=True):
        energy, autonomy = single["electrical"]["energy"], single["autonomy"]["with_transfer"]
        assert record["electrical_energy_J"]["ankle"] == energy["ankle"]["electrical_energy"]
        assert record["battery_energy_per_stride_J"] == autonomy["energy_per_stride"]
    expected = sum(w * s["autonomy"]["with_transfer"]["day_energy"]
                   for w, s in zip((0.7, 0.3), singles, strict=True))
    assert day["day"]["battery_energy_per_day_J"] == pytest.approx(expected, rel=1e-12)
    usable = singles[0]["autonomy"]["usable_energy"]
    assert day["day"]["autonomy_days"] == pytest.approx(usable / expected, rel=1e-12)
    assert day["activities"][1]["verdict"]["ankle"].startswith("INFEASIBLE")  # x1.4 moments: too much
    assert "not modelled" in day["mix"]["transitions"]


def test_optimize_on_a_mix_records_each_activitys_verdict(data, tmp_path):
    mix = _mix(data, "opt.toml", 'shares_source = "ASSUMPTION: test"\n'
               '[[activity]]\nname = "level"\ngait = "current.parquet#task=level_walking"\nshare = 0.5\n'
               '[[activity]]\nname = "stairs"\ngait = "camargo/AB06#mode=levelground"\nshare = 0.5\n')
    out = tmp_path / "opt.json"
    code = main(["optimize", "--activities", str(mix), "--swarm", "4", "--iterations", "1", "--workers", "1",
                 "--no-progress", "--out", str(out)])
    assert code in (0, 1)
    result = json.loads(out.read_text())
    assert [a["name"] for a in result["activities"]] == ["level", "stairs"]
    for a in result["activities"]:
        assert a["verdict"] == ("FEASIBLE" if a["feasible"] else "INFEASIBLE: " + ", ".join(a["violated"]))
    # the two activities are the same stride: the same figures on each
    assert result["activities"][0]["electrical_energy_J"] == pytest.approx(
        result["activities"][1]["electrical_energy_J"], rel=1e-6)
    assert [g["name"] for g in result["gait_set"]] == ["level", "stairs"]


@pytest.mark.parametrize(("text", "says"), [
    ('shares_source = "x"\n[[activity]]\nname = "a"\ngait = "g.csv"\nshare = 0.5\n', "the shares sum to 0.5"),
    ('[[activity]]\nname = "a"\ngait = "g.csv"\nshare = 1.0\n', "shares_source must say"),
    ('shares_source = "x"\n[[activity]]\nname = "a"\ngait = "g.csv"\nshare = 1.0\nweight = 2\n',
     "unknown key(s) ['weight']"),
    ('shares_source = "x"\n[[activity]]\nname = "a"\ngait = "g.csv"\nshare = -1\n', "share = -1"),
    ('shares_source = "x"\n', "no [[activity]] table"),
])
def test_a_malformed_mix_is_refused_naming_the_key(tmp_path, text, says):
    with pytest.raises(GaitError, match=None) as info:
        load_mix(_mix(tmp_path, "m.toml", text))
    assert says in str(info.value) and "m.toml" in str(info.value)


def test_the_example_day_reads_its_gaits_next_to_it():
    mix = load_mix(Path(__file__).resolve().parents[1] / "examples" / "day.toml")
    assert sum(a.share for a in mix.activities) == pytest.approx(1.0)
    assert "ASSUMPTION" in mix.shares_source
    folder = Path(__file__).resolve().parents[1] / "examples"
    data = str(folder / "gtech_2021_phase_clean.parquet#task=")
    assert all(a.gait.startswith(data) for a in mix.activities)
