"""Results outside the model's validity are flagged with their cause; divergence never reaches an output."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from synthetic_trace import design as synthetic_design
from synthetic_trace import stride

from mjleg.cli import main
from mjleg.cli.replay import format_replay_table, replay_summary
from mjleg.electrical import pipeline as plugins
from mjleg.electrical.energy import format_energy_table, run_electrical, summary_dict
from mjleg.electrical.pipeline import PipelineContext, ResultBase, StageBase
from mjleg.electrical.thermal import ThermalOptions, thermal_joint
from mjleg.electrical.validity import (
    EngagementRangeWarning,
    _efficiency_flags,
    engagement_flags,
    validity_flags,
)
from mjleg.errors import DivergenceError
from mjleg.motors import get_motor
from mjleg.params import Config, default_design
from mjleg.sim.rollout import simulate_design


def test_every_flag_crosses_its_limit_and_says_why(rollout):
    d = default_design()
    result = run_electrical(rollout(d), d)
    flags = validity_flags(result)
    for f in flags:
        assert f.cause and (f.value > f.limit if f.quantity != "bus_voltage" else f.value < f.limit)
    summary = summary_dict(result)
    assert summary["validity"]["valid"] is (not flags)
    assert len(summary["validity"]["flags"]) == len(flags)


def test_winding_above_insulation_class_and_engagement_outside_range_are_flagged(tmp_path, capsys, gait):
    js = tmp_path / "s.json"
    # an ankle LPS engagement angle far above the ankle's range: the spring never loads and the EC30 overheats
    d = default_design()
    with pytest.warns(EngagementRangeWarning, match=r"ankle.engagement_angle = 68\.8° \(lps\) is outside the "
                                                    r"gait's ankle range of motion \[-\d+\.\d°, \d+\.\d°\]"):
        engagement_flags(d.replace_joint(d.ankle.replace(engagement_angle=1.2)), gait)
    assert main(["replay", "--set", "ankle.engagement_angle=1.2", "--json", str(js)]) == 0
    out = capsys.readouterr().out
    flags = {f["quantity"]: f for f in json.loads(js.read_text())["validity"]["flags"]}
    winding = flags["winding_temperature"]
    assert winding["where"] == "ankle" and winding["value"] > winding["limit"] == 155.0
    assert "insulation class" in winding["cause"]
    assert flags["engagement_angle"]["value"] == pytest.approx(math.degrees(1.2))
    assert "OUTSIDE THE MODEL'S VALIDITY" in out and "/ 155 OVER !" in out


def test_bus_power_beyond_the_battery_and_runaway_are_flagged():
    d = default_design()
    d = d.replace_joint(d.knee.replace(engagement_angle=-1.5))  # the knee spring is loaded all stride
    result = run_electrical(simulate_design(d, _gait()), d)
    flags = {(f.quantity, f.where): f for f in validity_flags(result)}
    bus = flags[("bus_power", "supply without transfer")]
    o = result["supply"].options
    assert bus.limit == pytest.approx((o.battery_voltage_V - o.diode_threshold_V) ** 2
                                      / (4 * o.supply_resistance_ohm))
    assert bus.value > bus.limit
    assert math.isinf(flags[("winding_temperature", "knee")].value)
    table = format_energy_table(result)
    assert "bus_power" in table and "runaway" in table
    json.dumps(summary_dict(result), allow_nan=False)  # no NaN or inf reaches the JSON


def test_negative_efficiency_is_flagged_with_the_net_work():
    (flag,) = _efficiency_flags({"energy": {"global_efficiency": -0.5, "theoretical_minimum": -2.0}})
    assert flag.quantity == "global_efficiency" and "net joint work is negative (-2 J)" in flag.cause
    assert _efficiency_flags({"energy": {"global_efficiency": 0.3, "theoretical_minimum": 4.0}}) == []


def test_engagement_inside_the_range_is_not_flagged(gait):
    assert engagement_flags(default_design(), gait) == ()
    d = default_design()
    with pytest.warns(EngagementRangeWarning, match=r"knee.engagement_angle = 80\.2° \(lps\)"):
        engagement_flags(d.replace_joint(d.knee.replace(engagement_angle=1.4)), gait)
    d = default_design()
    fss = d.replace_joint(d.ankle.replace(config=Config.FSS, engagement_angle=-1.0))
    (flag,) = engagement_flags(fss, gait, warn=False)
    assert "loaded over the whole stride" in flag.cause


# ------------------------------------------------------------------------------------------- divergence


def _gait():
    from mjleg.sim.gait import default_gait

    return default_gait()


def test_thermal_overflow_is_a_runaway_not_a_linalg_error():
    motor = get_motor("EC30-4p")
    with pytest.warns(RuntimeWarning, match="runaway"):
        tj = thermal_joint(motor, np.full(100, 1e160), 1e-3, ThermalOptions())
    assert tj.runaway and math.isinf(tj.peak_winding_temperature)


def test_rollout_divergence_names_the_design_and_the_step():
    d = default_design()
    d = d.replace_joint(d.knee.replace(series_stiffness=1e6, reduction=2.0))
    message = (r"rollout diverged: MuJoCo found a bad qacc .* at step \d+ of the stride grid "
               r"\(.*t = -?\d\.\d{4} s\).*design: knee: lps EC30_4p series_stiffness=1e\+06 reduction=2")
    with pytest.raises(DivergenceError, match=message):
        simulate_design(d, _gait(), timestep=0.005)


@dataclasses.dataclass(frozen=True, kw_only=True)
class _BadResult(ResultBase):
    power: np.ndarray


class _Diverging(StageBase):
    name = "diverging"
    requires = ("motor",)
    provides = ("power",)

    def run(self, context: PipelineContext) -> _BadResult:
        p = np.array(context.result("motor").knee.electrical_power, dtype=float)
        p[300:] = np.nan  # a user's plugin blowing up part-way
        return _BadResult(power=p)


def test_plugin_divergence_names_stage_sample_time_and_design():
    plugins.register(_Diverging())
    try:
        trace = stride()
        with pytest.raises(DivergenceError, match=r"stage 'diverging': power is not finite from sample 300 "
                                                  r"\(t = 0\.3000 s of the stride\).*design: knee:"):
            run_electrical(trace, synthetic_design(), stages=("diverging",))
    finally:
        plugins.unregister("diverging")


def test_not_applicable_arrays_are_not_divergence():
    trace = stride()
    result = run_electrical(trace, synthetic_design())  # without transfer: the capacitor arrays are all NaN
    assert np.isnan(result["supply"].without_transfer.capacitor_voltage).all()


def test_optimiser_bank_gives_a_diverging_particle_nan_metrics():
    from mjleg.optimise.evaluator import _Bank
    from mjleg.optimise.objective import joint_metrics
    from mjleg.optimise.space import default_space

    space = default_space("knee", "sea")
    names = space.names
    good = 0.5 * (space.lower + space.upper)
    bad = good.copy()
    bad[names.index("series_stiffness")], bad[names.index("reduction")] = 1e6, 2.0
    bank = _Bank(space, _gait(), 0.002, 1, 3, joint_metrics)
    rows, _ = bank.run(np.array([bad, good, good]))
    assert rows[0] and all(math.isnan(v) for v in rows[0].values())
    assert rows[1] == rows[2]
    assert all(math.isfinite(v) for k, v in rows[1].items() if k != "periodicity_residual")
    # at 5 ms even the middle of the knee SEA bounds diverges: every particle infeasible, no endless rerun
    rows, traces = _Bank(space, _gait(), 0.005, 1, 2, joint_metrics).run(np.array([bad, good]))
    assert rows == [{}, {}] and traces == []


# ------------------------------------------------------------------------------------------ replay table


def test_lps_joint_without_lock_event_is_not_called_unlockable(rollout):
    d = default_design()
    summary = replay_summary(rollout(d))
    summary["joints"]["knee"]["lock_events"] = []
    text = format_replay_table(summary)
    assert "knee: none (the lock did not switch during the stride)" in text
    assert "no lockable spring" not in text
    summary["joints"]["knee"]["config"] = "sea"
    assert "knee: none (no lockable spring)" in format_replay_table(summary)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # runaway, saturation, overload: flagged below
def test_a_depleted_capacitor_is_flagged_in_table_and_json_not_refused(tmp_path, capsys):
    """A knee SEA drawn from the optimiser's bounds (EC30-4p at N_red = 1248, tests/depleting_design.toml)
    asks the bus for tens of kW: the ultracapacitor runs empty. replay still answers (exit 0) with the
    mechanical results, and the with-transfer supply is a flag with the stride and time, its energies and
    autonomy null, not numbers."""
    design = Path(__file__).parent / "depleting_design.toml"
    js = tmp_path / "s.json"
    assert main(["replay", str(design), "--no-fallback", "--json", str(js)]) == 0
    out = capsys.readouterr().out
    summary = json.loads(js.read_text())
    (flag,) = [f for f in summary["validity"]["flags"] if f["quantity"] == "capacitor_depleted"]
    mode = summary["electrical"]["supply"]["with_transfer"]
    assert mode["depleted"] is True and f"stride {mode['depleted_stride']}" in flag["cause"]
    assert flag["where"] == "supply with transfer" and flag["value"] > flag["limit"]
    assert mode["battery_energy"] is None and mode["battery_rms_current"] is None
    assert summary["electrical"]["autonomy"]["with_transfer"]["strides"] is None
    assert summary["electrical"]["supply"]["without_transfer"]["depleted"] is False
    (row,) = [line for line in out.splitlines() if line.startswith("with transfer ")]
    assert "depleted !" in row and "empty in stride" in row
    assert not any(ch.isdigit() for ch in row.split("empty in stride")[0])  # no energy printed as a number
    assert "capacitor_depleted" in out.split("OUTSIDE THE MODEL'S VALIDITY")[1]
