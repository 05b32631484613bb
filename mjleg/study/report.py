"""The study's report: Tables II/III and the supply table (Markdown + CSV), the comparison with the paper's
headline figures, Fig. 8–11 (PNG) and ``study.json``."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mjleg.electrical.feasibility import Verdict, relax_text
from mjleg.files import atomic_write_text
from mjleg.optimise.optimiser import OptimisationResult
from mjleg.study import power as study_power
from mjleg.study.comparison import comparison, omitted_comparisons, signed_percent
from mjleg.study.figures import FIGURES, POWER_FIGURES, write_figures
from mjleg.study.runner import (
    CASES,
    PAPER_NET_WORK,
    CaseSummary,
    StudyCase,
    StudyResult,
)


# ------------------------------------------------------------------------------------------------ tables
def _fmt(v: Any, spec: str = ".4g") -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return "-" if not math.isfinite(v) else format(v, spec)
    return str(v)


def _relax_text(case: StudyCase) -> str:
    relax = case.result.problem.relax
    return relax_text(relax) or "none"


def _spread_text(values: tuple[float, float, float], spec: str) -> str:
    return " / ".join(_fmt(v, spec) for v in values)


def _binding_text(verdict: Verdict, case: StudyCase | None = None) -> str:
    """Which limit binds and by how much: the violated ones (excess), else the tightest margin; for a design
    accepted only after relaxing, first what the nominal limits' best design violated."""
    nominal = ""
    if case is not None and len(case.attempt_verdicts) > 1 and case.limits == verdict.limits:
        first = case.attempts[0][0]  # a stricter set's re-optimisation starts at the main set's accepted step
        where = "at " + (relax_text(first) or "nominal limits")
        nominal = f"{where} {case.attempt_verdicts[0].removeprefix('INFEASIBLE: ')}; "
    if not verdict.feasible:
        return nominal + verdict.line.removeprefix("INFEASIBLE: ")
    applicable = [c for c in verdict.checks if c.applies and math.isfinite(c.relative_margin)]
    if not applicable:
        return nominal + "-"
    c = min(applicable, key=lambda c: c.relative_margin)
    return nominal + f"tightest {c.name}: {100 * c.relative_margin:.0f} % below its limit"


def _joint_rows(result: StudyResult, joint: str) -> tuple[list[str], list[list[str]]]:
    """Table II/III: the best seed's design of every case under the main limit set, its verdict and the
    spread over the seeds."""
    header = [
        "config",
        "motor",
        "E_elec J",
        "peak P_e W",
        "K_s N·m/rad",
        "N_red",
        "K_p N·m/rad",
        "theta_r deg",
    ]
    if joint == "knee":
        header.append("K_p2 N·m/rad")
    header += ["RMS tau_loss mN·m", "peak u V", "peak w rad/s", "T_w peak C", "verdict", "relaxation",
               "best seed", "objective min/median/max", "E_elec min/median/max J",
               "late improvement % (0: converged)"]
    rows = []
    for cs in result.summaries[result.settings.limits]:
        if cs.joint != joint:
            continue
        c = cs.best
        r, m = c.result, c.result.metrics
        p = r.design.joint(joint)
        row = [
            c.label,
            c.motor,
            _fmt(m["electrical_energy"], ".2f"),
            _fmt(m["peak_electrical_power"], ".0f"),
            _fmt(p.series_stiffness, ".0f"),
            _fmt(p.reduction, ".0f"),
            _fmt(p.parallel_stiffness, ".0f") if p.has_parallel_spring else "-",
            _fmt(math.degrees(p.engagement_angle), ".1f") if p.has_parallel_spring else "-",
        ]
        if joint == "knee":
            row.append(_fmt(p.limit_stiffness, ".0f"))
        row += [
            _fmt(1e3 * m["rms_lossy_motor_torque"], ".1f"),
            _fmt(m["peak_voltage"], ".1f"),
            _fmt(m["peak_motor_speed"], ".0f"),
            _fmt(m["peak_winding_temperature"], ".1f"),
            r.verdict.line,
            _relax_text(c),
            f"{c.seed} (of {len(cs.runs)})",
            _spread_text(cs.spread("objective"), ".4g"),
            _spread_text(cs.spread("electrical_energy"), ".2f"),
            _fmt(100 * r.convergence, ".2f"),
        ]
        rows.append(row)
    return header, rows


