"""Timestep convergence of the rollout's electrical figures (issue 11, section 5).

Two discretisation artefacts used to bias the figures: the motor speed paired with a step's torque was the
semi-implicit Euler step-start velocity, half a step late (energy bias ≈ −I·∫θ̈²dt·h/2), and the reference's
second derivative came from a cubic spline through a series-torque target with kinks (one-sample feedforward
spikes where a parallel spring engages or releases, or the knee stop acts). Halving the step must
now leave the energy per stride and the raw (unfiltered) peak electrical power nearly unchanged, with and
without the gait filter, on the default design and on designs like the study's.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from mjleg.optimise.objective import joint_metrics
from mjleg.params import Config, LegDesign, default_design
from mjleg.sim.gait import FILTER_CUTOFF_HZ, default_gait
from mjleg.sim.model import build_model
from mjleg.sim.rollout import simulate

STEPS = (1e-3, 5e-4)


def study_like_designs() -> dict[str, LegDesign]:
    """Designs like the study's optima: soft series springs and high reductions at the ankle (EC30-4p)."""
    base = default_design()
    knee_sea = base.knee.replace(config=Config.SEA, series_stiffness=800.0, reduction=400.0,
                                 parallel_stiffness=0.0, limit_stiffness=500.0)
    knee_lps = base.knee.replace(config=Config.LPS, series_stiffness=800.0, reduction=400.0,
                                 parallel_stiffness=200.0, engagement_angle=math.radians(10.0),
                                 limit_stiffness=500.0)
    ankle = base.ankle
    # the study's knee SEA+FSS optima (EC30-4p, EC22-4p): the eq. 11 switch at speed reversals under load
    optima = (("EC30-4p", 668.1, 219.6, 636.8), ("EC22-4p", 393.4, 347.8, 480.4))
    study_knee = {motor: base.knee.replace(config=Config.SEA, motor=motor, series_stiffness=ks, reduction=n,
                                           parallel_stiffness=0.0, limit_stiffness=k2)
                  for motor, ks, n, k2 in optima}
    return {
        "default": base,
        **{f"study knee SEA+FSS {m}": LegDesign(knee=k, ankle=ankle) for m, k in study_knee.items()},
        "knee-sea/ankle-sea": LegDesign(knee=knee_sea, ankle=ankle.replace(
            config=Config.SEA, series_stiffness=400.0, reduction=500.0, parallel_stiffness=0.0)),
        "knee-lps/ankle-fss": LegDesign(knee=knee_lps, ankle=ankle.replace(
            config=Config.FSS, series_stiffness=300.0, reduction=600.0, parallel_stiffness=300.0,
            engagement_angle=math.radians(5.0))),
        "knee-lps/ankle-lps": LegDesign(knee=knee_lps, ankle=ankle.replace(
            config=Config.LPS, series_stiffness=278.0, reduction=604.0, parallel_stiffness=400.0,
            engagement_angle=math.radians(-10.0))),
    }


@functools.cache
def _metrics(filtered: bool, timestep: float) -> dict[str, dict[str, dict[str, float]]]:
    """``{design: {joint: metrics}}`` from one bank rollout of every design."""
    designs = study_like_designs()
    gait = default_gait(cutoff_hz=FILTER_CUTOFF_HZ if filtered else None)
    traces = simulate(build_model(list(designs.values()), timestep=timestep), gait)
    return {name: {j: joint_metrics(tr, d, j) for j in ("knee", "ankle")}
            for (name, d), tr in zip(designs.items(), traces, strict=True)}


@pytest.mark.parametrize("filtered", [False, True], ids=["paper-gait", "8Hz-gait"])
def test_electrical_energy_per_stride_converges_with_the_timestep(filtered):
    coarse, fine = (_metrics(filtered, h) for h in STEPS)
    for name in coarse:
        for joint in ("knee", "ankle"):
            e1, e2 = coarse[name][joint]["electrical_energy"], fine[name][joint]["electrical_energy"]
            # 0.5 % of the energy; a joint that nearly breaks even is held to 0.02 J instead.
            assert abs(e1 - e2) <= max(0.005 * abs(e2), 0.02), f"{name} {joint}: {e1:.3f} J → {e2:.3f} J"


@pytest.mark.parametrize("filtered", [False, True], ids=["paper-gait", "8Hz-gait"])
def test_raw_peak_electrical_power_converges_at_spring_kinks(filtered):
    coarse, fine = (_metrics(filtered, h) for h in STEPS)
    for name in ("knee-lps/ankle-fss", "knee-lps/ankle-lps", "default"):
        for joint in ("knee", "ankle"):
            p1 = coarse[name][joint]["peak_electrical_power_raw"]
            p2 = fine[name][joint]["peak_electrical_power_raw"]
            assert abs(p1 - p2) < 0.03 * p2, f"{name} {joint}: {p1:.1f} W → {p2:.1f} W"


def _spikiness(torque: np.ndarray) -> float:
    """Largest one-sample departure from the neighbours' mean, relative to the torque's range [-]."""
    departure = torque - 0.5 * (np.roll(torque, 1) + np.roll(torque, -1))
    return float(np.max(np.abs(departure)) / np.ptp(torque))


def test_motor_torque_has_no_isolated_one_sample_spikes():
    """A spike keeps its height when the step halves; a continuous torque's second difference shrinks."""
    designs = study_like_designs()
    gait = default_gait()
    spik = {}
    for h in STEPS:
        traces = simulate(build_model(list(designs.values()), timestep=h), gait)
        spik[h] = [_spikiness(tr.joint(j).motor_torque) for tr in traces for j in ("knee", "ankle")]
    for coarse, fine in zip(spik[STEPS[0]], spik[STEPS[1]], strict=True):
        assert fine < 0.6 * coarse or fine < 0.01, (coarse, fine)
