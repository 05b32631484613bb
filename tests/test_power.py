"""Autonomy per charge and lock-actuation energy: closed forms on a real rollout and on hand-made inputs."""

from __future__ import annotations

import dataclasses
import math
import warnings

import pytest

from mjleg.electrical.autonomy import AutonomyOptions, autonomy_figures, format_autonomy_table
from mjleg.electrical.energy import run_electrical, summary_dict
from mjleg.electrical.parts import (
    BatteryPack,
    SolenoidPulse,
    StandbyLoad,
    UsageProfile,
    builtin_battery,
    builtin_solenoid,
    power_data,
)
from mjleg.electrical.solenoid import LockActuationOptions, count_toggles
from mjleg.errors import DesignError
from mjleg.params import default_design
from mjleg.sim.trace import LockEvent
from tests.conftest import sea_design


@pytest.fixture(scope="module")
def electrical(rollout):
    design = default_design()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return run_electrical(rollout(design), design)


def test_builtin_parts_match_the_data_file_and_mark_estimates():
    data = power_data()
    b = builtin_battery()
    assert b.nominal_voltage_V == data["battery"]["nominal_voltage_V"] == 24.0  # paper V.C
    assert b.nominal_energy_J == pytest.approx(24.0 * 2.0 * 3600.0)
    assert "ESTIMATE" in b.source and "ESTIMATE" in builtin_solenoid().source
    assert builtin_solenoid().energy_J == pytest.approx(12.0 * 0.8 * 0.015)


def test_battery_capacity_as_charge_or_energy_gives_the_same_pack():
    by_ah = BatteryPack(nominal_voltage_V=24.0, capacity_Ah=2.0)
    by_wh = BatteryPack(nominal_voltage_V=24.0, energy_Wh=48.0)
    assert by_ah.nominal_energy_J == pytest.approx(by_wh.nominal_energy_J)
    with pytest.raises(DesignError, match="exactly one of capacity_Ah and energy_Wh"):
        BatteryPack(nominal_voltage_V=24.0, capacity_Ah=2.0, energy_Wh=48.0)
    with pytest.raises(DesignError, match=r"BatteryPack.usable_depth_of_discharge = 1.5 is out of range"):
        BatteryPack(nominal_voltage_V=24.0, capacity_Ah=2.0, usable_depth_of_discharge=1.5)


def test_autonomy_is_usable_energy_over_energy_per_stride_exactly(electrical):
    s = summary_dict(electrical)
    a = electrical["autonomy"]
    opts = a.options
    b = opts.battery
    usable = b.nominal_voltage_V * b.capacity_Ah * 3600.0 * b.usable_depth_of_discharge * b.pack_efficiency
    assert a.usable_energy == usable
    supply = electrical["supply"]
    lock = electrical["lock_actuation"]
    period = a.stride_period
    for mode in ("with_transfer", "without_transfer"):
        m = getattr(a, mode)
        conv = opts.standby.converter_efficiency
        per_stride = (getattr(supply, mode).battery_energy + lock.total_energy / conv
                      + opts.standby.power_W / opts.standby.converter_efficiency * period)
        assert m.energy_per_stride == pytest.approx(per_stride, rel=1e-12)
        assert m.strides == usable / m.energy_per_stride
        assert m.steps == 2.0 * m.strides
        assert m.walking_hours == pytest.approx(m.strides * period / 3600.0, rel=1e-12)
        assert m.distance_km == pytest.approx(m.strides * a.stride_length / 1e3, rel=1e-12)
        assert s["autonomy"][mode]["strides"] == pytest.approx(m.strides)
    # the gait's stride length reaches the stage through the trace's provenance
    assert a.stride_length == pytest.approx(1.398, abs=1e-3)
    # transfer recovers regenerated energy: more strides per charge
    assert a.with_transfer.strides > a.without_transfer.strides


def test_days_of_use_count_walking_and_the_standby_hours():
    opts = AutonomyOptions(
        battery=BatteryPack(nominal_voltage_V=24.0, energy_Wh=100.0, usable_depth_of_discharge=1.0),
        standby=StandbyLoad(controller_W=1.0, converter_efficiency=0.5),
        usage=UsageProfile(steps_per_day=2000.0, worn_hours_per_day=10.0),
    )
    m = autonomy_figures(motor_energy=20.0, lock_energy=0.5, period=1.0, stride_length=1.4, options=opts,
                         transfer=True)
    per_stride = 20.0 + 0.5 / 0.5 + 2.0 * 1.0
    assert m.energy_per_stride == pytest.approx(per_stride)
    day = 1000 * per_stride + (10 * 3600.0 - 1000 * 1.0) * 2.0
    assert m.day_energy == pytest.approx(day)
    assert m.days == pytest.approx(100.0 * 3600.0 / day)
    assert m.distance_km == pytest.approx(m.strides * 1.4e-3)