def _feasibility_rows(result: StudyResult) -> tuple[list[str], list[list[str]]]:
    """Every case's verdict under each limit set, side by side, with the binding limit."""
    sets = list(result.summaries)
    header = ["joint", "config", "motor"]
    for name in sets:
        header += [f"{name}: verdict", f"{name}: binding limit", f"{name}: design"]
    rows = []
    main = result.summaries[result.settings.limits]
    for i, cs in enumerate(main):
        row = [cs.joint, cs.label, cs.motor]
        for name in sets:
            other = result.summaries[name][i]
            v = other.verdict
            source = "optimised" if name == result.settings.limits else (
                f"{result.settings.limits} optimum (satisfies {name}, not re-optimised)" if other.reused
                and v.feasible else f"{result.settings.limits} optimum (already infeasible)" if other.reused
                else f"re-optimised under {name}")
            relax = _relax_text(other.best)
            relaxed = "" if relax == "none" else (f" with {relax}" if v.feasible else f" even with {relax}")
            row += [("FEASIBLE" if v.feasible else "INFEASIBLE") + relaxed,
                    _binding_text(v, other.best), source]
        rows.append(row)
    return header, rows


def feasible_configurations(
    result: StudyResult, joint: str = "ankle", limits: str | None = None
) -> dict[str, list[str]]:
    """``{motor: [labels of the feasible configurations]}`` of ``joint`` under ``limits`` (main set)."""
    name = result.settings.limits if limits is None else limits
    out: dict[str, list[str]] = {m: [] for m in result.settings.motors}
    for cs in result.summaries[name]:
        if cs.joint == joint and cs.verdict.feasible:
            relaxed = "" if not cs.best.result.problem.relax else f" ({_relax_text(cs.best)})"
            out[cs.motor].append(cs.label + relaxed)
    return out


def _supply_rows(result: StudyResult) -> tuple[list[str], list[list[str]]]:
    header = [
        "combination",
        "mode",
        "E_batt J",
        "RMS i_batt A",
        "peak i_batt A",
        "dumped J",
        "E_elec total J",
        "steady",
    ]
    rows = []
    for s in result.supply:
        total = s.summary["energy"]["total_electrical_energy"]
        for key, label in (("with_transfer", "with transfer"), ("without_transfer", "without transfer")):
            m = s.summary["supply"][key]
            rows.append(
                [
                    s.name,
                    label,
                    _fmt(m["battery_energy"], ".2f"),
                    _fmt(m["battery_rms_current"], ".3f"),
                    _fmt(m["battery_peak_current"], ".2f"),
                    _fmt(m["dumped_energy"], ".2f"),
                    _fmt(total, ".2f"),
                    "yes" if m["converged"] else "NO",
                ]
            )
    return header, rows


def _gait_rows(result: StudyResult) -> tuple[list[str], list[list[str]]]:
    """With several gaits: every case's chosen design on each gait."""
    header = ["joint", "config", "motor", "gait", "E_elec J", "peak P_e W", "objective", "feasible"]
    rows = []
    for c in result.cases:
        for r in c.gait_rows:
            rows.append([c.joint, c.label, c.motor, r.gait, _fmt(r.electrical_energy, ".2f"),
                         _fmt(r.peak_electrical_power, ".0f"), _fmt(r.objective, ".4g"),
                         "yes" if r.feasible else "NO (" + ", ".join(r.violated) + ")"])
    return header, rows


