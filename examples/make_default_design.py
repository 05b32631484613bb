"""Write ``mjleg/data/default_design.toml`` from two ``mjleg optimize`` results (knee LPS and ankle LPS).

How the shipped default design was made (the exact commands are recorded in the file's provenance)::

    mjleg optimize --joint knee  --config lps --motor EC30-4p --swarm 40 --iterations 100 --seed 0 \\
        --bound knee.engagement_angle=0.13:0.6981317007977318 --out optimise-knee-lps.json
    mjleg optimize --joint ankle --config lps --motor EC30-4p --swarm 40 --iterations 100 --seed 0 \\
        --supply-voltage 21.3 --out optimise-ankle-lps.json
    python examples/make_default_design.py optimise-knee-lps.json optimise-ankle-lps.json

Both use the paper's limit set (bus voltage, RMS torque ≤ nominal, peak speed ≤ the motor's maximum, peak
winding temperature). Two choices go beyond it, so that the default passes every check a user runs on it:

* the ankle's voltage limit is 21.3 V, not 24 V: without energy transfer the battery feeds the bus through a
  0.5 V diode and R_s = 0.1 Ω, and at the ankle's peak demand (~20 A) the bus sags to ~21.5 V; a design that
  needs 22.2 V (the 24 V optimum) saturates its driver there (``DriverSaturationWarning``, gain 1.03). 21.3 V
  leaves 1 % (at 21.5 V the gain was 0.9994);
* the knee's engagement angle is at least 0.13 rad (7.4°): on check-lock's segment kinematics the knee's
  mid-stance minimum is 7.3°, and a lock that engages below it never unloads before swing
  (``no_swing_torque`` fails; the unconstrained optimum is 6.9°).

The script replays the combined design as ``mjleg replay`` does (embedded gait, 1 ms, default settings) and
records the energies per stride that the test ``tests/test_default_design.py`` checks replays against.
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
import warnings
from pathlib import Path

from mjleg import __version__
from mjleg.electrical.energy import run_electrical
from mjleg.files import atomic_write_text
from mjleg.motors import get_motor
from mjleg.optimise.space import DEFAULT_BOUNDS
from mjleg.params import DEFAULT_DESIGN_FILE, JointDesign, LegDesign
from mjleg.sim.gait import default_gait
from mjleg.sim.rollout import simulate_design

FIELDS = ("config", "motor", "series_stiffness", "reduction", "parallel_stiffness", "engagement_angle",
          "limit_stiffness", "limit_angle")


def command_of(result: dict) -> str:
    """The ``mjleg optimize`` command line that reproduces ``result`` (bounds that differ from the default
    space, the supply voltage and relaxations included)."""
    pso, joint = result["pso"], result["joint"]
    default = DEFAULT_BOUNDS[(joint, result["config"])]
    extra = [f"--bound {joint}.{name}={low!r}:{high!r}"
             for name, (low, high, _unit) in result["bounds"].items() if tuple(default[name]) != (low, high)]
    if result["supply_voltage_V"] != 24.0:
        extra.append(f"--supply-voltage {result['supply_voltage_V']:g}")
    extra += [f"--relax {k}={v:g}" for k, v in sorted(result["relax"].items())]
    return " ".join([f"mjleg optimize --joint {joint} --config {result['config']} --motor {result['motor']} "
                     f"--swarm {pso['swarm_size']} --iterations {pso['iterations']} --seed {result['seed']}",
                     *extra])


def limits_of(result: dict) -> str:
    """The limit set of ``result`` in words, with its supply voltage and relaxations."""
    relax = ", ".join(f"{k} x{v:g}" for k, v in sorted(result["relax"].items()))
    return (f"{result['joint']}: limit set '{result.get('limits', 'paper')}', bus voltage "
            f"{result['supply_voltage_V']:g} V" + (f", relaxed {relax}" if relax else ""))


def toml_table(name: str, unit: JointDesign) -> str:
    lines = [f"[design.{name}]"]
    for f in FIELDS:
        v = getattr(unit, f)
        text = f'"{getattr(v, "value", v)}"' if isinstance(v, str) else repr(v)
        lines.append(f"{f} = {text}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("knee", type=Path, help="mjleg optimize result JSON of the knee LPS optimisation")
    p.add_argument("ankle", type=Path, help="mjleg optimize result JSON of the ankle LPS optimisation")
    p.add_argument("--out", type=Path, default=Path(__file__).parents[1] / "mjleg" / DEFAULT_DESIGN_FILE)
    args = p.parse_args(argv)
    results = {j: json.loads(getattr(args, j).read_text(encoding="utf-8")) for j in ("knee", "ankle")}
    for j, r in results.items():
        if r["joint"] != j or r["config"] != "lps" or not r["feasible"]:
            raise SystemExit(f"{getattr(args, j)}: expected a feasible {j} LPS result")
    units = {j: LegDesign.from_dict(r["design"]).joint(j) for j, r in results.items()}
    units = {j: u.replace(motor=get_motor(u.motor).key) for j, u in units.items()}  # catalogue key, not alias
    design = LegDesign(knee=units["knee"], ankle=units["ankle"])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        trace = simulate_design(design, default_gait())
        electrical = run_electrical(trace, design)
    energy, supply = electrical["energy"], electrical["supply"]
    objective = results["ankle"]["objective"]
    head = [
        "# Default design of `mjleg replay` and `mjleg.params.default_design()`: an optimised LPS+SEA",
        "# design at both joints (EC30-4p), feasible under the paper's limits on the embedded gait.",
        "# Written by examples/make_default_design.py; SI units, angles in radians. Do not edit by hand.",
        "",
        "[provenance]",
        f"knee_command = {command_of(results['knee'])!r}",
        f"ankle_command = {command_of(results['ankle'])!r}",
        f"seed = {results['ankle']['seed']}",
        f'mjleg_version = "{results["ankle"]["versions"]["mjleg"]}"',
        f'written_by_mjleg_version = "{__version__}"',
        f'objective = "J = {objective["energy_weight_per_J"]:g}/J * E_elec + '
        f'{objective["power_weight_per_W"]:g}/W * P_peak (10 ms running mean), per joint"',
        f'limits = "{limits_of(results["knee"])}; {limits_of(results["ankle"])} (paper set: bus voltage, RMS '
        'torque <= nominal, peak speed <= max, peak winding temperature <= max)"',
        f'gait = "winter2009 (embedded), 75 kg, 1.06 s, cutoff {trace.meta["gait"]["cutoff_hz"]}, '
        f'derivative {trace.meta["gait"]["derivative"]}"',
        f'date = "{datetime.date.today().isoformat()}"',
        "",
        "# What `mjleg replay` gives on this design (1 ms, default settings) [J per stride].",
        "[replay]",
        f"knee_electrical_energy_J = {energy.knee.electrical_energy!r}",
        f"ankle_electrical_energy_J = {energy.ankle.electrical_energy!r}",
        f"battery_energy_with_transfer_J = {supply.with_transfer.battery_energy!r}",
        f"battery_energy_without_transfer_J = {supply.without_transfer.battery_energy!r}",
        f"warnings = {len(caught)}",
        "",
        toml_table("knee", design.knee),
        "",
        toml_table("ankle", design.ankle),
        "",
    ]
    atomic_write_text(args.out, "\n".join(head))
    for w in caught:
        print(f"warning during replay: {w.category.__name__}: {w.message}", file=sys.stderr)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
