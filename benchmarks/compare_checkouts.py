"""The strides of this checkout against another checkout's, on one design per configuration and the fallback.

Run:  python benchmarks/compare_checkouts.py OTHER_CHECKOUT

Per (knee, ankle) configuration pair (the built-in design with each joint switched to SEA, FSS or LPS) and for
the built-in design's shorted fallback: each joint's motor work ``∫|τ ω| dt`` [J] and peak motor torque [N·m]
in both checkouts, their relative difference, and whether every lock event fell on the same sample. The other
checkout runs in a subprocess with ``PYTHONPATH`` on it (any checkout whose ``simulate_design`` and
``passive_model`` have today's signatures).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

_MEASURE = r"""
import json, warnings
import numpy as np
from mjleg.params import Config, LegDesign, default_design
from mjleg.sim.fallback import passive_model
from mjleg.sim.gait import default_gait
from mjleg.sim.rollout import RolloutSettings, simulate, simulate_design

warnings.simplefilter("ignore")
gait, base, out = default_gait(), default_design(), {}


def record(name, trace, torque):
    for j in ("knee", "ankle"):
        jt = trace.joint(j)
        tau = torque(jt)
        out[f"{name} {j}"] = [float(np.sum(np.abs(tau * jt.motor_speed)) * trace.timestep),
                              float(np.max(np.abs(tau))),
                              [round(e.time, 6) for e in trace.events if e.joint == j]]


for kc in (Config.SEA, Config.LPS):
    for ac in (Config.SEA, Config.FSS, Config.LPS):
        kp = base.knee.parallel_stiffness if kc != Config.SEA else 0.0
        knee = base.knee.replace(config=kc, parallel_stiffness=kp)
        ankle = base.ankle.replace(config=ac, parallel_stiffness=0.0 if ac == Config.SEA
                                   else base.ankle.parallel_stiffness,
                                   engagement_angle=0.05 if ac == Config.FSS else base.ankle.engagement_angle)
        trace = simulate_design(LegDesign(knee=knee, ankle=ankle), gait)
        record(f"knee-{kc.value}/ankle-{ac.value}", trace, lambda jt: jt.motor_torque)
shorted = passive_model(base, winding="shorted")
fallback = simulate(shorted, gait, settings=RolloutSettings(drivers_off=True))[0]
record("fallback (shorted)", fallback, lambda jt: jt.series_torque / jt.reduction)
print(json.dumps(out))
"""


def _measure(checkout: Path) -> dict[str, list]:
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    done = subprocess.run([sys.executable, "-c", _MEASURE], env=env, capture_output=True,  # noqa: S603
                          text=True, check=True, cwd=checkout)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _relative(new: float, old: float) -> float:
    return (new - old) / old if old else 0.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("other", type=Path, help="the other checkout (a git worktree)")
    args = parser.parse_args()
    here = _measure(Path(__file__).resolve().parents[1])
    other = _measure(args.other.resolve())
    print(f"{'configuration, joint':32s} {'motor work':>11s} {'rel. change':>12s} {'peak torque':>12s} "
          f"{'rel. change':>12s}  lock events")
    for key, (work, peak, events) in other.items():
        w, p, e = here[key]
        same = "same samples" if e == events else "DIFFER"
        print(f"{key:32s} {work:9.4f} J {_relative(w, work):+12.2e} {peak:10.4f} Nm "
              f"{_relative(p, peak):+12.2e}  {same}")


if __name__ == "__main__":
    main()
