"""Timestep convergence of the electrical figures (docs/model.md, "Discretisation"): 1 ms vs 0.5 ms.

    python benchmarks/convergence_table.py [--study runs/study]

Prints, per design, joint and gait treatment (paper = unfiltered + centred differences, 8 Hz = filtered), the
electrical energy per stride and the raw and 10 ms-filtered peak electrical power at both steps. The designs:
the embedded default, hand-made variants of it (soft springs, kinks), and with ``--study DIR`` the best design
of every case of that study (its ``study.json``), on the case's joint.
"""

from __future__ import annotations

import argparse
import json
import math
import warnings
from pathlib import Path

from mjleg.optimise.objective import joint_metrics
from mjleg.params import LegDesign, default_design
from mjleg.sim.gait import FILTER_CUTOFF_HZ, default_gait
from mjleg.sim.rollout import simulate_design


def designs() -> dict[str, tuple[object, tuple[str, ...]]]:
    d = default_design()

    def ankle(**k: object):  # noqa: ANN202
        return d.replace_joint(d.ankle.replace(**k)), ("ankle",)

    def knee(**k: object):  # noqa: ANN202
        return d.replace_joint(d.knee.replace(**k)), ("knee",)

    return {
        "default": (d, ("knee", "ankle")),
        "ankle SEA": ankle(config="sea", series_stiffness=400.0, reduction=500.0),
        "ankle FSS": ankle(config="fss", series_stiffness=300.0, reduction=600.0, parallel_stiffness=300.0,
                           engagement_angle=math.radians(5)),
        "ankle LPS": ankle(config="lps", series_stiffness=278.0, reduction=604.0, parallel_stiffness=400.0,
                           engagement_angle=math.radians(-10)),
        "ankle LPS soft": ankle(config="lps", series_stiffness=194.0, reduction=333.0,
                                parallel_stiffness=400.0, engagement_angle=math.radians(-20)),
        "knee SEA+stop": knee(config="sea", series_stiffness=800.0, reduction=400.0, limit_stiffness=500.0),
        "knee LPS": knee(config="lps", series_stiffness=800.0, reduction=400.0, parallel_stiffness=200.0,
                         engagement_angle=math.radians(10), limit_stiffness=500.0),
    }


def study_designs(folder: Path) -> dict[str, tuple[object, tuple[str, ...]]]:
    """The best design of every case of a study report folder, on the case's joint."""
    cases = json.loads((folder / "study.json").read_text(encoding="utf-8"))["cases"]
    return {
        f"{c['joint']} {c['config']} {c['motor']}": (
            LegDesign.from_dict(c["result"]["design"], source=f"{folder}/study.json"), (c["joint"],))
        for c in cases
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", type=Path, help="also the best designs of this study report folder")
    args = parser.parse_args()
    chosen = designs() | (study_designs(args.study) if args.study else {})
    warnings.simplefilter("ignore", RuntimeWarning)
    for label, cutoff in (("paper", None), ("8 Hz", FILTER_CUTOFF_HZ)):
        gait = default_gait(cutoff_hz=cutoff)
        for name, (design, joints) in chosen.items():
            m = {h: simulate_design(design, gait, timestep=h) for h in (1e-3, 5e-4)}
            for j in joints:
                a, b = (joint_metrics(m[h], design, j) for h in (1e-3, 5e-4))
                e1, e2 = a["electrical_energy"], b["electrical_energy"]
                r1, r2 = a["peak_electrical_power_raw"], b["peak_electrical_power_raw"]
                f1, f2 = a["peak_electrical_power"], b["peak_electrical_power"]
                print(f"{label:5s} {name:22s} {j:5s} E {e1:8.3f} → {e2:8.3f} J"
                      f" ({100 * (e2 - e1) / abs(e2):+.2f} %)"
                      f"  raw peak {r1:7.1f} → {r2:7.1f} W ({100 * (r2 - r1) / r2:+.2f} %)"
                      f"  filtered {f1:7.1f} → {f2:7.1f} W ({100 * (f2 - f1) / f2:+.2f} %)", flush=True)


if __name__ == "__main__":
    main()
