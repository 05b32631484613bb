"""Plugin pipeline: registry, entry-point discovery, dependency ordering, errors, trace-file output."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from importlib import metadata

import numpy as np
import pytest
from synthetic_trace import design, stride

from mjleg.electrical import pipeline as plugins
from mjleg.electrical.energy import (
    DEFAULT_STAGES,
    SUMMARY_KEY,
    format_energy_table,
    run_electrical,
    summary_dict,
    trace_extra,
)
from mjleg.electrical.pipeline import PipelineContext, ResultBase, StageBase
from mjleg.errors import MotorError, PluginError
from mjleg.sim.trace import StrideTrace

BUILTIN = {"drivetrain", "motor", "thermal", "supply", "energy", "lock_actuation", "autonomy"}


@dataclasses.dataclass(frozen=True, kw_only=True)
class ToyResult(ResultBase):
    battery_power: np.ndarray
    energy: float


@dataclasses.dataclass(frozen=True, kw_only=True)
class ToyOptions:
    efficiency: float = 0.5


class ToyBattery(StageBase):
    """A user's battery model: needs the motor stage, reports its own quantity."""

    name = "toy_battery"
    requires = ("motor",)
    provides = ("battery_power",)
    options_type = ToyOptions

    def run(self, context: PipelineContext) -> ToyResult:
        opts = context.options_for(self)
        m = context.result("motor")
        p = (m.knee.electrical_power + m.ankle.electrical_power) / opts.efficiency
        dt = context.trace.period / p.size
        return ToyResult(battery_power=p, energy=float(np.sum(p) * dt))


@pytest.fixture
def toy():
    stage = plugins.register(ToyBattery())
    yield stage
    plugins.unregister("toy_battery")


def test_builtin_stages_come_from_the_entry_point_group():
    names = {ep.name for ep in metadata.entry_points(group=plugins.ENTRY_POINT_GROUP)}
    assert BUILTIN <= names
    assert BUILTIN <= set(plugins.available())
    assert plugins.get("supply").requires == ("motor",)


