"""``mjleg compare A B``: two designs or result files side by side with their differences.

Each side is any file holding a design (:mod:`mjleg.config.held_design`): a design file gives its parameters;
a result (replay, check-lock, optimize, a study case, a sweep row, a Pareto design) also its feasibility
verdict per joint, the limit relaxation it was judged with and its figures per joint, compared where both
files hold them. With ``--simulate`` both designs are replayed on the gait and their energies, peaks and
supply figures compared.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from mjleg.cli.config_flags import add_config_args, resolve_config
from mjleg.cli.gait_flags import add_gait_args

#: Units of the design fields ("-": dimensionless or a name).
FIELD_UNITS = {
    "config": "-",
    "motor": "-",
    "series_stiffness": "N·m/rad",
    "reduction": "-",
    "parallel_stiffness": "N·m/rad",
    "engagement_angle": "rad",
    "limit_stiffness": "N·m/rad",
    "limit_angle": "rad",
}
#: Units of the figures a result file holds per joint (compared when both files hold them; ``peak_*_raw``:
#: the peak of the raw series, the optimiser's ``peak_electrical_power`` is after a 10 ms running mean).
METRIC_UNITS = {
    "electrical_energy": "J",
    "regenerated_energy": "J",
    "mechanical_energy": "J",
    "joint_work": "J",
    "peak_electrical_power": "W",
    "peak_electrical_power_raw": "W",
    "peak_voltage": "V",
    "rms_lossy_motor_torque": "N·m",
    "peak_lossy_motor_torque": "N·m",
    "rms_motor_torque": "N·m",
    "peak_motor_torque": "N·m",
    "rms_gearhead_torque": "N·m",
    "peak_gearhead_torque": "N·m",
    "peak_motor_speed": "rad/s",
    "peak_winding_temperature": "°C",
    "rms_current": "A",
}


def add_parser(sub: Any) -> None:
    """Register ``mjleg compare`` on the subparsers ``sub``."""
    p = sub.add_parser("compare", help="two designs or result files side by side, with the differences "
                                       "(B - A) and each file's feasibility verdict")
    what = ("design file (TOML/JSON) or any mjleg result holding one: replay, check-lock or optimize JSON, "
            "FILE#case=... of a study, FILE#row=N of a sweep or Pareto front")
    p.add_argument("a", metavar="A", help=what)
    p.add_argument("b", metavar="B", help=what)
    p.add_argument("--simulate", action="store_true",
                   help="also replay both designs on the gait and compare energy, peaks and supply")
    p.add_argument("--all", action="store_true", help="list unchanged parameters too")
    add_config_args(p)
    add_gait_args(p)
    p.set_defaults(func=run)


def load_input(path: str | Path) -> Any:  # noqa: ANN401 - mjleg.config.held_design.HeldDesign
    """The design a file holds, with its verdicts, relaxation and figures (:func:`read_design`)."""
    from mjleg.config.held_design import read_design

    return read_design(path)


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


def _verdict_text(side: Any, joint: str) -> str:  # noqa: ANN401 - HeldDesign
    v = (side.verdicts or {}).get(joint)
    return "not judged" if v is None else str(v.get("verdict"))


def _relax_text(side: Any) -> str:  # noqa: ANN401 - HeldDesign
    if side.relax is None:
        return "not given"
    factors = {k: f for k, f in side.relax.items() if f != 1.0}
    return "none" if not factors else ", ".join(f"{k} x{f:g}" for k, f in sorted(factors.items()))


def verdict_rows(a: Any, b: Any) -> list[list[str]]:  # noqa: ANN401 - HeldDesign
    """``[quantity, unit, A, B, B − A]`` rows of each file's feasibility verdict per joint and relaxation
    (none when neither file holds a verdict)."""
    if a.verdicts is None and b.verdicts is None:
        return []
    rows = []
    for joint in ("knee", "ankle"):
        va, vb = _verdict_text(a, joint), _verdict_text(b, joint)
        if va == vb == "not judged":
            continue
        rows.append([f"{joint} feasibility", "-", va, vb, "same" if va == vb else "differs"])
    ra, rb = _relax_text(a), _relax_text(b)
    rows.append(["limit relaxation", "-", ra, rb, "same" if ra == rb else "differs"])
    return rows


def comparison_rows(a: Any, b: Any, *, show_all: bool = False) -> list[list[str]]:  # noqa: ANN401
    """``[quantity, unit, A, B, B − A]`` rows: design parameters per joint, each file's verdicts and
    relaxation, then the figures both files hold (each row once, a unit on every row)."""
    rows = []
    da, db = a.design.to_dict(), b.design.to_dict()
    for joint in ("knee", "ankle"):
        for field, unit in FIELD_UNITS.items():
            va, vb = da[joint].get(field), db[joint].get(field)
            if not show_all and va == vb:
                continue
            cells = [_cell(va, unit), _cell(vb, unit), _difference(va, vb, unit)]
            rows.append([f"{joint}.{field}", unit, *cells])
    rows += verdict_rows(a, b)
    for key in [k for k in a.metrics if k in b.metrics]:
        unit = METRIC_UNITS.get(key.partition(".")[2])
        if unit is None:  # a figure without a documented unit is not compared
            continue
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
    a: Any, b: Any, args: argparse.Namespace  # noqa: ANN401 - HeldDesign
) -> tuple[list[list[str]], list[str]]:
    """Rows of the replayed figures of both designs (energy per joint, peaks, supply with transfer), a figure
    outside the model's validity marked `` !`` and never differenced, and the lines listing those flags."""
    import warnings

    from mjleg.electrical.energy import DEFAULT_STAGES, run_electrical, summary_dict
    from mjleg.electrical.validity import engagement_flags, stride_flags, validity_flags
    from mjleg.sim.rollout import simulate_design

    config = resolve_config(args, "replay")
    gait = config.load_gait()
    catalogue = config.catalogue()
    options = config.electrical_options().for_stages(DEFAULT_STAGES)  # as replay runs them
    figures, flags = [], []
    for side in (a, b):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            trace = simulate_design(side.design, gait, timestep=config.rollout.timestep, catalogue=catalogue)
            result = run_electrical(trace, side.design, options=options, motors=catalogue)
            flags.append(list(engagement_flags(side.design, gait, warn=False) + stride_flags(trace)
                              + validity_flags(result)))
            summary = summary_dict(result, flags=flags[-1])
        energy, supply = summary["energy"], summary["supply"]["with_transfer"]
        f = {}
        for joint in gait.joints:  # a one-joint gait simulates that joint alone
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


