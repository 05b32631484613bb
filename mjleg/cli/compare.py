"""``mjleg compare A B``: two designs, or two optimisation result files, side by side with their differences.

A design file (TOML/JSON with ``[knee]`` and ``[ankle]``) gives its parameters; an optimisation result file
(``mjleg optimize --out``, JSON with ``design`` and ``metrics``) gives its parameters and its metrics. With
``--simulate`` both designs are replayed on the gait and their energies, peaks and supply figures compared.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path
from typing import Any

from mjleg.cli.common import add_config_args, add_gait_args, resolve_config
from mjleg.errors import MjlegError

#: Units of the design fields.
FIELD_UNITS = {
    "config": "",
    "motor": "",
    "series_stiffness": "N·m/rad",
    "reduction": "-",
    "parallel_stiffness": "N·m/rad",
    "engagement_angle": "rad",
    "limit_stiffness": "N·m/rad",
    "limit_angle": "rad",
}
#: Units of the optimisation metrics.
METRIC_UNITS = {
    "electrical_energy": "J",
    "regenerated_energy": "J",
    "mechanical_energy": "J",
    "joint_work": "J",
    "peak_electrical_power": "W",
    "peak_electrical_power_raw": "W",
    "peak_voltage": "V",
    "rms_motor_torque": "N·m",
    "peak_motor_torque": "N·m",
    "peak_motor_speed": "rad/s",
    "peak_winding_temperature": "°C",
    "reduction": "-",
}


@dataclasses.dataclass(frozen=True, kw_only=True)
class CompareInput:
    """One side of the comparison.

    Attributes:
        path: the file.
        design: its leg design.
        metrics: the result file's metrics (``None`` for a design file).
        joint: the joint a result file optimised (``None`` for a design file).
    """

    path: Path
    design: Any
    metrics: dict[str, float] | None
    joint: str | None


def add_parser(sub: Any) -> None:
    """Register ``mjleg compare`` on the subparsers ``sub``."""
    p = sub.add_parser("compare", help="two designs or two optimisation result files side by side, with the "
                                       "differences (B - A)")
    p.add_argument("a", type=Path, metavar="A", help="design file (TOML/JSON) or result file (JSON)")
    p.add_argument("b", type=Path, metavar="B", help="design file (TOML/JSON) or result file (JSON)")
    p.add_argument("--simulate", action="store_true",
                   help="also replay both designs on the gait and compare energy, peaks and supply")
    p.add_argument("--all", action="store_true", help="list unchanged parameters too")
    add_config_args(p)
    add_gait_args(p)
    p.set_defaults(func=run)


def load_input(path: Path) -> CompareInput:
    """A design file or an optimisation result file (recognised by its ``metrics`` and ``design`` keys)."""
    from mjleg.params import LegDesign, load_design

    if path.suffix.lower() == ".json":
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except OSError as exc:
            raise MjlegError(f"{path}: cannot read ({exc.strerror})") from None
        except ValueError as exc:
            raise MjlegError(f"{path}: not valid JSON: {exc}") from None
        if isinstance(data, dict) and "metrics" in data and isinstance(data.get("design"), dict):
            metrics = {k: float(v) for k, v in data["metrics"].items() if isinstance(v, int | float)}
            design = LegDesign.from_dict(data["design"], source=str(path))
            return CompareInput(path=path, design=design, metrics=metrics, joint=data.get("joint"))
    return CompareInput(path=path, design=load_design(path), metrics=None, joint=None)


def _num(value: Any) -> float | None:
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else None


def _cell(value: Any, unit: str) -> str:
    v = _num(value)
    if v is None:
        return str(value)
    if not math.isfinite(v):
        return str(v)
    text = f"{v:.5g}"
    return f"{text} ({math.degrees(v):.1f}°)" if unit == "rad" else text


def _difference(a: Any, b: Any, unit: str) -> str:
    va, vb = _num(a), _num(b)
    if va is None or vb is None:
        return "same" if a == b else "differs"
    if va == vb:
        return "same"
    d = vb - va
    text = f"{d:+.4g}"
    if unit == "rad":
        text += f" ({math.degrees(d):+.1f}°)"
    if va != 0 and math.isfinite(va) and math.isfinite(vb):
        text += f" ({100 * d / abs(va):+.1f} %)"
    return text


def comparison_rows(a: CompareInput, b: CompareInput, *, show_all: bool = False) -> list[list[str]]:
    """``[quantity, unit, A, B, B − A]`` rows: design parameters per joint, then the metrics of both files."""
    rows = []
    da, db = a.design.to_dict(), b.design.to_dict()
    for joint in ("knee", "ankle"):
        for field, unit in FIELD_UNITS.items():
            va, vb = da[joint].get(field), db[joint].get(field)
            if not show_all and va == vb:
                continue
            cells = [_cell(va, unit), _cell(vb, unit), _difference(va, vb, unit)]
            rows.append([f"{joint}.{field}", unit, *cells])
    if a.metrics is not None and b.metrics is not None:
        for key in [k for k in a.metrics if k in b.metrics]:
            unit = METRIC_UNITS.get(key, "")
            va, vb = a.metrics[key], b.metrics[key]
            rows.append([key, unit, _cell(va, unit), _cell(vb, unit), _difference(va, vb, unit)])
    return rows


#: Marker of a replayed figure outside the model's validity (as in the replay table).
INVALID = " !"


def _flagged(flags: list[Any], key: str) -> bool:
    """Whether the replayed figure ``key`` rests on a result outside the model's validity."""
    wheres = {f.where for f in flags}
    if key.startswith(("knee ", "ankle ")):
        joint = key.split()[0]
        return any(w == joint or w.startswith(f"{joint} (") for w in wheres)
    if key.startswith("total"):
        return any(w in ("knee", "ankle", "total") or w.endswith(")") for w in wheres)
    return any(w == "supply with transfer" or w.endswith("(supply with transfer)") for w in wheres)


