"""Motor catalogue: the paper's three motors as validated data, user motor files, refusals naming a field."""

from __future__ import annotations

import re
from importlib import resources

import pytest

from mjleg.errors import MotorError
from mjleg.motors import Motor, builtin_catalogue, get_motor, load_catalogue

EC30 = """
[motors.my_motor]
name = "test motor"
rated_power_W = 100.0
nominal_torque_Nm = 0.05
torque_constant_Nm_per_A = 0.02
resistance_ohm = 0.3
rotor_inertia_kg_m2 = 1e-6
mass_kg = 0.2
max_speed_rad_s = 1500.0
thermal_resistance_winding_housing_K_per_W = 1.0
thermal_resistance_housing_ambient_K_per_W = 8.0
thermal_time_constant_winding_s = 10.0
thermal_time_constant_motor_s = 800.0
max_winding_temperature_C = 125.0
max_efficiency = 0.85
"""


def test_builtin_catalogue_has_the_papers_three_motors():
    cat = builtin_catalogue()
    assert set(cat) == {"EC30_4p", "EC22_4p", "FH3274_BP4"}
    ec30 = get_motor("EC30-4p")
    assert ec30.resistance_ohm == pytest.approx(0.102)
    assert ec30.nominal_torque_Nm == pytest.approx(0.0946)
    assert ec30.rotor_inertia_kg_m2 == pytest.approx(3.33e-6)
    assert ec30.max_winding_temperature_C == 155.0
    assert ec30.inductance_H == pytest.approx(1.6e-5)
    fh = get_motor("BP3274-4p")
    assert fh.max_winding_temperature_C == 150.0
    assert fh.resistance_reference_temperature_C == 22.0
    # 9.24e-4 mNm/rpm -> N m s/rad
    assert fh.viscous_friction_Nm_s_per_rad == pytest.approx(9.24e-7 * 60 / (2 * 3.141592653589793), rel=1e-3)
    assert get_motor("EC22-4p").inductance_H == 0.0  # not given


def test_every_catalogue_figure_carries_a_source():
    text = resources.files("mjleg").joinpath("data/motors.toml").read_text(encoding="utf-8")
    numeric = [ln for ln in text.splitlines() if re.match(r"^[a-z_A-Z]+ = [-0-9.]", ln)]
    assert len(numeric) > 40
    for line in numeric:
        assert "#" in line, f"figure without a source comment: {line!r}"
        comment = line.split("#", 1)[1]
        assert re.search(r"\[S\d+\]|ESTIMATE|paper Table I", comment), line


def test_thermal_capacitances_follow_the_datasheet_convention():
    ec30 = get_motor("EC30_4p")
    assert ec30.thermal_capacitance_winding_J_per_K == pytest.approx(2.11 / 0.209)
    assert ec30.thermal_capacitance_housing_J_per_K == pytest.approx(1180.0 / 7.4)


def test_user_motor_file_loads(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text(EC30)
    cat = load_catalogue(p)
    assert isinstance(cat["my_motor"], Motor)
    assert cat["my_motor"].inductance_H == 0.0


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda s: s.replace("resistance_ohm = 0.3", "resistance_ohm = -0.3"), "resistance_ohm"),
        (lambda s: s.replace("max_efficiency = 0.85", "max_efficiency = 1.2"), "max_efficiency"),
        (lambda s: s.replace("mass_kg = 0.2\n", ""), "mass_kg"),
        (lambda s: s + "inductance_H = -1e-5\n", "inductance_H"),
        (lambda s: s + "colour = 'red'\n", "colour"),
        (
            lambda s: s.replace("torque_constant_Nm_per_A = 0.02", "torque_constant_Nm_per_A = 'x'"),
            "torque_constant_Nm_per_A",
        ),
    ],
)
def test_bad_motor_file_is_refused_naming_the_field(tmp_path, edit, field):
    p = tmp_path / "m.toml"
    p.write_text(edit(EC30))
    with pytest.raises(MotorError, match=field):
        load_catalogue(p)


def test_unknown_motor_is_refused():
    with pytest.raises(MotorError, match="unknown motor 'EC99'"):
        get_motor("EC99")


def test_unreadable_motor_file_is_named(tmp_path):
    with pytest.raises(MotorError, match=r"nope.toml: cannot read motor file"):
        load_catalogue(tmp_path / "nope.toml")
