"""The objective's metrics of a whole bank (:func:`mjleg.optimise.particle_metrics.bank_metrics`) are each
leg's own: equal to the one-trace metrics, whatever legs stand beside it (other designs, another motor, a
failed rollout), and the batched periodic thermal orbit equals the one-profile solution row by row."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest

from mjleg.electrical.drivetrain import DrivetrainOptions
from mjleg.electrical.motor import MotorModelOptions
from mjleg.electrical.options import ElectricalOptions
from mjleg.electrical.thermal import (
    ThermalNetwork,
    ThermalOptions,
    periodic_steady_state,
    periodic_winding_peaks,
)
from mjleg.motors import get_motor
from mjleg.optimise.objective import make_problem
from mjleg.optimise.particle_metrics import METRICS, JointMetrics, bank_metrics, joint_metrics
from mjleg.sim.gait import default_gait
from mjleg.sim.model import build_model
from mjleg.sim.rollout import RolloutSettings, simulate

#: Every option that changes an array formula of the metrics, switched away from the paper's.
OTHER_OPTIONS = ElectricalOptions(
    drivetrain=DrivetrainOptions(gearhead_inertia=True, viscous_friction=True, efficiency_mode="divisor"),
    motor_model=MotorModelOptions(inductance=True),
)


@pytest.fixture(scope="module")
def bank() -> tuple[list, list]:
    """Six random ankle LPS designs, half of them on another motor, rolled out in one bank (2 ms)."""
    problem = make_problem("ankle", "lps", timestep=2e-3)
    rng = np.random.default_rng(3)
    s = problem.space
    designs = [s.to_leg(s.lower + rng.uniform(size=s.dimensions) * (s.upper - s.lower)) for _ in range(6)]
    for i in (1, 4):
        designs[i] = dataclasses.replace(designs[i], ankle=dataclasses.replace(designs[i].ankle,
                                                                               motor="EC22_4p"))
    lm = build_model(designs, timestep=2e-3, dynamics_only=True, joints=("ankle",), units_only=True)
    traces = simulate(lm, default_gait(), settings=RolloutSettings(max_strides=1))
    return designs, traces


def _same(a: dict[str, float], b: dict[str, float]) -> None:
    assert list(a) == list(b)
    for key in a:
        if math.isinf(a[key]):
            assert b[key] == a[key], key
        else:
            assert b[key] == pytest.approx(a[key], rel=1e-14, abs=1e-300), key


@pytest.mark.parametrize("options", [None, OTHER_OPTIONS], ids=["paper", "other options"])
def test_a_banks_metrics_are_each_legs_own(bank, options) -> None:
    designs, traces = bank
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        together = bank_metrics(traces, designs, "ankle", options=options)
        reversed_bank = bank_metrics(traces[::-1], designs[::-1], "ankle", options=options)[::-1]
        for i, (trace, design) in enumerate(zip(traces, designs, strict=True)):
            alone = joint_metrics(trace, design, "ankle", options=options)
            assert set(alone) == set(METRICS)
            _same(alone, together[i])
            _same(alone, reversed_bank[i])
    # the two motors give different figures for the same kind of design: the groups did not mix
    assert together[1]["peak_voltage"] != together[0]["peak_voltage"]


def test_a_failed_rollout_in_a_bank_costs_only_its_own_leg(bank) -> None:
    designs, traces = bank
    ankle = traces[2].ankle
    broken = dataclasses.replace(traces[2], ankle=dataclasses.replace(
        ankle, motor_torque=np.where(np.arange(ankle.motor_torque.size) == 7, np.nan, ankle.motor_torque)))
    rows = JointMetrics().bank([*traces[:2], broken, *traces[3:]], designs, "ankle")
    assert all(math.isinf(rows[2][k]) for k in METRICS if k != "reduction")
    assert rows[2]["reduction"] == designs[2].ankle.reduction
    for i in (0, 1, 3, 4, 5):
        _same(joint_metrics(traces[i], designs[i], "ankle"), rows[i])
    with pytest.raises(ValueError, match="6 traces but 5 designs"):
        bank_metrics(traces, designs[:5], "ankle")


def test_the_batched_thermal_orbit_is_each_profiles_own() -> None:
    """Row by row the peak equals :func:`periodic_steady_state`'s, including a row whose expm needs squarings
    (large current) beside rows that do not, and a runaway row (inf)."""
    net = ThermalNetwork.from_motor(get_motor("EC30_4p"), ThermalOptions())
    t = np.linspace(0.0, 1.0, 40, endpoint=False)
    # i² [A²]: a sine, 4 and 200 (finite; 200 needs one squaring at 50 ms blocks), 2500 (runaway), 1e10
    # (overflows)
    rows = np.array([(3.0 * np.sin(2 * np.pi * t)) ** 2, np.full(40, 4.0), np.full(40, 200.0),
                     np.full(40, 2.5e3), (1e5 * np.cos(np.pi * t)) ** 2])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        peaks = periodic_winding_peaks(net, rows, 0.05)
        for q, peak in zip(rows, peaks, strict=True):
            orbit = periodic_steady_state(net, q, 0.05, start=np.full(2, 25.0), tolerance=None)
            expected = float(np.max(orbit.states[:, 0]))
            if math.isinf(expected):
                assert math.isinf(peak)
            else:
                assert peak == pytest.approx(expected, rel=1e-13)
    assert np.all(np.isfinite(peaks[:3])) and np.all(np.isinf(peaks[3:]))
    assert peaks[2] > 400.0  # the squared row
