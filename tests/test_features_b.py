"""Features meeting each other: a user motor in every command, any result file as a design, one spelling of
each motor key, and output encodings and files (non-UTF-8 terminal, BOM, full disk, symbolic links, empty and
partial designs)."""

from __future__ import annotations

import errno
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from mjleg.cli import main
from mjleg.params import JointDesign, default_design

ROOT = Path(__file__).resolve().parents[1]
MOTORS_TOML = ROOT / "mjleg" / "data" / "motors.toml"
TINY = ["--swarm", "4", "--iterations", "2", "--workers", "1", "--no-progress"]

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")


@pytest.fixture(scope="module")
def user_motors(tmp_path_factory) -> Path:
    """``T1``: a copy of the built-in EC30_4p under another key."""
    text = MOTORS_TOML.read_text(encoding="utf-8")
    table = re.search(r"\[motors\.EC30_4p\](.*?)\n\[motors", text, re.S).group(1)
    path = tmp_path_factory.mktemp("motors") / "M.toml"
    path.write_text("[motors.T1]" + table, encoding="utf-8")
    return path


def _both_t1(motors: Path) -> list[str]:
    return ["--motors", str(motors), "--set", "knee.motor=T1", "--set", "ankle.motor=T1"]


# ------------------------------------------------------------------------------------------ user motors
def test_user_motor_at_both_joints_replays_with_the_passive_fallback(user_motors, tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["replay", *_both_t1(user_motors), "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "Passive fallback (drivers off" in printed and "shorted" in printed
    data = json.loads(out.read_text())
    assert data["passive_fallback"]["shorted"]["knee_holds"] is not None
    assert {data["configuration"][j]["motor"] for j in ("knee", "ankle")} == {"T1"}
    # T1 is the EC30_4p of the datasheets: the same figures as the built-in motor with datasheet data
    ref = tmp_path / "ref.json"
    assert main(["replay", "--motor-data", "datasheet", "--json", str(ref)]) == 0
    capsys.readouterr()
    ref_data = json.loads(ref.read_text())
    for j in ("knee", "ankle"):
        assert data["electrical"]["energy"][j]["electrical_energy"] == pytest.approx(
            ref_data["electrical"]["energy"][j]["electrical_energy"], rel=1e-12)
    assert data["passive_fallback"] == ref_data["passive_fallback"]


def test_user_motor_reaches_every_command(user_motors, tmp_path, capsys):
    m = ["--motors", str(user_motors)]
    assert main(["check-lock", *_both_t1(user_motors), "--json", str(tmp_path / "c.json")]) in (0, 1)
    opt = tmp_path / "o.json"
    assert main(["optimize", *m, "--motor", "T1", *TINY, "--out", str(opt)]) in (0, 1)
    assert json.loads(opt.read_text())["design"]["ankle"]["motor"] == "T1"
    assert main(["pareto", *m, "--motor", "T1", "--population", "4", "--generations", "1", "--workers", "1",
                 "--no-progress", "--out", str(tmp_path / "p")]) in (0, 1)
    assert main(["sweep", "--joint", "ankle", "--actuator", "sea", *m, "--motor", "T1",
                 "--bound", "reduction=300:600", "--grid", "2", "--workers", "1", "--no-progress",
                 "--out", str(tmp_path / "sw")]) == 0
    assert json.loads((tmp_path / "sw" / "sweep.json").read_text())["motor"] == "T1"
    assert main(["validate-dynamics", *_both_t1(user_motors)]) in (0, 1)
    t1 = tmp_path / "t1.toml"
    t1.write_text('[knee]\nmotor = "T1"\n[ankle]\nmotor = "T1"\n')
    assert main(["compare", str(t1), str(opt), "--simulate", *m, "--timestep", "0.002"]) == 0
    assert main(["plot", *_both_t1(user_motors), "--out", str(tmp_path / "p.png")]) == 0
    capsys.readouterr()


def test_user_motor_in_a_quick_study(user_motors, tmp_path, capsys):
    ankle_only = tmp_path / "ankle.csv"
    _ankle_only_gait(ankle_only)
    assert main(["study", "--quick", "--swarm", "2", "--iterations", "1", "--compare-limits", "none",
                 "--motors", str(user_motors), "--motor", "T1", "--workers", "1", "--no-progress",
                 "--gait", str(ankle_only), "--out", str(tmp_path / "st")]) == 0
    data = json.loads((tmp_path / "st" / "study.json").read_text())
    assert {c["motor"] for c in data["cases"]} == {"T1"}
    capsys.readouterr()


def test_user_motor_in_the_recording(user_motors, tmp_path, capsys):
    pytest.importorskip("rerun")
    rrd = tmp_path / "r.rrd"
    assert main(["replay", *_both_t1(user_motors), "--no-fallback", "--rrd", str(rrd)]) == 0
    assert rrd.stat().st_size > 0
    capsys.readouterr()


def _ankle_only_gait(path: Path) -> None:
    """The embedded stride without the knee's columns."""
    lines = (ROOT / "mjleg" / "data" / "winter2009_stride.csv").read_text(encoding="utf-8").splitlines()
    header_at = next(i for i, line in enumerate(lines) if not line.startswith("#"))
    names = lines[header_at].split(",")
    keep = [i for i, n in enumerate(names) if not n.startswith("knee")]
    rows = [",".join(line.split(",")[i] for i in keep) for line in lines[header_at:]]
    head = ["# subject_mass_kg = 56.7", "# toe_off_percent = 60.9"]  # Winter's subject and toe-off
    path.write_text("\n".join(head + lines[:header_at] + rows) + "\n", encoding="utf-8")


def test_one_spelling_of_each_motor_key(tmp_path, monkeypatch, capsys):
    assert JointDesign(joint="ankle", config="sea", motor="EC30-4p", series_stiffness=1000.0,
                       reduction=300.0).motor == "EC30_4p"
    monkeypatch.chdir(tmp_path)
    assert main(["optimize", "--motor", "EC30-4p", *TINY]) in (0, 1)
    (out,) = tmp_path.glob("optimise-*.json")
    assert out.name == "optimise-ankle-sea-EC30_4p.json"
    text = out.read_text()
    assert "EC30-4p" not in text and json.loads(text)["motor"] == "EC30_4p"
    assert "EC30-4p" not in capsys.readouterr().out


# -------------------------------------------------------------------------------------- results as designs
@pytest.fixture(scope="module")
def optimum(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("opt") / "OPT.json"
    assert main(["optimize", "--joint", "ankle", "--actuator", "lps", *TINY, "--out", str(out)]) in (0, 1)
    return out


def test_replay_config_optimize_result_replays_the_optimum(optimum, tmp_path, capsys):
    r = tmp_path / "r.json"
    assert main(["replay", "--config", str(optimum), "--json", str(r), "--no-fallback"]) == 0
    opt, rep = json.loads(optimum.read_text()), json.loads(r.read_text())
    energy = rep["electrical"]["energy"]["ankle"]["electrical_energy"]
    assert energy == pytest.approx(opt["metrics"]["electrical_energy"], rel=5e-3)
    assert rep["configuration"]["ankle"]["reduction"] == opt["design"]["ankle"]["reduction"]
    # the same as the positional design
    r2 = tmp_path / "r2.json"
    assert main(["replay", str(optimum), "--json", str(r2), "--no-fallback"]) == 0
    assert json.loads(r2.read_text())["electrical"]["energy"] == rep["electrical"]["energy"]
    capsys.readouterr()


def _table_rows(printed: str) -> list[list[str]]:
    lines = printed.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("quantity"))
    rows = []
    for line in lines[start + 2:]:
        if not line.strip() or line.startswith("("):
            break
        rows.append(re.split(r"\s{2,}", line.strip()))
    return rows


def test_compare_two_replay_outputs_and_mixed_kinds(optimum, tmp_path, capsys):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert main(["replay", "--json", str(a), "--no-fallback"]) == 0
    assert main(["replay", str(optimum), "--relax", "rms_torque=1.2", "--json", str(b), "--no-fallback"]) == 0
    capsys.readouterr()
    for pair in ((a, b), (optimum, b), (a, optimum), (ROOT / "examples" / "design.toml", b)):
        assert main(["compare", *map(str, pair)]) == 0
        printed = capsys.readouterr().out
        rows = _table_rows(printed)
        names = [r[0] for r in rows]
        assert len(names) == len(set(names)), names  # no row twice
        assert all(len(r) >= 2 and r[1] for r in rows)  # a unit on every row
    assert main(["compare", str(a), str(b)]) == 0
    rows = {r[0]: r for r in _table_rows(capsys.readouterr().out)}
    assert rows["ankle feasibility"][2] == "FEASIBLE"
    assert rows["limit relaxation"][2:4] == ["none", "rms_torque x1.2"]
    assert rows["ankle.electrical_energy"][1] == "J"
    assert "reduction" not in rows


def test_sweep_pareto_and_study_rows_are_designs(tmp_path, capsys):
    sw = tmp_path / "sw"
    assert main(["sweep", "--joint", "ankle", "--actuator", "sea", "--bound", "reduction=300:600",
                 "--grid", "2", "--workers", "1", "--no-progress", "--out", str(sw)]) == 0
    capsys.readouterr()
    r = tmp_path / "r.json"
    assert main(["replay", f"{sw / 'sweep.csv'}#row=1", "--json", str(r), "--no-fallback"]) == 0
    err = capsys.readouterr().err
    assert "does not give knee" in err
    data = json.loads(r.read_text())
    assert data["design_from_builtin"] == ["knee"]
    assert data["configuration"]["ankle"]["reduction"] == 600.0
    for target in (sw, sw / "sweep.json", sw / "sweep.parquet"):
        pytest.importorskip("pyarrow")
        assert main(["compare", f"{target}#row=0", f"{sw / 'sweep.csv'}#row=1"]) == 0
    capsys.readouterr()
    # several designs and no selector: refused, saying how
    assert main(["replay", "--config", str(sw / "sweep.csv")]) == 2
    assert "#row=N" in capsys.readouterr().err
    assert main(["replay", f"{sw / 'sweep.csv'}#row=9"]) == 2
    assert "no row 9" in capsys.readouterr().err
    assert main(["replay", f"{sw / 'sweep.csv'}#case=x"]) == 2
    assert "unknown selector" in capsys.readouterr().err


def test_selectors_on_a_one_design_file_and_a_study_folder(optimum, tmp_path, capsys):
    assert main(["replay", f"{optimum}#row=0"]) == 2
    assert "holds one design" in capsys.readouterr().err
    study = {"settings": {"limits": "paper"}, "configuration": {},
             "cases": [{"joint": "ankle", "config": "lps", "motor": "EC30_4p", "limits": "paper",
                        "result": json.loads(optimum.read_text())}]}
    folder = tmp_path / "st"
    folder.mkdir()
    (folder / "study.json").write_text(json.dumps(study))
    assert main(["compare", str(optimum), f"{folder}#case=ankle/lps/EC30-4p"]) == 0
    assert "(study case)" in capsys.readouterr().out
    assert main(["replay", "--config", str(folder / "study.json")]) == 2
    assert "#case=JOINT/CONFIG/MOTOR" in capsys.readouterr().err
    assert main(["replay", f"{folder}#case=knee/sea/EC30_4p"]) == 2
    assert "no study case" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------- encodings, files
def test_non_utf8_stdout_exits_0_and_writes_the_json(tmp_path):
    env = {**os.environ, "LC_ALL": "C", "PYTHONUTF8": "0", "PYTHONCOERCECLOCALE": "0",
           "PYTHONIOENCODING": "", "PYTHONPATH": str(ROOT)}
    env.pop("PYTHONIOENCODING")
    r = tmp_path / "r.json"
    proc = subprocess.run([sys.executable, "-m", "mjleg", "replay", "--json", str(r), "--no-fallback"],
                          env=env, capture_output=True, cwd=tmp_path, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr.decode("ascii", "replace")
    assert json.loads(r.read_text())["electrical"]["energy"]["ankle"]["electrical_energy"]
    out = proc.stdout.decode("ascii")  # pure ASCII
    assert "[N*m]" in out and "N·m" not in out


def test_ascii_spellings():
    from mjleg.cli.encoding import ascii_spelling

    text = "τ ≤ 5 N·m, 20 °C, 3 × 4 − 1 ± 2 … → Δθ"
    assert "".join(ascii_spelling(c) if ord(c) > 127 else c for c in text) == \
        "tau <= 5 N*m, 20  degC, 3 x 4 - 1 +/- 2 ... -> dtheta"


def test_a_byte_order_mark_is_accepted(tmp_path, capsys):
    bom = "\ufeff"
    design = tmp_path / "d.toml"
    design.write_text(bom + (ROOT / "examples" / "design.toml").read_text(encoding="utf-8"), encoding="utf-8")
    cfg = tmp_path / "c.toml"
    cfg.write_text(bom + "[rollout]\ntimestep = 0.002\n", encoding="utf-8")
    gait = tmp_path / "g.csv"
    stride = (ROOT / "mjleg" / "data" / "winter2009_stride.csv").read_text(encoding="utf-8")
    gait.write_text(f"{bom}# subject_mass_kg = 56.7\n# toe_off_percent = 60.9\n{stride}", encoding="utf-8")
    motors = tmp_path / "m.toml"
    motors.write_text(bom + MOTORS_TOML.read_text(encoding="utf-8").replace("[motors.", "[motors.U_"),
                      encoding="utf-8")
    out = tmp_path / "r.json"
    assert main(["replay", str(design), "--config", str(cfg), "--gait", str(gait), "--motors", str(motors),
                 "--set", "ankle.motor=U_EC30_4p", "--no-fallback", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["configuration"]["rollout"]["timestep"] == 0.002
    capsys.readouterr()


def test_a_full_disk_names_the_file_and_writes_nothing(tmp_path, monkeypatch, capsys):
    from mjleg import files
    from mjleg.errors import OutputError

    target = tmp_path / "run.toml"
    target.write_text("old\n")

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(files.os, "fsync", full)
    with pytest.raises(OutputError, match=re.escape(f"{target}: cannot write it (No space left on device)")):
        files.atomic_write_text(target, "new\n")
    assert target.read_text() == "old\n" and sorted(tmp_path.iterdir()) == [target]
    assert main(["config", "init", "--out", str(target), "--force"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(target) in err and "No space left on device" in err
    assert target.read_text() == "old\n" and sorted(tmp_path.iterdir()) == [target]


def test_a_symlinked_output_is_written_through(tmp_path, capsys):
    real = tmp_path / "data" / "run.toml"
    real.parent.mkdir()
    real.write_text("old\n")
    link = tmp_path / "link.toml"
    link.symlink_to(real)
    assert main(["config", "init", "--out", str(link), "--force"]) == 0
    assert link.is_symlink() and "[gait]" in real.read_text()
    dangling = tmp_path / "dangling.toml"
    dangling.symlink_to(tmp_path / "data" / "new.toml")
    assert main(["config", "init", "--out", str(dangling)]) == 0
    assert dangling.is_symlink() and (tmp_path / "data" / "new.toml").is_file()
    capsys.readouterr()


@pytest.mark.parametrize("text", ["", "  \n", "# only a comment\n", "{}"])
def test_an_empty_design_file_is_refused(tmp_path, capsys, text):
    path = tmp_path / ("d.json" if text == "{}" else "d.toml")
    path.write_text(text)
    assert main(["replay", str(path), "--json", str(tmp_path / "r.json")]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r.json").exists()
    if path.suffix == ".toml":
        assert main(["replay", "--config", str(path)]) == 2
        assert str(path) in capsys.readouterr().err


def test_a_partial_design_says_what_came_from_the_built_in_design(tmp_path, capsys):
    path = tmp_path / "knee.toml"
    path.write_text("[knee]\nreduction = 160.0\n")
    out = tmp_path / "r.json"
    assert main(["replay", str(path), "--no-fallback", "--json", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"{path} does not give" in err and "ankle" in err
    data = json.loads(out.read_text())
    assert "ankle" in data["design_from_builtin"] and "knee.series_stiffness" in data["design_from_builtin"]
    assert data["configuration"]["ankle"] == {k: v for k, v in default_design().ankle.to_dict().items()
                                              if k != "joint"}
    # replaying the result keeps the record
    again = tmp_path / "r2.json"
    assert main(["replay", "--config", str(out), "--no-fallback", "--json", str(again)]) == 0
    assert json.loads(again.read_text())["design_from_builtin"] == data["design_from_builtin"]
    capsys.readouterr()