def _markdown(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _csv(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


def _comparison_table(rows: list[dict[str, Any]]) -> tuple[list[str], list[list[str]]]:
    header = ["figure", "paper", "ours", "difference", "verdict", "our values (reference -> design)",
              "paper values", "note"]
    out = []
    for r in rows:
        pv = "-" if r["paper_reference"] is None else f"{r['paper_reference']:g} -> {r['paper_value']:g}"
        ours = r["our_change"]
        out.append(
            [
                r["figure"],
                signed_percent(r["paper_change"]),
                "-" if not math.isfinite(ours) else signed_percent(ours),
                "-" if not math.isfinite(ours) else signed_percent(ours - r["paper_change"], unit="points"),
                r.get("verdict", "-"),
                r["our_values_text"]
                or f"{_fmt(r['our_reference'], '.3g')} -> {_fmt(r['our_value'], '.3g')} {r['unit']}",
                pv,
                r["note"] or "-",
            ]
        )
    return header, out


def _study_ratios(rows: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """``{row: our ratio}`` of the comparison rows ``rows`` (:func:`comparison`)."""
    return {r["figure"]: r["our_change"] for r in rows}


def _with_verdicts(rows: list[dict[str, Any]], result: StudyResult) -> list[dict[str, Any]]:
    """The comparison rows with ``verdict``, ``cause`` and ``evidence`` (:func:`mjleg.study.
    sensitivity.verdicts`, from the study's sensitivity table if it has one)."""
    from mjleg.study.sensitivity import verdicts

    v = verdicts(rows, result.sensitivity)
    return [{**r, **v[r["figure"]]} for r in rows]


#: What the paper leaves open (the report's section on the differences says it).
PAPER_LEAVES_OPEN = (
    "the PSO budget (mjleg: 40 particles x 100 iterations)",
    "the objective weights (the paper minimises \"a weighted sum of the peak power and the electrical "
    "energy\"; mjleg: 1/J and 0.01/W)",
    "the peak filter window (its only running mean is on the parallel-spring torque tau_ps, width not "
    "given; mjleg: 10 ms on tau_ps and on the compared peaks)",
    "the optimised parameters (Tables II and III have only their captions in the text)",
    "the gait's processing beyond the cubic periodic spline and the centred difference (mjleg: Winter's "
    "tabulated stride at 75 kg and 1.06 s, unfiltered)",
    "how the stride's two ends are made equal for the periodic spline (mjleg: each channel's ends moved to "
    "their mean with smoothstep ramps over 5 % of the stride)",
    "the ratio the gearhead efficiency is interpolated at (the text says N_red; mjleg reads it at "
    "N_red/150, the gearhead's own ratio)",
    "where the LPS spring engages relative to the lock (eq. 3 uses theta_r; Figs. 4-5 lock the anchor at "
    "maximum plantarflexion)",
    "which SEA the section V.C energy saving is against (with transfer in V.C, without in the conclusion; "
    "mjleg compares with transfer)",
)


def differences_section(rows: Sequence[Mapping[str, Any]], result: StudyResult) -> str:
    """Markdown: "Where mjleg differs from the paper, and why", from the rows' verdicts, and what the paper
    leaves open."""
    from mjleg.study.sensitivity import SENSITIVITY_COMMAND

    counts = {k: sum(r.get("verdict") == k for r in rows) for k in ("reproduced", "explained", "differs")}
    costly = sum(bool(r.get("variant_moves_out")) for r in rows)
    lines = ["## Where mjleg differs from the paper, and why\n",
             f"Of {len(rows)} headline figures: {counts['reproduced']} reproduced (within 5 points of the "
             f"paper's ratio), {counts['explained']} explained by a named cause"
             + (f" ({costly} of them by a variant that moves reproduced rows out of the band)"
                if costly else "")
             + f", {counts['differs']} differ.\n"]
    for r in rows:
        v = r.get("verdict", "-")
        lines.append(f"* **{r['figure']}**: {v}. " + (f"Cause: {r['cause']}. " if r.get("cause") else "")
                     + f"Evidence: {r.get('evidence', '-')}.")
    if result.sensitivity is None:
        lines.append(f"\nThe causes are tested by `{SENSITIVITY_COMMAND}` (not run in this study).")
    lines.append("\nWhat the paper leaves open (mjleg's choice in brackets):\n")
    lines += [f"* {x}" for x in PAPER_LEAVES_OPEN]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------------------ report
TABLES = ("feasibility", "table2_ankle", "table3_knee", "supply", "comparison", "autonomy", "fallback")

#: The first lines of a ``--quick`` report (and of its stdout).
QUICK_BANNER = ("**Smoke test (`--quick`)**: a tiny swarm at a 2 ms timestep, far from converged. These "
                "numbers only show that the pipeline runs; they are not the paper's and not mjleg's results "
                "(run `mjleg study` without `--quick`).\n")


def is_smoke_test(settings: Any) -> bool:
    """Whether settings are a smoke run's (a budget below 10 particles × 10 iterations)."""
    return settings.swarm_size * settings.iterations < 100


def _sensitivity_section(result: StudyResult) -> str:
    from mjleg.study.sensitivity import SENSITIVITY_COMMAND, sensitivity_rows

    sens = result.sensitivity
    header, rows = sensitivity_rows(sens, _study_ratios(comparison(result)))
    notes = "".join(f"* {r['variant']}: {r['note']}\n" for r in sens.rows if r["note"])
    return (
        "## Sensitivity to what the paper leaves open\n\n"
        f"`{SENSITIVITY_COMMAND}`: every variant optimised at {sens.swarm_size} particles x "
        f"{sens.iterations} iterations (EC30-4p, one seed; re-measured variants use the baseline's designs), "
        + (f"in one batch of tasks with the study's optimisations ({sens.wall_time_s:.0f} s for both)"
           if sens.with_study else f"{sens.wall_time_s:.0f} s")
        + (f" ({sens.resumed_cases} optimisations resumed from the task store)" if sens.resumed_cases else "")
        + ". Compare a variant with the baseline row (same budget), not with the "
        "converged study above.\n\n" + _markdown(header, rows) + "\n" + notes
    )


def _gait_note(result: StudyResult) -> str:
    """The first note: the gait's net joint work against the paper's, for the joints the study covers."""
    w = result.net_work
    if result.both_joints:
        return (
            f"* Gait data: our stride ({result.gait_source}) needs a net ankle work of {w['ankle']:+.1f} J "
            f"and a net knee work of {w['knee']:+.1f} J per stride at 75 kg; the paper's data need "
            f"+{PAPER_NET_WORK['ankle']:g} J and {PAPER_NET_WORK['knee']:g} J. The ankle must therefore "
            f"deliver ~{100 * (w['ankle'] / PAPER_NET_WORK['ankle'] - 1):.0f} % more net work, which raises "
            "its energy, RMS torque and temperature and makes the motor constraints harder to meet; the knee "
            "has more energy available to harvest. Compare the ratios, not the joules.\n"
        )
    (joint,) = result.joints
    return (
        f"* Gait data: our stride ({result.gait_source}) needs a net {joint} work of {w[joint]:+.1f} J per "
        f"stride; the paper's data need {PAPER_NET_WORK[joint]:+g} J. Compare the ratios, not the joules.\n"
    )


def covered_text(result: StudyResult) -> str:
    """One line: which joint(s) the study covers and what a one-joint study leaves out."""
    if result.both_joints:
        return "Joints covered: knee and ankle (the gait has both).\n"
    (joint,) = result.joints
    other = "knee" if joint == "ankle" else "ankle"
    return (f"Joints covered: **{joint} only** (the gait has no {other} columns): only the {joint}'s "
            f"optimisations were run; {result.supply_note}.\n")


def _notes(result: StudyResult) -> str:
    return (
        "## Why absolute values differ from the paper\n\n"
        + _gait_note(result)
        + "* Physics: our rollout is a MuJoCo simulation (SEA controller with feedback, lock state machine "
        "driven "
        "by MuJoCo contacts, discrete-time springs), not the paper's closed-form model; lock timing and the "
        "spring engagement therefore differ in detail.\n"
        f"* Constraints: the optimisations use the {result.settings.limits!r} limit set (the paper's: bus "
        "voltage, RMS lossy motor torque <= nominal, peak speed <= the motor's maximum, and the winding "
        "temperature, the paper's thermal check); the `strict` set adds the gearhead's max. continuous input "
        "speed (maxon GP 32 HP, 8000 rpm) and output-torque limits, applied when N_red > 150. Designs marked "
        "INFEASIBLE are the least-violating ones found.\n"
        "* Budget: the study's swarm and iteration counts are given in the header; the quick mode is far "
        "from "
        "converged and its numbers only show that the pipeline works.\n"
        "* The peak torque compared is the motor torque reflected to the joint, max |tau_mot · N_red|, and "
        "the peak power the peak absolute electrical power of the joint's motor, both after a 10 ms periodic "
        "running mean (mjleg's choice: the paper states no window; on the soft SEA the rotor inertia "
        "reflected through N_red² turns the unfiltered gait's acceleration ripple into torque oscillations "
        "of a few tens of ms).\n"
        "* The knee-harvest row compares the energy each knee design returns to the supply per stride "
        "(electrical energy < 0); its note says, per design, how much it returns or draws. A row whose "
        "designs are not all feasible gets no ratio (its note names the infeasible design).\n"
        "* Strict limits: a case whose best design under the main set already satisfies the compared set is "
        "not re-optimised (removing designs cannot make a better one feasible); a case infeasible under the "
        "main set is not re-optimised either (a stricter set cannot be met where a looser one was not), "
        "and a re-optimisation starts at the relaxation step the main set was first met at (its earlier "
        "steps cannot be met by the stricter set either).\n"
    )


def _seeds_text(s: Any) -> str:
    n = getattr(s, "seeds", 1)
    return f"seed {s.seed}" if n == 1 else f"seeds {s.seed}-{s.seed + n - 1}"


def identical_designs_note(result: StudyResult) -> str:
    """Markdown note on joint/configuration groups whose optimised design is the same for every motor ("" if
    none), with the reason the data show (same seeded swarm; ranking by motor-independent violations)."""
    lines = []
    for joint, config, label in CASES:
        cases = [c for c in result.cases if (c.joint, c.config) == (joint, config)]
        if len(cases) < 2:
            continue
        designs = [c.result.design.joint(joint).to_dict() | {"motor": None} for c in cases]
        if any(d != designs[0] for d in designs[1:]):
            continue
        worst = []
        for c in cases:
            violated = [k for k in c.result.constraints if not k.satisfied]
            if violated:
                worst.append(min(violated, key=lambda k: k.relative_margin).name)
        s = result.settings
        reason = (
            f"every optimisation starts from the same seeded swarm ({_seeds_text(s)}, {s.swarm_size} "
            f"particles x {s.iterations} iterations), so the candidate designs are the same for every motor"
        )
        if len(worst) == len(cases):
            reason += (
                "; no candidate was feasible, so they were ranked by their constraint violation, led here by "
                f"{', '.join(sorted(set(worst)))}"
            )
            if set(worst) == {"gearhead_speed"}:
                reason += (
                    " (the gearhead input speed N_red·ω_joint against one gearhead limit: it depends on the "
                    "design's kinematics, not on the motor)"
                )
            reason += ", and the same candidate won each time"
        else:
            reason += "; the motor changed the cost of the candidates but not which one was best"
        lines.append(
            f"* {joint} {label}: the same design for {', '.join(c.motor for c in cases)}: {reason}. Only the "
            "energy and the motor figures differ. A larger swarm or more iterations separates them."
        )
    return "" if not lines else "## Identical designs across motors\n\n" + "\n".join(lines) + "\n"


def write_report(
    result: StudyResult, out_dir: str | Path, *, extra: Mapping[str, Any] | None = None
) -> dict[str, Path]:
    """Write the report directory; returns ``{file name: path}`` of everything written. ``extra`` keys (e.g.
    the run configuration and versions) are added to ``study.json``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, Path] = {}

    def put(name: str, text: str) -> None:
        written[name] = atomic_write_text(out / name, text)

    tables = {"feasibility": _feasibility_rows(result)}
    if "ankle" in result.joints:
        tables["table2_ankle"] = _joint_rows(result, "ankle")
    if "knee" in result.joints:
        tables["table3_knee"] = _joint_rows(result, "knee")
    if result.supply:
        tables["supply"] = _supply_rows(result)
        tables["autonomy"] = study_power.autonomy_rows(result)
        tables["fallback"] = study_power.fallback_rows(result)
    comp_rows = _with_verdicts(comparison(result), result)
    omitted = omitted_comparisons(result)
    tables["comparison"] = _comparison_table(comp_rows)
    if result.gait_names:
        tables["gaits"] = _gait_rows(result)
    if result.sensitivity is not None:
        from mjleg.study.sensitivity import sensitivity_rows

        tables["sensitivity"] = sensitivity_rows(result.sensitivity, _study_ratios(comp_rows))
    for name, (header, rows) in tables.items():
        put(f"{name}.md", _markdown(header, rows))
        put(f"{name}.csv", _csv(header, rows))
    if comp_rows:
        put("comparison_raw.csv", _csv(list(comp_rows[0]), [list(r.values()) for r in comp_rows]))
    written.update(write_figures(result, out))
    s = result.settings
    infeasible = [c.key for c in result.cases if not c.result.feasible]
    relaxed = [
        f"{c.key} ({_relax_text(c)})" for c in result.cases if c.result.problem.relax and c.result.feasible
    ]
    joint_lines = [
        f"{j.capitalize()} configurations feasible under {s.limits!r} limits, per motor: "
        + "; ".join(f"{m}: {', '.join(v) or 'none'}" for m, v in feasible_configurations(result, j).items())
        + ".\n"
        for j in (("ankle",) if "ankle" in result.joints else result.joints)
    ]
    conv = [c.result.convergence for c in result.cases]
    joint_sections = [
        *(["## Table II equivalent: ankle (energy consumed per stride)\n", _markdown(*tables["table2_ankle"])]
          if "table2_ankle" in tables else []),
        *(["## Table III equivalent: knee (E_elec < 0: the knee returns energy to the supply)\n",
           _markdown(*tables["table3_knee"])] if "table3_knee" in tables else []),
    ]
    supply_section = (
        _markdown(*tables["supply"]) if "supply" in tables
        else f"Not computed: {result.supply_note} (the study covers the {' and the '.join(result.joints)}).\n"
    )
    omitted_text = "".join(f"* {r['figure']}: {r['note']}\n" for r in omitted)
    parts = [
        "# mjleg study: the paper's optimisations and supply comparison\n",
        *([QUICK_BANNER] if is_smoke_test(s) else []),
        covered_text(result),
        f"PSO {s.swarm_size} particles × {s.iterations} iterations, {s.seeds} seed(s) per case from seed "
        f"{s.seed}, timestep {1e3 * s.timestep:g} ms, weights {s.energy_weight:g}/J and "
        f"{s.power_weight:g}/W; "
        f"limit set {s.limits!r} (compared: {', '.join(s.compare_limits) or 'none'}); relaxation steps "
        f"{list(map(dict, s.relax_steps))}; {result.tasks_run} optimisations; "
        f"wall time {result.wall_time_s:.0f} s on a {result.executor}"
        + (f" ({result.resumed_cases} optimisations resumed from the task store)" if result.resumed_cases
           else "") + ".\n",
        *joint_lines,
        *([f"Gait set (weights): {', '.join(result.gait_names)}; objective = weighted mean, constraints "
           "on the worst gait; supply, autonomy and fallback on the first gait.\n"]
          if result.gait_names else []),
        f"Feasible only after relaxing: {', '.join(relaxed) or 'none'}.\n",
        f"**No feasible design** (least-violating design reported): {', '.join(infeasible) or 'none'}.\n",
        f"Convergence (relative improvement of the best cost over the last 20 % of the iterations, best "
        f"seeds): median {100 * float(np.median(conv)):.2f} %, max {100 * float(np.max(conv)):.2f} %.\n",
        "## Feasibility per case and limit set\n",
        _markdown(*tables["feasibility"]),
        identical_designs_note(result),
        *joint_sections,
        "## Supply (EC30-4p at both joints)\n" if result.supply else "## Supply: not computed (one joint)\n",
        supply_section,
        "## Comparison with the paper's headline figures\n",
        _markdown(*tables["comparison"]),
        *(["Omitted (the study does not cover what they need):\n", omitted_text] if omitted else []),
        differences_section(comp_rows, result) if comp_rows else "",
        *([_sensitivity_section(result)] if result.sensitivity is not None else []),
        *(["## Autonomy per charge and lock actuation (EC30-4p at both joints)\n",
           _markdown(*tables["autonomy"]),
           "## Passive fallback: drivers off (battery empty)\n",
           _markdown(*tables["fallback"]),
           study_power.power_notes()] if result.supply else []),
        *(["## Each gait (designs optimised on the weighted gait set)\n", _markdown(*tables["gaits"])]
          if "gaits" in tables else []),
        _notes(result),
        "## Figures\n",
        *(f"![{f}]({f})\n" for f in FIGURES + POWER_FIGURES if f in written),
        *([f"Fig. 10-11 not drawn (nor Fig. 12-13): {result.supply_note}.\n"] if not result.supply else []),
    ]
    put("report.md", "\n".join(parts))
    payload = {
        "settings": {**dataclasses.asdict(s), "relax_steps": [dict(r) for r in s.relax_steps]},
        "limits": s.limits,
        "compare_limits": list(s.compare_limits),
        "tasks_run": result.tasks_run,
        "summaries": {name: [_summary_dict(cs) for cs in group] for name, group in result.summaries.items()},
        "wall_time_s": result.wall_time_s,
        "run": {"executor": result.executor, "resumed_cases": result.resumed_cases},
        "net_work_J": result.net_work,
        "joints": list(result.joints),
        "cases": [
            {
                "joint": c.joint,
                "config": c.config,
                "label": c.label,
                "motor": c.motor,
                "seed": c.seed,
                "limits": c.limits,
                "attempts": [
                    {"relax": a, "feasible": f, "verdict": line}
                    for (a, f), line in zip(c.attempts, c.attempt_verdicts or [None] * len(c.attempts),
                                            strict=True)
                ],
                "result": _case_result_dict(c.result, result.joints),
            }
            for c in result.cases
        ],
        "supply": [
            {
                "name": sc.name,
                "design": sc.design.to_dict(),
                "supply": _clean(sc.summary.get("supply", {})),
                "energy": _clean(sc.summary.get("energy", {})),
                "autonomy": _clean(sc.summary.get("autonomy", {})),
                "lock_actuation": _clean(sc.summary.get("lock_actuation", {})),
                "passive_fallback": _clean(sc.fallback.to_dict()) if sc.fallback is not None else None,
            }
            for sc in result.supply
        ],
        "supply_note": result.supply_note or None,
        "comparison": [_clean(r) for r in comp_rows],
        "comparison_omitted": omitted,
        "sensitivity": _clean(result.sensitivity.to_dict()) if result.sensitivity is not None else None,
        **_clean(dict(extra or {})),
    }
    put("study.json", json.dumps(payload, indent=2, allow_nan=False))
    return written


def _case_result_dict(result: OptimisationResult, joints: Sequence[str]) -> dict[str, Any]:
    """:meth:`OptimisationResult.to_dict` with the design of the joints the study covers only (on a one-joint
    gait the other unit was never simulated, so it is left out rather than shown as the default)."""
    d = result.to_dict()
    d["design"] = {j: v for j, v in d["design"].items() if j in joints}
    return d


def _summary_dict(cs: CaseSummary) -> dict[str, Any]:
    """One case under one limit set: verdict, winning seed, spread, convergence of every seed."""
    best = cs.best
    return {
        "joint": cs.joint,
        "config": cs.config,
        "label": cs.label,
        "motor": cs.motor,
        "limits": cs.limits,
        "reused": cs.reused,
        "feasibility": cs.verdict.to_dict(),
        "best_seed": best.seed,
        "seeds": [r.seed for r in cs.runs],
        "spread": {
            k: dict(zip(("min", "median", "max"), _clean(list(cs.spread(k))), strict=True))
            for k in ("objective", "electrical_energy")
        },
        "runs": [
            {
                "seed": r.seed,
                "limits": r.limits,
                "cost": _clean(r.result.cost),
                "objective": _clean(r.result.objective),
                "electrical_energy_J": _clean(r.result.metrics["electrical_energy"]),
                "feasible": r.result.feasible,
                "verdict": r.result.verdict.line,
                "convergence": _clean(r.result.convergence),
                "relax": dict(r.result.problem.relax),
            }
            for r in cs.runs
        ],
    }


def _clean(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, float | np.floating):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj
