"""The comparison with the paper's headline figures: our ratios against the paper's, row by row, each row
naming the designs it depends on (feasible designs only), and the rows a one-joint study cannot compare."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from mjleg.optimise.objective import PEAK_POWER_WINDOW_S, peak_filtered
from mjleg.optimise.optimiser import OptimisationResult
from mjleg.sim.trace import StrideTrace
from mjleg.study.figure_style import COMBINATION_DESIGNS
from mjleg.study.runner import FIGURE_MOTOR, PAPER, PAPER_ABSOLUTE, StudyResult, cases_for

__all__ = ["SUPPLY_ROWS", "comparison", "omitted_comparisons", "signed_percent"]


def signed_percent(fraction: float, *, unit: str = "%") -> str:
    """A relative change ``fraction`` as an engineer writes it: signed whole percent from 1 % up, one
    significant digit below (never ``+0`` or ``-0`` for a change that is not zero); ``0 %`` for none.
    ``unit``: what follows the number (``points`` for a difference of percentages)."""
    pct = 100.0 * fraction
    if pct == 0.0:
        return f"0 {unit}"
    return f"{pct:+.0f} {unit}" if abs(pct) >= 1.0 else f"{pct:+.1g} {unit}"


def _peak_reflected_torque(
    trace: StrideTrace | None, joint: str, window_s: float = PEAK_POWER_WINDOW_S
) -> float:
    """Peak motor torque reflected to the joint, max |tau_mot · N_red| after the periodic running mean
    (``window_s``, default mjleg's 10 ms, the one the peak power gets: :func:`mjleg.optimise.objective.
    peak_filtered`) [N·m] (the quantity of the paper's Fig. 8–9 torque). Unfiltered, it is a spike of a few ms
    where a parallel spring's torque has a kink (the SEA feedforward accelerates the rotor through its
    reflected inertia)."""
    if trace is None:
        return math.nan
    jt = trace.joint(joint)
    return peak_filtered(jt.motor_torque * jt.reduction, trace.period / trace.time.size, window_s)


def _peak_power(result: OptimisationResult, joint: str, window_s: float, motors: Any) -> float:
    """Peak |P_e| of ``joint``'s motor [W]: the metric (10 ms window), or re-measured on the trace with
    another window."""
    if window_s == PEAK_POWER_WINDOW_S or result.trace is None:
        return result.metrics["peak_electrical_power"]
    import warnings

    from mjleg.electrical.energy import run_electrical

    trace = result.trace
    with warnings.catch_warnings():  # the design's own warnings were given when it was reported
        warnings.simplefilter("ignore")
        mot = run_electrical(trace, result.design, options=result.problem.electrical, motors=motors)["motor"]
    return peak_filtered(mot.joint(joint).electrical_power, trace.period / trace.time.size, window_s)


def _energy_flow(e: float) -> str:
    """A knee design's electrical energy per stride in words: returned to or drawn from the supply."""
    if not math.isfinite(e):
        return "-"
    return f"returns {-e:.3g} J/stride to the supply" if e < 0 else f"draws {e:.3g} J/stride from the supply"


#: The designs each comparison row depends on: (joint, config) pairs, EC30-4p.
_SUPPLY_DESIGNS = COMBINATION_DESIGNS
_ANKLE_SEA_LPS = (("ankle", "sea"), ("ankle", "lps"))
_KNEE_SEA_LPS = (("knee", "sea"), ("knee", "lps"))
#: (joint, config) designs of every comparison row (the supply rows: their combinations' designs).
_ROW_DESIGNS: dict[str, tuple[tuple[str, str], ...]] = {
    "ankle_energy_lps_vs_sea": _ANKLE_SEA_LPS,
    "ankle_energy_lps_vs_fss": (("ankle", "fss"), ("ankle", "lps")),
    "knee_harvest_lps_vs_sea": _KNEE_SEA_LPS,
    "ankle_peak_torque_lps_vs_sea": _ANKLE_SEA_LPS,
    "ankle_peak_power_lps_vs_sea": _ANKLE_SEA_LPS,
    "knee_peak_torque_lps_vs_sea": _KNEE_SEA_LPS,
    "battery_rms_current_lps_vs_sea": _SUPPLY_DESIGNS["SEA"] + _SUPPLY_DESIGNS["LPS"],
    "total_energy_transfer_lps_vs_sea": _SUPPLY_DESIGNS["SEA"] + _SUPPLY_DESIGNS["LPS"],
    "total_energy_transfer_fss_vs_sea": _SUPPLY_DESIGNS["SEA"] + _SUPPLY_DESIGNS["FSS"],
}
#: Comparison rows that read the supply (they need both joints).
SUPPLY_ROWS = frozenset(k for k in _ROW_DESIGNS if k.startswith(("battery_", "total_energy_")))


def omitted_comparisons(result: StudyResult) -> list[dict[str, str]]:
    """The paper's headline figures a one-joint study cannot compare (``[]`` with both joints):
    ``{"figure", "note"}`` per row, the note naming the absent joint or the supply."""
    out = []
    for key in PAPER:
        missing = [j for j in ("knee", "ankle") if j in {d[0] for d in _ROW_DESIGNS[key]}
                   and j not in result.joints]
        if key in SUPPLY_ROWS and missing:
            note = ("omitted: the supply with energy transfer needs both joints; the gait has "
                    f"{' and '.join(result.joints)} only")
        elif missing:
            note = f"omitted: needs the {' and the '.join(missing)}, which the gait does not have"
        else:
            continue
        out.append({"figure": key, "note": note})
    return out


def comparison(result: StudyResult, *, peak_window_s: float = PEAK_POWER_WINDOW_S) -> list[dict[str, Any]]:
    """Our ratios against the paper's headline figures (EC30-4p designs and supply), feasible designs only.

    ``peak_window_s``: the running-mean window of the compared peak torques and powers [s] (mjleg's 10 ms by
    default; the paper states none).

    A row whose designs are not all feasible under the main limit set gets no ratio (``our_change`` NaN) and a
    ``note`` naming the infeasible design and its verdict; the knee-harvest row compares the energy the knee
    returns to the supply, and its ``note`` states each design's energy flow in words. Rows that need a joint
    the study does not cover (or the supply, on a one-joint gait) are left out (:func:`omitted_comparisons`).
    """
    motor = FIGURE_MOTOR if FIGURE_MOTOR in result.settings.motors else result.settings.motors[0]

    def res(j: str, c: str) -> OptimisationResult:
        return result.case(j, c, motor).result

    e = {(j, c): res(j, c).metrics["electrical_energy"] for j, c, _ in cases_for(result.joints)}
    # a figure the supply could not compute (a depleted capacitor: null) compares as NaN, i.e. not at all
    sup = {s.name: {k: math.nan if v is None else v for k, v in s.summary["supply"]["with_transfer"].items()}
           for s in result.supply}

    def peak_torque(j: str, c: str) -> float:
        return _peak_reflected_torque(res(j, c).trace, j, peak_window_s)

    def peak_power(j: str, c: str) -> float:
        return _peak_power(res(j, c), j, peak_window_s, result.settings.catalogue)

    ours: dict[str, Callable[[], tuple[float, float, str]]] = {
        "ankle_energy_lps_vs_sea": lambda: (e[("ankle", "sea")], e[("ankle", "lps")], "J"),
        "ankle_energy_lps_vs_fss": lambda: (e[("ankle", "fss")], e[("ankle", "lps")], "J"),
        "knee_harvest_lps_vs_sea": lambda: (-e[("knee", "sea")], -e[("knee", "lps")],
                                            "J/stride returned to the supply"),
        "ankle_peak_torque_lps_vs_sea": lambda: (peak_torque("ankle", "sea"), peak_torque("ankle", "lps"),
                                                 "N·m"),
        "ankle_peak_power_lps_vs_sea": lambda: (peak_power("ankle", "sea"), peak_power("ankle", "lps"), "W"),
        "knee_peak_torque_lps_vs_sea": lambda: (peak_torque("knee", "sea"), peak_torque("knee", "lps"),
                                                "N·m"),
        "battery_rms_current_lps_vs_sea": lambda: (sup["SEA"]["battery_rms_current"],
                                                   sup["LPS"]["battery_rms_current"], "A"),
        "total_energy_transfer_lps_vs_sea": lambda: (sup["SEA"]["battery_energy"],
                                                     sup["LPS"]["battery_energy"], "J"),
        "total_energy_transfer_fss_vs_sea": lambda: (sup["SEA"]["battery_energy"],
                                                     sup["FSS"]["battery_energy"], "J"),
    }
    omitted = {r["figure"] for r in omitted_comparisons(result)}
    rows = []
    for key, paper in PAPER.items():
        if key in omitted:
            continue
        ref, new, unit = ours[key]()
        bad = [(j, c) for j, c in dict.fromkeys(_ROW_DESIGNS[key]) if not res(j, c).feasible]
        notes = [f"not compared: {j} {c} ({motor}) is {res(j, c).verdict.line}" for j, c in bad]
        if key == "knee_harvest_lps_vs_sea":
            notes.append(f"knee SEA+FSS {_energy_flow(e[('knee', 'sea')])}, knee LPS+SEA "
                         f"{_energy_flow(e[('knee', 'lps')])}")
            if not ref > 0.0:
                notes.append("not compared: the SEA+FSS knee returns no energy, so the ratio is undefined")
        computed = math.isfinite(ref) and math.isfinite(new)
        if not computed:
            notes.append("not compared: a figure is not computed (e.g. the capacitor ran empty; see the "
                         "supply's validity flags)")
        comparable = not bad and computed and ref > 0.0
        ratio = new / ref - 1.0 if comparable else math.nan
        pa = PAPER_ABSOLUTE.get(key)
        rows.append(
            {
                "figure": key,
                "paper_change": paper,
                "our_change": ratio,
                "our_reference": ref,
                "our_value": new,
                "unit": unit,
                "paper_reference": pa[0] if pa else None,
                "paper_value": pa[1] if pa else None,
                "difference_points": 100 * (ratio - paper) if comparable else math.nan,
                "feasible_designs_only": not bad,
                "note": "; ".join(notes),
                "our_values_text": (f"SEA+FSS {_energy_flow(e[('knee', 'sea')])} -> LPS+SEA "
                                    f"{_energy_flow(e[('knee', 'lps')])}" if key == "knee_harvest_lps_vs_sea"
                                    else ""),
            }
        )
    return rows
