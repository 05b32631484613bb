"""Run configuration (mjleg.config): section validation, template round trip, replay from its own output, user
motors extending the catalogue, gait columns declared by header lines, the gearhead 'no gearhead' rule."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from winter import table_text

from mjleg.cli import main
from mjleg.config import SECTIONS, RunConfig, config_from_mapping, load_config, render_toml, template
from mjleg.config.docs import KEY_DOCS
from mjleg.errors import ConfigError, GaitError, MjlegError, MotorError
from mjleg.motors import builtin_catalogue, extend_catalogue, get_motor, load_catalogue, user_catalogue
from mjleg.sim.gait import load_gait

EXAMPLES = Path(__file__).resolve().parents[1] / "docs" / "examples"


# ------------------------------------------------------------------------------------------- template
def test_template_round_trips_to_the_defaults():
    cfg = config_from_mapping(tomllib.loads(template()))
    assert cfg == RunConfig()
    assert render_toml(cfg) == template()


def test_every_key_of_every_section_is_documented_in_the_template():
    data = RunConfig().to_dict()
    for section, table in data.items():
        fields = (
            set(table) | {f.name for f in dataclasses.fields(SECTIONS[section])}
            if section not in ("knee", "ankle")
            else set(table)
        )
        assert fields <= set(KEY_DOCS[section]), (section, fields - set(KEY_DOCS[section]))
        assert f"[{section}]" in template()


def test_resolved_fills_each_commands_defaults():
    assert RunConfig().resolved("optimize").optimise.iterations == 100
    study = RunConfig().resolved("study")
    assert (study.optimise.iterations, study.rollout.timestep) == (100, 1e-3)
    assert study.optimise.relax_if_infeasible == ((("rms_torque", 1.2),), (("rms_torque", 1.4),))
    quick = RunConfig().resolved("study-quick")
    assert (quick.optimise.swarm_size, quick.rollout.timestep) == (6, 2e-3)
    # a value the file gives is kept
    cfg = RunConfig().with_values("optimise", iterations=7).resolved("study")
    assert cfg.optimise.iterations == 7


# ----------------------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"gaits": {}}, r"unknown section\(s\) \['gaits'\]; allowed: \['ankle', 'drivetrain'"),
        ({"gait": {"mass": 70}}, r"\[gait\] has unknown key\(s\) \['mass'\]; allowed: \['closure_fraction'"),
        ({"gait": {"subject_mass_kg": 5}}, r"\[gait\] subject_mass_kg = 5 is out of range \[20, 250\]"),
        ({"gait": {"derivative": "euler"}}, r"\[gait\] derivative must be one of \['spline', 'central'\]"),
        ({"gait": 3}, r"\[gait\] must be a table"),
        ({"knee": {"series_stiffness": -1}}, r"knee.series_stiffness = -1 is out of range"),
        ({"ankle": {"stiffness": 1}}, r"\[ankle\] has unknown key\(s\) \['stiffness'\]"),
        ({"drivetrain": {"gearhead_model": "magic"}}, r"\[drivetrain\] .*gearhead_model must be one of"),
        (
            {"drivetrain": {"screw_efficiency": 1.5}},
            r"\[drivetrain\] .*screw_efficiency = 1.5 is out of range",
        ),
        (
            {"motor_model": {"efficiency_factor": "no"}},
            r"\[motor_model\] .*efficiency_factor must be true or",
        ),
        ({"thermal": {"model": "three_node"}}, r"\[thermal\] .*model must be one of"),
        ({"supply": {"boost_efficiency": 0}}, r"\[supply\] .*boost_efficiency = 0 is out of range"),
        ({"supply": {"diode_threshold_V": 4, "battery_voltage_V": 3}}, r"\[supply\] .*must be below"),
        ({"limits": {"set": "lax"}}, r"\[limits\] set must be one of \['paper', 'strict'\]"),
        ({"limits": {"rms_torque": 0.9}}, r"\[limits\] rms_torque = 0.9 is out of range \[1, 100\]"),
        ({"rollout": {"timestep": 0.1}}, r"\[rollout\] timestep = 0.1 is out of range"),
        ({"rollout": {"max_strides": 1.5}}, r"\[rollout\] max_strides must be an int ≥ 1"),
        ({"optimise": {"joint": "hip"}}, r"\[optimise\] joint must be one of \['knee', 'ankle'\]"),
        ({"optimise": {"joint": "knee", "actuator": "fss"}}, r"\[optimise\] actuator must be one of"),
        ({"optimise": {"energy_weight": 0, "power_weight": 0}}, r"both 0"),
        ({"optimise": {"bounds": {"ankle.reduction": [500, 200]}}}, r"low 500 must be below high 200"),
        ({"optimise": {"relax_if_infeasible": [{"torque": 1.2}]}}, r"relax_if_infeasible step 1"),
        ({"optimise": {"swarm_size": 1}}, r"\[optimise\] swarm_size must be an int in \[2, 10000\]"),
        ({"motors": {"override": 1}}, r"\[motors\] override must be true or false"),
    ],
)
def test_each_section_refuses_bad_values_naming_section_and_key(data, message):
    with pytest.raises(ConfigError, match=message):
        config_from_mapping(data, source="run.toml")


def test_errors_name_the_file(tmp_path):
    path = tmp_path / "run.toml"
    path.write_text("[gait]\nperiod_s = 9\n")
    with pytest.raises(ConfigError, match=r"run.toml: \[gait\] period_s = 9 is out of range \[0.4, 3\]"):
        load_config(path)
    path.write_text("[gait\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(path)
    (tmp_path / "x.json").write_text('{"joints": {}}')
    with pytest.raises(ConfigError, match="without a 'configuration' key"):
        load_config(tmp_path / "x.json")


def test_a_bad_flag_on_top_of_a_file_is_named_as_a_flag(tmp_path, capsys):
    path = tmp_path / "run.toml"
    path.write_text("[gait]\nsubject_mass_kg = 70.0\n")
    assert main(["replay", "--config", str(path), "--mass", "5"]) == 2
    err = capsys.readouterr().err
    assert "--mass 5 is out of range [20, 250]" in err


def test_relative_files_are_taken_from_the_config_directory(tmp_path):
    (tmp_path / "sub").mkdir()
    path = tmp_path / "sub" / "run.toml"
    path.write_text('[motors]\nfile = "m.toml"\n')
    assert load_config(path).motors.file == str((tmp_path / "sub" / "m.toml").resolve())


_scalar = st.one_of(
    st.none(), st.booleans(), st.integers(-(10**6), 10**6), st.floats(allow_nan=True), st.text(max_size=8)
)
_value = st.recursive(
    _scalar,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=6,
)
_keys = st.sampled_from(sorted({k for table in KEY_DOCS.values() for k in table}) + ["x", ""])


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.dictionaries(
        st.sampled_from([*SECTIONS, "other"]),
        st.one_of(st.dictionaries(_keys, _value, max_size=4), _scalar),
        max_size=4,
    )
)
def test_fuzzed_configurations_raise_only_config_errors(data):
    """Any parsed file either loads or raises ConfigError (never TypeError, KeyError, ...)."""
    try:
        cfg = config_from_mapping(data)
    except ConfigError:
        return
    assert config_from_mapping(cfg.to_dict()) == cfg  # what loads, writes and loads back the same


# ------------------------------------------------------------------------------------------------ CLI
def test_config_init_and_show(tmp_path, capsys):
    out = tmp_path / "run.toml"
    assert main(["config", "init", "--out", str(out)]) == 0
    assert load_config(out) == RunConfig()
    assert main(["config", "init", "--out", str(out)]) == 2  # not overwritten without --force
    capsys.readouterr()
    assert main(["config", "show", "--config", str(out), "--for", "study"]) == 0
    shown = capsys.readouterr().out
    assert "iterations = 100" in shown and "[ankle]" in shown


@pytest.mark.timeout(300)
def test_replay_from_its_own_json_is_byte_identical(tmp_path, capsys):
    cfg = tmp_path / "run.toml"
    cfg.write_text(
        "[gait]\nsubject_mass_kg = 80.0\ncutoff_hz = 6.0\n[rollout]\ntimestep = 0.002\n"
        '[drivetrain]\ngearhead_ratio_basis = "gearhead"\n[ankle]\nseries_stiffness = 700.0\n'
    )
    first, second = tmp_path / "a.json", tmp_path / "b.json"
    assert main(["replay", "--config", str(cfg), "--json", str(first), "--mass", "85"]) == 0
    data = json.loads(first.read_text())
    assert data["configuration"]["gait"]["subject_mass_kg"] == 85.0  # the flag overrode the file
    assert data["configuration"]["ankle"]["series_stiffness"] == 700.0
    assert data["configuration"]["drivetrain"]["gearhead_ratio_basis"] == "gearhead"
    assert data["electrical"]["drivetrain"]["options"]["gearhead_ratio_basis"] == "gearhead"
    assert {"mjleg", "mujoco", "numpy", "python"} <= set(data["versions"])
    assert main(["replay", "--config", str(first), "--json", str(second)]) == 0
    assert first.read_bytes() == second.read_bytes()
    capsys.readouterr()


# ----------------------------------------------------------------------------------------- user motors
def test_user_motors_extend_the_catalogue_and_clashes_are_refused(tmp_path):
    user = load_catalogue(EXAMPLES / "my-motors.toml")
    cat = extend_catalogue(user)
    assert set(builtin_catalogue()) < set(cat) and "EC45flat_70W" in cat
    clash = {"EC30_4p": dataclasses.replace(user["EC45flat_70W"], key="EC30_4p")}
    with pytest.raises(MotorError, match="clashes with the built-in motor 'EC30_4p'"):
        extend_catalogue(clash)
    over = extend_catalogue(clash, override=True)
    assert get_motor("EC30-4p", over).nominal_torque_Nm == user["EC45flat_70W"].nominal_torque_Nm
    bad = tmp_path / "bad.toml"
    bad.write_text(
        (EXAMPLES / "my-motors.toml").read_text().replace("resistance_ohm = 0.608", "resistance_ohm = -1")
    )
    with pytest.raises(MotorError, match=r"bad.toml: motor 'EC45flat_70W': resistance_ohm = -1 is out of"):
        user_catalogue(bad)


def test_user_motor_reaches_build_model_simulate_design_and_the_electrical_stages():
    from mjleg.electrical.energy import run_electrical
    from mjleg.params import default_design
    from mjleg.sim.model import build_model
    from mjleg.sim.rollout import RolloutSettings, simulate_design

    cat = user_catalogue(EXAMPLES / "my-motors.toml")
    design = default_design()
    design = design.replace_joint(design.ankle.replace(motor="EC45flat_70W"))
    lm = build_model(design, catalogue={"EC45flat_70W": cat["EC45flat_70W"]})  # extends, not replaces
    assert lm.motors[0]["knee"].key == "EC30_4p" and lm.motors[0]["ankle"].key == "EC45flat_70W"
    with pytest.raises(MotorError, match="unknown motor 'EC45flat_70W'"):
        simulate_design(design, load_gait(), timestep=2e-3)
    trace = simulate_design(
        design, load_gait(), timestep=2e-3, settings=RolloutSettings(max_strides=1), catalogue=cat
    )
    result = run_electrical(trace, design, motors=cat, stages=("energy",))
    assert result["energy"].ankle.electrical_energy > 0.0


def test_optimise_problem_carries_the_user_motor_and_electrical_options():
    from mjleg.electrical.drivetrain import DrivetrainOptions
    from mjleg.electrical.options import ElectricalOptions
    from mjleg.optimise.objective import make_problem

    cat = user_catalogue(EXAMPLES / "my-motors.toml")
    opts = ElectricalOptions(drivetrain=DrivetrainOptions(gearhead_model="constant"))
    p = make_problem("ankle", "sea", "EC45flat_70W", motors=cat, electrical=opts)
    assert p.motor.key == "EC45flat_70W" and [m.key for m in p.space.user_motors] == ["EC45flat_70W"]
    assert p.fingerprint() != make_problem("ankle", "sea", "EC45flat_70W", motors=cat).fingerprint()
    with pytest.raises(MjlegError, match="unknown motor 'EC45flat_70W'"):
        make_problem("ankle", "sea", "EC45flat_70W")


# -------------------------------------------------------------------------------------- gait columns
def _winter(tmp_path, rename, meta):
    rows = list(csv.reader(io.StringIO(table_text())))
    header = [rename.get(h, h) for h in rows[0]]
    body = rows[1:]
    for name, scale in rename.get("_scale", {}).items():
        k = header.index(name)
        for r in body:
            r[k] = str(float(r[k]) * scale) if r[k] else r[k]
    buf = io.StringIO()
    csv.writer(buf).writerows([header, *body])
    path = tmp_path / "g.csv"
    path.write_text(meta + buf.getvalue())
    return path


def test_generic_columns_with_declared_sign_and_unit_give_the_same_gait(tmp_path):
    ref = load_gait(None, cutoff_hz=None)
    # knee flexion as a generic angle; ankle moment flipped to dorsiflexor-positive, declared in the header;
    # knee moment per kg as a generic 'knee_moment' column with '# moment_unit = Nm_per_kg'.
    rename = {
        "knee_flexion_deg": "knee_angle_deg",
        "ankle_plantarflexor_moment_Nm": "ankle_moment_Nm",
        "knee_extensor_moment_Nm": "knee_moment",
        "_scale": {"ankle_moment_Nm": -1.0, "knee_moment": 1.0 / 56.7},
    }
    meta = (
        "# subject_mass_kg = 56.7\n# period_s = 1.06\n# knee_angle_positive = flexion\n"
        "# ankle_moment_positive = dorsiflexor\n"
        "# knee_moment_positive = extensor\n# moment_unit = Nm_per_kg\n# toe_off_percent = 60.9\n"
    )
    g = load_gait(_winter(tmp_path, rename, meta), cutoff_hz=None)
    for j in ("knee", "ankle"):
        assert g.net_work(j) == pytest.approx(ref.net_work(j), rel=1e-6)


def test_generic_columns_without_a_declaration_are_refused(tmp_path):
    path = _winter(
        tmp_path, {"ankle_plantarflexor_moment_Nm": "ankle_moment_Nm"},
        "# subject_mass_kg = 56.7\n# period_s = 1.06\n"
    )
    with pytest.raises(
        GaitError,
        match=r"'ankle_moment_Nm' does not say its sign convention; add the header "
        r"line '# ankle_moment_positive = dorsiflexor'",
    ):
        load_gait(path)
    meta = "# subject_mass_kg = 56.7\n# period_s = 1.06\n# ankle_moment_positive = up\n"
    with pytest.raises(GaitError, match=r"'# ankle_moment_positive = up' is not one of"):
        load_gait(_winter(tmp_path, {"ankle_plantarflexor_moment_Nm": "ankle_moment_Nm"}, meta))


def test_gait_check_prints_what_it_understood(tmp_path, capsys):
    path = _winter(tmp_path, {}, "# subject_mass_kg = 56.7\n# period_s = 1.06\n")
    assert main(["gait", "check", str(path), "--json", str(tmp_path / "f.json")]) == 0
    out = capsys.readouterr().out
    assert "joints: knee, ankle" in out and "net work per stride" in out and "toe-off" in out
    f = json.loads((tmp_path / "f.json").read_text())
    assert f["joints"]["ankle"]["net_work_J"] == pytest.approx(
        load_gait(cutoff_hz=None).net_work("ankle"), rel=0.03
    )


def test_replay_help_lists_columns_and_header_keys(capsys):
    with pytest.raises(SystemExit):
        main(["replay", "--help"])
    out = capsys.readouterr().out
    assert "ankle_plantarflexor_moment_Nm_per_kg" in out and "knee_moment_positive" in out


# ------------------------------------------------------------------------------ gearhead 'no gearhead'
def test_constant_gearhead_efficiency_rule_at_ratio_one_is_explicit():
    """Lookup ratio ≤ 1 means no gearhead: eta_g = 1 for every model, the constant one included; the summary
    says so per joint (gearhead_loss_applied)."""
    from mjleg.electrical.drivetrain import DrivetrainOptions, gearhead_efficiency
    from mjleg.electrical.energy import run_electrical
    from mjleg.electrical.options import ElectricalOptions
    from mjleg.params import default_design
    from mjleg.sim.rollout import RolloutSettings, simulate_design

    assert gearhead_efficiency(1.0, model="constant", constant=0.5) == 1.0
    assert gearhead_efficiency(1.01, model="constant", constant=0.5) == 0.5
    design = default_design()
    design = design.replace_joint(design.ankle.replace(reduction=150.0))  # screw only: no gearhead
    design = design.replace_joint(design.knee.replace(reduction=300.0))
    trace = simulate_design(design, load_gait(), timestep=2e-3, settings=RolloutSettings(max_strides=1))
    opts = ElectricalOptions(
        drivetrain=DrivetrainOptions(
            gearhead_model="constant", gearhead_efficiency=0.5, gearhead_ratio_basis="gearhead"
        )
    )
    drv = run_electrical(trace, design, options=opts, stages=("drivetrain",))["drivetrain"]
    assert drv.ankle.gearhead_efficiency == 1.0 and not drv.ankle.gearhead_loss_applied
    assert drv.knee.gearhead_efficiency == 0.5 and drv.knee.gearhead_loss_applied  # N_red 300: a 2:1 head
