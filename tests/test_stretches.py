"""The C stretches of the rollout against a step-by-step oracle: one ``mj_step`` per sample from the hinges
put on the gait, the lock machine observing every sample, and MuJoCo's own force arrays checked against what
the stretches read off the states. Random designs of every configuration, whole leg and units, one joint and
two, the passive fallback."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import mjleg.sim.rollout as rollout_module
from mjleg.optimise.objective import make_problem
from mjleg.params import Config, default_design
from mjleg.sim.bank import BankStepper
from mjleg.sim.fallback import passive_model
from mjleg.sim.gait import default_gait
from mjleg.sim.model import build_model
from mjleg.sim.rollout import RolloutSettings, contact_schedule, simulate
from mjleg.sim.stretches import StretchRows

_STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS


class StepByStep(BankStepper):
    """The oracle: one ``mj_step`` per sample, hinges back on the gait before every step, the lock machine
    stepped at every sample; MuJoCo's ``qfrc_spring`` and ``actuator_force`` of each step are compared with
    the stretch recording's."""

    def run(self, k0, k1, stride_time0, progression, *, record=False):
        self.steps += k1 - k0
        m, d, ix, lay = self.m, self.d, self.ix, self.layout
        size = lay.state_size
        for k in range(k0, k1):
            self._on_gait(k)
            d.ctrl[ix.actuator] = self.ctrl[k]
            d.qfrc_applied[:] = 0.0
            d.qfrc_applied[ix.hinge_dof] = self._hinge_force[k]
            if m.nmocap:
                d.mocap_pos[self._mocap] = self.motion.thigh_pos[k] + np.array([progression, 0.0, 0.0])
                d.mocap_quat[self._mocap] = self.motion.thigh_quat[k]
            before = np.empty((1, size))
            mujoco.mj_getState(m, d, before[0], _STATE)
            mujoco.mj_step(m, d)
            after = np.empty((1, size))
            mujoco.mj_getState(m, d, after[0], _STATE)
            self._store(StretchRows(start=before, end=after, layout=lay), k, record=True)
            scale = 1e-9 * (1.0 + np.max(np.abs(d.qfrc_spring)))
            assert np.max(np.abs(-d.qfrc_spring[ix.carriage_dof] - self.rec.parallel[k])) < scale
            assert np.max(np.abs(-d.qfrc_spring[ix.rotor_dof] - self.rec.series[k])) < scale
            np.testing.assert_allclose(self.rec.motor_force[k], d.actuator_force[ix.actuator], rtol=1e-9,
                                       atol=1e-12)
            if self.seen_contacts is not None:
                self._lock_step(k, stride_time0, record=record)


def _both(monkeypatch, lm_factory, gait, settings):
    """Traces of the same bank from the stretches and from the oracle."""
    contacts = contact_schedule(gait)
    fast = simulate(lm_factory(), gait, settings=settings, contacts=contacts)
    with monkeypatch.context() as patch:
        patch.setattr(rollout_module, "BankStepper", StepByStep)
        slow = simulate(lm_factory(), gait, settings=settings, contacts=contacts)
    return fast, slow


def _same(fast, slow, *, rtol=1e-9):
    for a, b in zip(fast, slow, strict=True):
        assert a.steps_simulated == b.steps_simulated
        assert [(e.time, e.joint, e.source, e.target) for e in a.events] == \
               [(e.time, e.joint, e.source, e.target) for e in b.events]
        for j in a.joints:
            x, y = a.joint(j), b.joint(j)
            np.testing.assert_array_equal(x.lock_state, y.lock_state)
            for name in ("motor_torque", "motor_speed", "series_torque", "parallel_torque", "limit_torque"):
                u, v = getattr(x, name), getattr(y, name)
                assert np.max(np.abs(u - v)) <= rtol * max(np.max(np.abs(v)), 1e-9), f"{j}.{name}"
            work = np.sum(x.motor_torque * x.motor_speed), np.sum(y.motor_torque * y.motor_speed)
            assert abs(work[0] - work[1]) <= rtol * np.sum(np.abs(y.motor_torque * y.motor_speed))


def _random(joint: str, actuator: str, n: int, seed: int):
    problem = make_problem(joint, actuator)
    rng = np.random.default_rng(seed)
    s = problem.space
    return [s.to_leg(row) for row in s.lower + rng.uniform(size=(n, s.dimensions)) * (s.upper - s.lower)]


@pytest.mark.parametrize(("joint", "actuator"), [("knee", "sea"), ("knee", "lps"), ("ankle", "sea"),
                                                 ("ankle", "fss"), ("ankle", "lps")])
def test_units_banks_match_the_step_by_step_oracle(monkeypatch, joint, actuator):
    designs = _random(joint, actuator, 6, seed=len(joint) + len(actuator))
    settings = RolloutSettings(max_strides=2)
    fast, slow = _both(monkeypatch, lambda: build_model(designs, units_only=True, joints=(joint,)),
                       default_gait(), settings)
    _same(fast, slow)


def test_a_two_joint_units_bank_matches_the_oracle(monkeypatch):
    designs = [default_design(), *_random("ankle", "lps", 3, seed=11)]
    fast, slow = _both(monkeypatch, lambda: build_model(designs, units_only=True), default_gait(),
                       RolloutSettings(max_strides=2))
    _same(fast, slow)


def test_the_whole_leg_with_both_lps_units_matches_the_oracle(monkeypatch):
    designs = [default_design(), *_random("ankle", "lps", 2, seed=3)]
    fast, slow = _both(monkeypatch, lambda: build_model(designs, dynamics_only=True), default_gait(),
                       RolloutSettings())
    assert any(e.target == "locked" for e in fast[0].events)
    _same(fast, slow)


def test_the_passive_fallback_matches_the_oracle(monkeypatch):
    design = default_design()
    assert design.ankle.config is Config.LPS
    fast, slow = _both(monkeypatch, lambda: passive_model(design, winding="shorted"), default_gait(),
                       RolloutSettings(drivers_off=True))
    _same(fast, slow)


def test_the_hinges_follow_the_gait_and_the_knee_stop_is_its_closed_form():
    design = default_design()
    trace = simulate(build_model(design), default_gait())[0]
    for j in ("knee", "ankle"):
        assert np.max(np.abs(trace.joint(j).tracking_error)) < 1e-10
    knee = trace.knee
    closed = design.knee.limit_stiffness * np.maximum(design.knee.limit_angle - knee.angle, 0.0)
    assert np.max(np.abs(knee.limit_torque - closed)) < 1e-9 * np.max(closed)


@pytest.mark.parametrize("drivers_off", [False, True])
def test_the_periodicity_residual_compares_two_different_strides(drivers_off):
    """Two measured strides of a rollout that is still settling differ: the residual is the motor torque's
    change from one to the next, never a stride compared with itself."""
    design = default_design()
    settings = RolloutSettings(max_strides=2, drivers_off=drivers_off)
    lm = passive_model(design, winding="open") if drivers_off else build_model(design)
    trace = simulate(lm, default_gait(), settings=settings)[0]
    assert trace.strides_run == 3
    assert 0.0 < trace.periodicity_residual < 100.0  # N·m; the fallback is still settling (~6 N·m)