def _describe(name: str, side: Any) -> str:  # noqa: ANN401 - HeldDesign
    builtin = f"; {', '.join(side.from_builtin)} from the built-in design" if side.from_builtin else ""
    return f"{name}: {side.source} ({side.kind}{builtin})"


#: The settings of a result that make its numbers not comparable with another's when they differ.
_ASSUMPTIONS = (("gait", None, "gait"), ("rollout", "timestep", "timestep"), ("motors", "data", "motor data"),
                ("limits", "set", "limit set"))


def assumption_lines(a: Any, b: Any) -> list[str]:  # noqa: ANN401 - HeldDesign
    """Lines naming what the two results were computed under and that differs (gait and its period and
    scaling, timestep, motor data, limit set); ``[]`` when they agree or a side records no configuration."""
    ca, cb = a.configuration or {}, b.configuration or {}
    if not ca or not cb:
        return []
    out = []
    for section, key, label in _ASSUMPTIONS:
        ta, tb = dict(ca.get(section) or {}), dict(cb.get(section) or {})
        if key is None:  # the whole table: name the keys that differ
            keys = sorted(k for k in set(ta) | set(tb) if ta.get(k) != tb.get(k))
            if keys:
                pairs = (f"{k} {ta.get(k, 'default')} (A) vs {tb.get(k, 'default')} (B)" for k in keys)
                out.append(f"  {label}: " + "; ".join(pairs))
        elif ta.get(key) != tb.get(key):
            out.append(f"  {label}: {ta.get(key, 'default')} (A) vs {tb.get(key, 'default')} (B)")
    if out:
        out.insert(0, "NOT LIKE FOR LIKE: the two results were computed under different assumptions, so "
                      "their figures differ for these reasons too:")
    return out


def run(args: argparse.Namespace) -> int:
    a, b = load_input(args.a), load_input(args.b)
    print(_describe("A", a))
    print(_describe("B", b))
    for line in assumption_lines(a, b):
        print(line)
    header = ["quantity", "unit", "A", "B", "B - A"]
    rows = comparison_rows(a, b, show_all=args.all)
    print()
    print(format_table(header, rows) if rows else "the designs are identical")
    if not (set(a.metrics) & set(b.metrics)) and (a.metrics or b.metrics):
        print("(figures compared only where both files hold them; use --simulate to replay both designs)")
    if args.simulate:
        print("\nreplayed on the gait:")
        rows, notes = simulated_rows(a, b, args)
        print(format_table(header, rows))
        if notes:
            print("\n" + "\n".join(notes))
    return 0
