"""What the parallel spring's carriage costs MuJoCo's step: a bank of ankle-like units with the carriage DOF
and its lock/follow equalities (as ``models/actuation.xml``) against the same units whose parallel spring is a
tendon on the joint alone, its anchor moved through the dead band (a massless carriage, no constraint).

Run:  python benchmarks/bench_carriage_cost.py [--legs 40 160] [--steps 2000] [--repeats 5]

Prints, per bank size, the best of ``--repeats`` bare ``mj_step`` loops from ``mj_resetData`` for both models
and their ratio: the step cost the equalities add (the issue-35 floor: the C rollout is a bare loop's speed).
"""

from __future__ import annotations

import argparse
import time

import mujoco

_EQUALITY = 'solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"'


def units_xml(legs: int, *, carriage: bool) -> str:
    """An MJCF bank of ``legs`` units: prescribed hinge (1e12 armature), rotor, series spring, motor, and
    the parallel spring with a carriage and two equalities (``carriage``) or as a dead-band tendon on the
    hinge."""
    bodies, tendons, equalities, motors = [], [], [], []
    for i in range(legs):
        joint_c = f'<joint name="c{i}" axis="0 -1 0" armature="0.001"/>' if carriage else ""
        bodies.append(f'<body name="u{i}"><joint name="h{i}" axis="0 -1 0" armature="1e12"/>'
                      f'<joint name="r{i}" axis="0 -1 0" armature="1"/>{joint_c}'
                      '<inertial pos="0 0 0" mass="1e-9" diaginertia="1e-13 1e-13 1e-13"/></body>')
        tendons.append(f'<fixed name="sea{i}" stiffness="1000" springlength="0">'
                       f'<joint joint="r{i}" coef="1"/><joint joint="h{i}" coef="-1"/></fixed>')
        if carriage:
            tendons.append(f'<fixed name="lps{i}" stiffness="400" springlength="-10 0">'
                           f'<joint joint="h{i}" coef="1"/><joint joint="c{i}" coef="-1"/></fixed>')
            equalities.append(f'<joint joint1="c{i}" polycoef="0 0 0 0 0" active="true" {_EQUALITY}/>'
                              f'<joint joint1="c{i}" joint2="h{i}" polycoef="0 1 0 0 0" active="false" '
                              f'{_EQUALITY}/>')
        else:
            tendons.append(f'<fixed name="lps{i}" stiffness="400" springlength="-10 0.05">'
                           f'<joint joint="h{i}" coef="1"/></fixed>')
        motors.append(f'<general joint="r{i}" gear="100" gainprm="1" biastype="affine" '
                      'biasprm="0 -1 -0.1"/>')
    return ('<mujoco><option timestep="0.001" integrator="Euler" solver="PGS" iterations="50" '
            f'tolerance="1e-10"/><worldbody>{"".join(bodies)}</worldbody><tendon>{"".join(tendons)}</tendon>'
            f'<equality>{"".join(equalities)}</equality><actuator>{"".join(motors)}</actuator></mujoco>')


def bare_seconds(xml: str, steps: int, repeats: int) -> float:
    """Best of ``repeats`` bare ``mj_step`` loops of ``steps`` steps from ``mj_resetData`` [s]."""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    best = float("inf")
    for _ in range(repeats):
        mujoco.mj_resetData(m, d)
        t0 = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(m, d)
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--legs", type=int, nargs="+", default=[40, 160])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    for legs in args.legs:
        with_carriage = bare_seconds(units_xml(legs, carriage=True), args.steps, args.repeats)
        without = bare_seconds(units_xml(legs, carriage=False), args.steps, args.repeats)
        print(f"{legs:4d} units: with carriage and equalities {1e3 * with_carriage:7.1f} ms, as a tendon "
              f"{1e3 * without:7.1f} ms per {args.steps} steps: ratio {without / with_carriage:.2f}")


if __name__ == "__main__":
    main()