def test_a_stride_that_costs_nothing_gives_unbounded_strides_not_a_crash():
    opts = AutonomyOptions(standby=StandbyLoad())
    m = autonomy_figures(motor_energy=-1.0, lock_energy=0.0, period=1.0, stride_length=1.0, options=opts,
                         transfer=True)
    assert math.isinf(m.strides) and math.isnan(m.lock_fraction)


def test_solenoid_energy_is_toggles_times_pulse_energy(electrical):
    lock = electrical["lock_actuation"]
    pulse = lock.options.solenoid
    assert lock.pulse_energy == pulse.pulse_voltage_V * pulse.pulse_current_A * pulse.pulse_duration_s
    for j in ("knee", "ankle"):
        r = lock.joint(j)
        assert r.energy == r.toggles * lock.pulse_energy
    # the LPS locks engage (free -> armed) and release (locked -> free) once each per stride: the paper's
    # "toggled twice per stride"; armed -> locked is the ratchet catching by itself
    assert lock.knee.toggles == 2 and lock.ankle.toggles == 2
    whole = lock.motor_energy + lock.total_energy
    assert lock.fraction_of_total == pytest.approx(lock.total_energy / whole)
    assert 0.0 < lock.fraction_of_total < 0.05


def test_toggle_count_rules():
    def ev(src, dst, joint="knee"):
        return LockEvent(time=0.0, joint=joint, source=src, target=dst, cause="", load=0.0, angle=0.0)

    events = (ev("free", "armed"), ev("armed", "locked"), ev("locked", "free"), ev("free", "armed", "ankle"))
    assert count_toggles(events, "knee") == 2
    assert count_toggles(events, "knee", every_transition=True) == 3
    assert count_toggles(events, "ankle") == 1


def test_sea_design_has_no_lock_energy(rollout):
    design = sea_design()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        r = run_electrical(rollout(design), design, stages=("lock_actuation",))
    assert r["lock_actuation"].total_toggles == 0 and r["lock_actuation"].total_energy == 0.0


def test_options_reach_the_stages(rollout):
    design = default_design()
    big = SolenoidPulse(pulse_voltage_V=24.0, pulse_current_A=2.0, pulse_duration_s=0.05)
    opts = {"lock_actuation": LockActuationOptions(solenoid=big),
            "autonomy": AutonomyOptions(stride_length_m=2.0)}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        r = run_electrical(rollout(design), design, stages=("autonomy",), options=opts)
    assert r["lock_actuation"].pulse_energy == pytest.approx(2.4)
    assert r["autonomy"].stride_length == 2.0
    text = format_autonomy_table(r["autonomy"].summary(), r["lock_actuation"].summary())
    assert "2.400 J per toggle" in text and "with transfer" in text


def test_parts_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        builtin_battery().capacity_Ah = 3.0  # type: ignore[misc]


def test_replay_reports_the_contract_keys(tmp_path, capsys):
    import json

    from mjleg.cli import main

    out = tmp_path / "replay.json"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        assert main(["replay", "--json", str(out), "--battery-Wh", "60", "--steps-per-day", "4000"]) == 0
    text = capsys.readouterr().out
    for needle in ("Lock actuation", "Autonomy per charge", "Passive fallback", "shorted"):
        assert needle in text
    data = json.loads(out.read_text())
    assert {"autonomy", "lock_actuation", "passive_fallback"} <= set(data)
    a = data["autonomy"]
    assert a["options"]["battery"]["energy_Wh"] == 60.0 and a["options"]["usage"]["steps_per_day"] == 4000.0
    mode = a["with_transfer"]
    assert mode["strides"] == pytest.approx(a["usable_energy"] / mode["energy_per_stride"])
    assert data["lock_actuation"]["knee"]["toggles"] == 2
    assert data["passive_fallback"]["shorted"]["knee_holds"] is True
    assert main(["replay", "--solenoid-pulse", "12,0.8"]) == 2
