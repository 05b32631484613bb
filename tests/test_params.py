"""Design parameter validation and design files."""

from __future__ import annotations

import math

import pytest

from mjleg.errors import DesignError, MotorError
from mjleg.params import Config, JointDesign, LegDesign, default_design, load_design
from mjleg.sim.model import build_model


def test_default_design_is_lps_at_both_joints():
    d = default_design()
    assert d.knee.config is Config.LPS and d.ankle.config is Config.LPS
    assert LegDesign.from_dict(d.to_dict()) == d


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"series_stiffness": -5.0}, r"ankle.series_stiffness = -5 is out of range \[1, 1e\+06\]"),
        ({"reduction": 0.0}, r"ankle.reduction = 0 is out of range \(1, 100000\]"),
        ({"parallel_stiffness": math.nan}, r"ankle.parallel_stiffness must be finite"),
        ({"config": "magic"}, r"ankle.config must be one of \['sea', 'fss', 'lps'\], got 'magic'"),
        ({"engagement_angle": 3.0}, r"ankle.engagement_angle = 3 is out of range"),
        ({"limit_stiffness": 100.0}, r"ankle.limit_stiffness must be 0"),
    ],
)
def test_bad_ankle_parameters_are_named(changes, message):
    with pytest.raises(DesignError, match=message):
        default_design().ankle.replace(**changes)


def test_fss_is_ankle_only():
    with pytest.raises(DesignError, match=r"knee.config = 'fss' is not allowed"):
        default_design().knee.replace(config="fss")


def test_unknown_motor_is_refused_when_building():
    design = default_design().replace_joint(default_design().ankle.replace(motor="EC99"))
    message = r"unknown motor 'EC99'; known motors: \['EC22_4p', 'EC30_4p', 'FH3274_BP4'\]"
    with pytest.raises(MotorError, match=message):
        build_model(design)


def test_design_file_round_trip_and_unknown_keys(tmp_path):
    good = tmp_path / "d.toml"
    good.write_text('[ankle]\nconfig = "sea"\nseries_stiffness = 700.0\nreduction = 250.0\n')
    d = load_design(good)
    assert d.ankle.config is Config.SEA and d.ankle.series_stiffness == 700.0
    assert d.knee == default_design().knee
    bad = tmp_path / "bad.toml"
    bad.write_text("[ankle]\nstiffness = 700.0\n")
    with pytest.raises(DesignError, match=r"bad.toml: \[ankle\] has unknown key\(s\) \['stiffness'\]"):
        load_design(bad)
    with pytest.raises(DesignError, match="cannot read design file"):
        load_design(tmp_path / "missing.toml")


def test_joint_design_is_frozen_and_keyword_only():
    with pytest.raises(TypeError):
        JointDesign("ankle", "sea", "EC30_4p", 100.0, 100.0)  # type: ignore[misc]
    with pytest.raises(AttributeError):
        default_design().ankle.reduction = 3.0  # type: ignore[misc]