def simulated_rows(
    a: CompareInput, b: CompareInput, args: argparse.Namespace
) -> tuple[list[list[str]], list[str]]:
    """Rows of the replayed figures of both designs (energy per joint, peaks, supply with transfer), a figure
    outside the model's validity marked `` !`` and never differenced, and the lines listing those flags."""
    import warnings

    from mjleg.electrical.energy import run_electrical, summary_dict
    from mjleg.electrical.validity import engagement_flags, validity_flags
    from mjleg.sim.rollout import simulate_design

    config = resolve_config(args, "replay")
    gait = config.load_gait()
    figures, flags = [], []
    for side in (a, b):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            trace = simulate_design(side.design, gait, timestep=config.rollout.timestep,
                                    catalogue=config.catalogue())
            result = run_electrical(trace, side.design)
            flags.append(list(engagement_flags(side.design, gait, warn=False) + validity_flags(result)))
            summary = summary_dict(result, flags=flags[-1])
        energy, supply = summary["energy"], summary["supply"]["with_transfer"]
        f = {}
        for joint in ("knee", "ankle"):
            j = energy[joint]
            f[f"{joint} E_elec"] = (j["electrical_energy"], "J")
            f[f"{joint} peak p_e"] = (j["peak_electrical_power"], "W")
        f["total E_elec"] = (energy["total_electrical_energy"], "J")
        f["battery energy (transfer)"] = (supply["battery_energy"], "J")
        f["battery RMS current (transfer)"] = (supply["battery_rms_current"], "A")
        figures.append(f)
    rows = []
    for key, (va, unit) in figures[0].items():
        vb = figures[1][key][0]
        bad = [_flagged(flags[0], key), _flagged(flags[1], key)]
        cells = [("not computed" if v is None else _cell(v, unit)) + (INVALID if x else "")
                 for v, x in zip((va, vb), bad, strict=True)]
        diff = "-" if any(bad) or va is None or vb is None else _difference(va, vb, unit)
        rows.append([key, unit, *cells, diff])
    notes = []
    for name, side_flags in zip("AB", flags, strict=True):
        notes += [f"  {name}: {flag.line()}" for flag in side_flags]
    if notes:
        notes.insert(0, f"OUTSIDE THE MODEL'S VALIDITY (marked{INVALID}; these figures are not answers):")
    return rows, notes


def format_table(header: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    line = lambda r: "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()  # noqa: E731
    return "\n".join([line(header), line(["-" * w for w in widths]), *(line(r) for r in rows)])


def run(args: argparse.Namespace) -> int:
    a, b = load_input(args.a), load_input(args.b)
    print(f"A: {a.path}" + (f" (optimisation result, {a.joint})" if a.metrics is not None else " (design)"))
    print(f"B: {b.path}" + (f" (optimisation result, {b.joint})" if b.metrics is not None else " (design)"))
    header = ["quantity", "unit", "A", "B", "B - A"]
    rows = comparison_rows(a, b, show_all=args.all)
    print()
    print(format_table(header, rows) if rows else "the designs are identical")
    if (a.metrics is None) != (b.metrics is None):
        print("(metrics compared only between two result files; use --simulate for designs)")
    if args.simulate:
        print("\nreplayed on the gait:")
        rows, notes = simulated_rows(a, b, args)
        print(format_table(header, rows))
        if notes:
            print("\n" + "\n".join(notes))
    return 0