def test_core_imports_no_stage_by_name():
    code = (
        "import sys, mjleg.electrical.pipeline, mjleg.electrical.energy; "
        "print([m for m in ('mjleg.electrical.drivetrain', 'mjleg.electrical.motor', "
        "'mjleg.electrical.thermal', 'mjleg.electrical.supply', 'mjleg.electrical.metrics') "
        "if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_dependencies_are_added_and_ordered():
    order = plugins.resolve_order(["energy", "thermal"])
    assert order == ("drivetrain", "motor", "energy", "thermal")
    assert order.index("motor") > order.index("drivetrain")


def test_missing_dependency_is_named():
    class Needy(StageBase):
        name = "needy"
        requires = ("battery_model_x",)

        def run(self, context):  # pragma: no cover - never runs
            raise AssertionError

    with pytest.raises(PluginError, match="stage 'needy' requires stage 'battery_model_x'"):
        plugins.resolve_order(["needy"], stages={"needy": Needy()})


def test_cycle_and_unknown_stage_are_refused():
    class A(StageBase):
        name, requires = "a", ("b",)

        def run(self, context):  # pragma: no cover
            raise AssertionError

    class B(StageBase):
        name, requires = "b", ("a",)

        def run(self, context):  # pragma: no cover
            raise AssertionError

    with pytest.raises(PluginError, match="cycle"):
        plugins.resolve_order(["a"], stages={"a": A(), "b": B()})
    with pytest.raises(PluginError, match="unknown stage 'nope'"):
        plugins.get("nope")


def test_user_stage_runs_after_its_dependency(toy):
    res = plugins.run_pipeline(stride(), design(), ["toy_battery"], options={"toy_battery": ToyOptions()})
    assert res.order == ("drivetrain", "motor", "toy_battery")
    total = res["motor"].knee.electrical_power + res["motor"].ankle.electrical_power
    np.testing.assert_allclose(res["toy_battery"].battery_power, total / 0.5)
    assert "toy_battery/battery_power" in res.arrays()
    assert res.summary()["toy_battery"]["energy"] == pytest.approx(res["toy_battery"].energy)


def test_registering_a_taken_name_needs_replace(toy):
    with pytest.raises(PluginError, match="already registered"):
        plugins.register(ToyBattery())
    assert plugins.register(ToyBattery(), replace=True).name == "toy_battery"


def test_wrong_options_are_refused(toy):
    with pytest.raises(PluginError, match="options for stage 'toy_battery' must be ToyOptions"):
        plugins.run_pipeline(stride(), design(), ["toy_battery"], options={"toy_battery": 3})
    with pytest.raises(PluginError, match="do not run"):
        plugins.run_pipeline(stride(), design(), ["motor"], options={"supply": ToyOptions()})


def test_entry_point_discovery_of_a_third_party_package(tmp_path, monkeypatch):
    pkg = tmp_path / "thirdparty_battery.py"
    pkg.write_text(
        "from mjleg.electrical.pipeline import StageBase\n"
        "class Stage(StageBase):\n"
        "    name = 'ext_battery'\n"
        "    requires = ('motor',)\n"
        "    def run(self, context):\n"
        "        raise RuntimeError\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    fake = [metadata.EntryPoint(name="ext_battery", value="thirdparty_battery:Stage", group="mjleg.plugins")]
    real = metadata.entry_points
    monkeypatch.setattr(plugins.metadata, "entry_points", lambda group: fake + list(real(group=group)))
    try:
        loaded = plugins.discover(reload=True)
        assert "ext_battery" in loaded
        assert plugins.get("ext_battery").requires == ("motor",)
        bad = [
            metadata.EntryPoint(name="other_name", value="thirdparty_battery:Stage", group="mjleg.plugins")
        ]
        monkeypatch.setattr(plugins.metadata, "entry_points", lambda group: bad)
        with pytest.raises(PluginError, match="names must match"):
            plugins.discover(reload=True)
    finally:
        plugins.unregister("ext_battery")


def test_unknown_motor_in_design_names_the_joint():
    d = design()
    d = d.replace_joint(d.ankle.replace(motor="EC99"))
    with pytest.raises(MotorError, match="ankle.motor: unknown motor 'EC99'"):
        run_electrical(stride(), d)


def test_trace_file_carries_the_new_quantities(tmp_path):
    tr = stride()
    res = run_electrical(tr, design())
    assert set(res.order) == BUILTIN == set(DEFAULT_STAGES)
    path = tr.save(tmp_path / "t.npz", extra=trace_extra(res))
    with np.load(path) as z:
        np.testing.assert_allclose(z["motor/ankle/current"], res["motor"].ankle.current)
        np.testing.assert_allclose(
            z["supply/with_transfer/capacitor_voltage"], res["supply"].with_transfer.capacitor_voltage
        )
        summary = json.loads(bytes(z[SUMMARY_KEY]).decode())
    assert summary["gearhead_ratio_basis"] == "gearhead"
    assert summary["energy"]["knee"]["electrical_energy"] == pytest.approx(
        res["energy"].knee.electrical_energy
    )
    StrideTrace.load(path)  # extra arrays do not disturb loading


def test_energy_table_reports_every_figure():
    res = run_electrical(stride(), design())
    text = format_energy_table(res)
    for word in (
        "knee",
        "ankle",
        "E_elec",
        "E_mech",
        "peak p_e",
        "RMS tau",
        "peak u",
        "T_w peak/max",
        "with transfer",
        "without transfer",
        "E_batt",
        "RMS i_batt",
        "u_cap range",
        "strides",
        "drift",
        "looked up at the gearhead ratio",
    ):
        assert word in text, word
    s = summary_dict(res)
    json.dumps(s, allow_nan=False)
    assert s["stages"] == list(res.order)
