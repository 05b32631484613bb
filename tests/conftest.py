"""Shared fixtures: the default gait and rollouts of a few designs, computed once per test session."""

from __future__ import annotations

import functools

import pytest

from mjleg.params import Config, LegDesign, default_design
from mjleg.sim.gait import default_gait
from mjleg.sim.rollout import simulate_design


@pytest.fixture(scope="session")
def gait():
    return default_gait()


@functools.cache
def _rollout(design: LegDesign):
    return simulate_design(design, default_gait())


@pytest.fixture(scope="session")
def rollout():
    """``rollout(design)`` → StrideTrace, cached across the session."""
    return _rollout


def sea_design() -> LegDesign:
    """Pure SEA at both joints (knee stop off), for the closed-form comparison."""
    base = default_design()
    return LegDesign(
        knee=base.knee.replace(config=Config.SEA, parallel_stiffness=0.0, limit_stiffness=0.0),
        ankle=base.ankle.replace(config=Config.SEA, parallel_stiffness=0.0),
    )


def config_designs() -> dict[str, LegDesign]:
    """One design per (knee, ankle) configuration pair."""
    base = default_design()
    out = {}
    for kc in (Config.SEA, Config.LPS):
        for ac in (Config.SEA, Config.FSS, Config.LPS):
            kp = base.knee.parallel_stiffness if kc != Config.SEA else 0.0
            knee = base.knee.replace(config=kc, parallel_stiffness=kp)
            ankle = base.ankle.replace(
                config=ac,
                parallel_stiffness=0.0 if ac == Config.SEA else base.ankle.parallel_stiffness,
                engagement_angle=0.05 if ac == Config.FSS else base.ankle.engagement_angle,
            )
            out[f"knee-{kc.value}/ankle-{ac.value}"] = LegDesign(knee=knee, ankle=ankle)
    return out
