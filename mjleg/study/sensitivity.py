"""The study's sensitivity to what the paper leaves open, and a verdict on every comparison row.

:func:`run_sensitivity` re-runs the headline comparison (:func:`mjleg.study.report.comparison`,
EC30-4p at both joints) under each choice the paper does not state (:data:`VARIANTS`): the gait's treatment
(as tabulated, or low-passed at 8 Hz), the gait's work (as published, or each joint's moment scaled to the
net work the paper states, +16 J and -12 J), the ratio the gearhead efficiency is read at, the motor data
(Table I or the datasheets), the objective weights, the peak filter window, the lock's engagement and the
end closure of the stride (the periodic spline needs its two ends equal; the paper does not say how its data's
were made so). Every variant is optimised at one small budget (:data:`SENSITIVITY_SWARM` ×
:data:`SENSITIVITY_ITERATIONS`) against a baseline run at that same budget, so a row of the table differs from
the baseline's by the choice alone.

Two variants are re-measured on the baseline's designs instead of re-optimised: the peak filter window (it
changes the compared peaks; the objective keeps its 10 ms) and the lock engagement (``eq3``: the baseline's
LPS designs with θ_r and K_p re-chosen on a grid, see :func:`lock_variant`, because the optimiser's rollouts
use the default lock).

:func:`verdicts` gives each comparison row ``reproduced`` (within :data:`TOLERANCE` of the paper's ratio),
``explained`` (one of the row's named causes, :data:`CAUSES`, brings it within the tolerance in the
sensitivity table, which is the evidence) or ``differs`` (none does; the sentence says why and what was
tried). An explanation says what it costs: how many of the nine rows its variant keeps within the tolerance
and which reproduced rows it moves out (:func:`applied_to_study`); the table counts the same per variant
(:func:`sensitivity_rows`).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from mjleg.optimise.objective import PEAK_POWER_WINDOW_S
from mjleg.runs.executors import ExecutorSpec
from mjleg.runs.task_store import TaskStore
from mjleg.sim.gait import PAPER_NET_WORK_J, Gait, load_gait, with_net_work
from mjleg.study.comparison import signed_percent
from mjleg.study.runner import (
    COMBINATIONS,
    PAPER,
    StudyCase,
    StudyResult,
    StudySettings,
    run_studies,
    supply_case,
)

__all__ = [
    "Variant", "VARIANTS", "SensitivityResult", "run_sensitivity", "verdicts", "CAUSES", "TOLERANCE",
    "SENSITIVITY_SWARM", "SENSITIVITY_ITERATIONS", "SENSITIVITY_MOTOR", "SENSITIVITY_COMMAND",
    "sensitivity_plans", "sensitivity_result",
    "sensitivity_rows", "within_band", "band_count", "applied_to_study", "end_samples_fraction",
    "gait_work_candidates", "lock_variant", "sensitivity_settings",
]

#: A row is ``reproduced`` when mjleg's ratio is within this of the paper's (5 percentage points).
TOLERANCE = 0.05
#: Budget of every sensitivity optimisation (particles × iterations; 1 ms timestep).
SENSITIVITY_SWARM = 16
SENSITIVITY_ITERATIONS = 30
#: The command that produces the sensitivity table.
SENSITIVITY_COMMAND = "mjleg study --sensitivity"
#: The motor of the comparison (the paper's Fig. 8–11).
SENSITIVITY_MOTOR = "EC30_4p"


@dataclasses.dataclass(frozen=True, kw_only=True)
class Variant:
    """One choice the paper leaves open, at one value.

    Attributes:
        key: identifier (the sensitivity table's row, the verdicts' evidence).
        choice: what the paper leaves open, in words.
        value: this variant's value, in words.
        method: ``optimised`` (every case re-optimised) or ``re-measured`` (the baseline's designs).
        gait: the variant's gait from the study's gait (``None``: the study's gait).
        settings: :class:`StudySettings` fields the variant changes.
        peak_window_s: the compared peaks' running-mean window [s].
    """

    key: str
    choice: str
    value: str
    method: str = "optimised"
    gait: Callable[[Gait], Gait] | None = None
    settings: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    peak_window_s: float = PEAK_POWER_WINDOW_S


def _reloaded(gait: Gait, **changes: float | None) -> Gait:
    """The study's gait loaded again from its source with ``changes`` to its processing (``cutoff_hz`` [Hz],
    ``closure_fraction``); its mass, period, derivative, closure, kinematics and torque source kept."""
    from mjleg.datasets import open_gait_source
    from mjleg.sim.kinematics import load_stride

    kwargs: dict[str, Any] = {"subject_mass_kg": gait.subject_mass_kg, "period_s": gait.period,
                              "cutoff_hz": gait.cutoff_hz, "derivative": gait.derivative,
                              "closure_fraction": gait.closure_fraction, "kinematics": gait.kinematics,
                              "torques": gait.torques}
    source = None if "embedded" in gait.source else open_gait_source(gait.source)
    return load_stride(source, **{**kwargs, **changes})


def _lowpass(gait: Gait) -> Gait:
    """The study's gait source low-passed at 8 Hz (zero-phase, periodic)."""
    return _reloaded(gait, cutoff_hz=8.0)


def _paper_work(gait: Gait) -> Gait:
    return with_net_work(gait, PAPER_NET_WORK_J)


def end_samples_fraction(gait: Gait) -> float:
    """The end-closure fraction that moves the end samples only: half the gait's shortest sample spacing, as
    a fraction of its period [-] (the ramps of :func:`~mjleg.sim.gait.close_periodic` then end before the
    second and the last-but-one sample; 0.72 % for the embedded Winter stride, 70 samples 15.4 ms apart)."""
    return 0.5 * float(np.min(np.diff(gait.knots))) / gait.period


def _closure_end_samples(gait: Gait) -> Gait:
    """The study's gait with only its two end samples moved to their mean (no ramp into the stride)."""
    return _reloaded(gait, closure_fraction=end_samples_fraction(gait))


def _closure_10pct(gait: Gait) -> Gait:
    """The study's gait with its ends blended over 10 % of the stride each."""
    return _reloaded(gait, closure_fraction=0.10)


#: Every variant of the sensitivity table; ``baseline`` is the study's defaults at the sensitivity budget.
VARIANTS: tuple[Variant, ...] = (
    Variant(key="baseline", choice="(mjleg's defaults)",
            value="gait as tabulated, as published, ends closed over 5 % of the stride; gearhead eta at "
                  "N_red/150; Table I; 1/J + 0.01/W; 10 ms peaks; lock: spring engages at "
                  "max(theta_r, anchor)"),
    Variant(key="gait_8hz", choice="gait treatment", value="low-passed at 8 Hz (zero-phase, periodic)",
            gait=_lowpass),
    Variant(key="gait_paper_work", choice="gait's work",
            value="moments scaled to the paper's +16 J (ankle) / -12 J (knee)", gait=_paper_work),
    Variant(key="gait_8hz_paper_work", choice="gait treatment and work", value="8 Hz and the paper's work",
            gait=lambda g: _paper_work(_lowpass(g))),
    Variant(key="closure_end_samples", choice="end closure of the stride",
            value="the end samples only, moved to their mean (no ramp; the least the periodic spline admits)",
            gait=_closure_end_samples),
    Variant(key="closure_10pct", choice="end closure of the stride",
            value="smoothstep ramps over 10 % of the stride at each end", gait=_closure_10pct),
    Variant(key="gearhead_total", choice="gearhead-efficiency basis",
            value="eta_g read at the total reduction N_red", settings={"gearhead_ratio_basis": "total"}),
    Variant(key="motor_datasheet", choice="motor data", value="manufacturers' datasheets",
            settings={"motor_data": "datasheet"}),
    Variant(key="weights_energy_only", choice="objective weights", value="1/J, no peak-power term",
            settings={"power_weight": 0.0}),
    Variant(key="weights_power_heavy", choice="objective weights", value="1/J + 0.05/W",
            settings={"power_weight": 0.05}),
    Variant(key="peak_window_0", choice="peak filter window", value="none (raw peaks)", method="re-measured",
            peak_window_s=0.0),
    Variant(key="peak_window_20ms", choice="peak filter window", value="20 ms running mean",
            method="re-measured", peak_window_s=0.02),
    Variant(key="lock_eq3", choice="lock semantics",
            value="eq. 3 literally: the spring engages at theta_r even beyond the anchor (preloaded)",
            method="re-measured"),
)

#: Per comparison row: the named causes (sensitivity variants) that may explain a difference, and the
#: sentence said when none does.
CAUSES: dict[str, tuple[tuple[str, ...], str]] = {
    "ankle_energy_lps_vs_sea": (
        ("gait_paper_work", "gait_8hz", "gait_8hz_paper_work", "motor_datasheet", "gearhead_total"),
        "the SEA ankle's energy depends on how hard its motor limits bind (it needs a relaxed RMS-torque "
        "limit), which the paper's Table II would show (its body is not in the text)",
    ),
    "ankle_energy_lps_vs_fss": (
        ("gait_paper_work", "gait_8hz", "weights_energy_only"),
        "the FSS and the LPS differ by where and how long the spring engages, which the paper's Table II "
        "parameters would pin down",
    ),
    "knee_harvest_lps_vs_sea": (
        ("gait_8hz", "gait_8hz_paper_work", "gait_paper_work", "closure_end_samples", "closure_10pct"),
        "the SEA+FSS knee's harvest is small and sensitive to the rotor inertia's share of the torque",
    ),
    "ankle_peak_torque_lps_vs_sea": (
        ("peak_window_20ms", "peak_window_0", "gait_8hz", "weights_power_heavy"),
        "the SEA ankle's peak is a short inertial spike whose height depends on the filtering",
    ),
    "ankle_peak_power_lps_vs_sea": (
        ("lock_eq3", "weights_power_heavy", "gait_8hz", "gait_8hz_paper_work", "peak_window_20ms"),
        "at the push-off power peak mjleg's LPS spring is nearly unloaded (it discharges as the ankle "
        "plantarflexes back to theta_r), so the LPS motor delivers the push-off power the SEA motor does",
    ),
    "knee_peak_torque_lps_vs_sea": (
        ("peak_window_20ms", "gait_8hz", "closure_end_samples", "closure_10pct"),
        "the knee's early-stance torque split between the spring and the motor differs",
    ),
    "battery_rms_current_lps_vs_sea": (
        ("gait_paper_work", "gait_8hz", "motor_datasheet", "closure_end_samples"),
        "the battery current follows both joints' designs and the supply's capacitor state",
    ),
    "total_energy_transfer_lps_vs_sea": (
        ("gait_paper_work", "gait_8hz", "motor_datasheet", "closure_end_samples"),
        "the battery energy sums both joints' designs and the transfer losses",
    ),
    "total_energy_transfer_fss_vs_sea": (
        ("gait_paper_work", "gait_8hz", "motor_datasheet", "closure_end_samples"),
        "the battery energy sums both joints' designs and the transfer losses",
    ),
}


@dataclasses.dataclass(frozen=True, kw_only=True)
class SensitivityResult:
    """The sensitivity table.

    Attributes:
        rows: per variant ``{"variant", "choice", "value", "method", "ratios": {row: ratio or NaN},
            "note"}``, :data:`VARIANTS` order.
        swarm_size, iterations: the budget of every optimised variant.
        wall_time_s: time the sensitivity took [s]; with ``with_study``, the time from the start of the batch
            it shared with the study's optimisations.
        resumed_cases: its optimisations loaded from the task store instead of run (a resumed study).
        with_study: its optimisations ran in one batch of tasks with the study's.
    """

    rows: tuple[dict[str, Any], ...]
    swarm_size: int
    iterations: int
    wall_time_s: float
    resumed_cases: int = 0
    with_study: bool = False

    def ratio(self, variant: str, row: str) -> float:
        for r in self.rows:
            if r["variant"] == variant:
                return float(r["ratios"].get(row, math.nan))
        return math.nan

    def to_dict(self) -> dict[str, Any]:
        return {"command": SENSITIVITY_COMMAND, "swarm_size": self.swarm_size, "iterations": self.iterations,
                "wall_time_s": self.wall_time_s, "resumed_cases": self.resumed_cases,
                "with_study": self.with_study,
                "rows": [dict(r) for r in self.rows]}


def _ratios(result: StudyResult, *, peak_window_s: float = PEAK_POWER_WINDOW_S) -> dict[str, float]:
    from mjleg.study.comparison import comparison

    return {r["figure"]: r["our_change"] for r in comparison(result, peak_window_s=peak_window_s)}


def _variant_settings(base: StudySettings, variant: Variant) -> StudySettings:
    changes = dict(variant.settings)
    electrical = base.electrical
    if "gearhead_ratio_basis" in changes:
        basis = changes.pop("gearhead_ratio_basis")
        drive = dataclasses.replace(electrical.drivetrain, gearhead_ratio_basis=basis)
        electrical = dataclasses.replace(electrical, drivetrain=drive)
    return dataclasses.replace(base, electrical=electrical, **changes)


def _variant_study(gait: Gait, settings: StudySettings, v: Variant) -> tuple[Gait, StudySettings]:
    """The gait and settings variant ``v`` optimises with."""
    return (v.gait(gait) if v.gait is not None else gait), _variant_settings(settings, v)


def sensitivity_settings(settings: StudySettings, *, swarm_size: int = SENSITIVITY_SWARM,
                         iterations: int = SENSITIVITY_ITERATIONS) -> StudySettings:
    """The study's settings at the sensitivity budget: EC30-4p only, one seed, no compared limit set."""
    return dataclasses.replace(settings, swarm_size=swarm_size, iterations=iterations, seeds=1,
                               motors=(SENSITIVITY_MOTOR,), compare_limits=())


def _optimised() -> list[int]:
    """The indices of the variants that are optimised (the first, the baseline, always)."""
    return [i for i, v in enumerate(VARIANTS) if v.method == "optimised" or i == 0]


def sensitivity_plans(gait: Gait, settings: StudySettings) -> list[tuple[Gait, StudySettings]]:
    """The studies the optimised variants run, the baseline first: ``(gait, settings)`` for
    :func:`~mjleg.study.runner.run_studies` (alone, or in one batch with the main study)."""
    return [_variant_study(gait, settings, VARIANTS[i]) for i in _optimised()]


def sensitivity_result(studies: Sequence[StudyResult], gait: Gait, settings: StudySettings, *, started: float,
                       on_variant: Callable[[str, int, int], None] | None = None,
                       with_study: bool = False) -> SensitivityResult:
    """The sensitivity table from the results of :func:`sensitivity_plans` (in its order) and the variants
    that re-measure the baseline's designs; ``started``: the ``time.perf_counter()`` its optimisations
    started at; ``with_study``: they ran in one batch with the study's."""
    import time

    total = len(VARIANTS)
    by_variant = dict(zip(_optimised(), studies, strict=True))
    baseline = by_variant[0]
    rows = []
    resumed = sum(r.resumed_cases for r in studies)
    for i, v in enumerate(VARIANTS):
        if on_variant is not None and i not in by_variant:
            on_variant(v.key, i, total)
        if i in by_variant:
            result = by_variant[i]
            ratios = _ratios(result)
            note = f"net work ankle {result.net_work['ankle']:+.1f} J, knee {result.net_work['knee']:+.1f} J"
        elif v.key == "lock_eq3":
            ratios, note = lock_variant(baseline, gait, settings)
        else:
            ratios = _ratios(baseline, peak_window_s=v.peak_window_s)
            note = "the baseline's designs, peaks re-measured"
        rows.append({"variant": v.key, "choice": v.choice, "value": v.value, "method": v.method,
                     "ratios": ratios, "note": note})
    return SensitivityResult(rows=tuple(rows), swarm_size=settings.swarm_size, iterations=settings.iterations,
                             wall_time_s=time.perf_counter() - started, resumed_cases=resumed,
                             with_study=with_study)


def run_sensitivity(
    gait: Gait,
    settings: StudySettings,
    *,
    executor: ExecutorSpec | None = None,
    store: TaskStore | None = None,
    resume: bool = False,
    on_variant: Callable[[str, int, int], None] | None = None,
    on_case: Callable[[StudyCase, int, int], None] | None = None,
) -> SensitivityResult:
    """Run every variant of :data:`VARIANTS` at the budget of ``settings`` (see :func:`sensitivity_settings`).

    Args:
        gait: the study's gait (one gait; a gait set's first).
        settings: the sensitivity's base settings (:func:`sensitivity_settings` of the study's).
        executor: where the optimisations run.
        store, resume: as for :func:`~mjleg.study.runner.run_study` (the study's own store: each variant's
            optimisations are kept under keys of their own inputs, so an interrupted study resumes its
            sensitivity too).
        on_variant: called as ``on_variant(key, done, total)`` when a variant starts (progress); the
            optimised variants start together, as ``"N optimised variants"``.
        on_case: called as each optimisation of the optimised variants finishes
            (:func:`~mjleg.study.runner.run_studies`: one batch of tasks for all of them).
    """
    import time

    t0 = time.perf_counter()
    plans = sensitivity_plans(gait, settings)
    if on_variant is not None:
        on_variant(f"{len(plans)} optimised variants", 0, len(VARIANTS))
    studies = run_studies(plans, executor=executor, on_case=on_case, fallback=False, store=store,
                          resume=resume)
    return sensitivity_result(studies, gait, settings, started=t0, on_variant=on_variant)


#: θ_r offsets below the anchor and K_p factors the ``eq3`` lock variant tries around a baseline LPS design.
_EQ3_OFFSETS_DEG = (0.0, 1.0, 2.0, 3.0, 4.0, 6.0)
_EQ3_KP_FACTORS = (0.6, 0.8, 1.0, 1.25)


def lock_angle(trace: Any, joint: str) -> float | None:  # noqa: ANN401 - mjleg.sim.trace.StrideTrace
    """The angle ``joint``'s LPS first locked at in ``trace`` [rad] (``None`` if it did not lock, or no
    trace); the other joint's lock events are not this joint's."""
    events = [e for e in trace.events if e.joint == joint and e.target == "locked"] if trace else []
    return events[0].angle if events else None


def lock_variant(baseline: StudyResult, gait: Gait, settings: StudySettings) -> tuple[dict[str, float], str]:
    """The comparison rows with the LPS springs engaging per eq. 3 (``LockSettings(engagement="eq3")``).

    Each LPS joint of ``baseline`` (EC30-4p) keeps its series stiffness and reduction; θ_r (at and beyond the
    lock angle on the free side, :data:`_EQ3_OFFSETS_DEG`, where eq. 3 preloads the spring) and K_p
    (:data:`_EQ3_KP_FACTORS` × the baseline's) are chosen on that grid by the study's cost (objective, or
    penalty when infeasible). The supply combinations with an LPS joint are simulated again with those
    designs under eq. 3 (the others have no lock and keep the baseline's). Returns the ratios of all nine
    rows and a note naming the chosen θ_r and K_p.
    """
    from mjleg.optimise.objective import evaluate_cost, joint_metrics, verdict
    from mjleg.sim.lock import LockSettings
    from mjleg.sim.rollout import RolloutSettings, simulate_design
    rollout = RolloutSettings(lock=LockSettings(engagement="eq3"))
    cases = {(c.joint, c.config, c.motor): c for c in baseline.cases}
    notes = []
    for joint in ("ankle", "knee"):
        case = baseline.case(joint, "lps", SENSITIVITY_MOTOR)
        anchor = lock_angle(case.result.trace, joint)
        if anchor is None:
            notes.append(f"{joint}: the baseline LPS never locked")
            continue
        problem = case.result.problem
        unit = case.result.design.joint(joint)
        best: tuple[float, Any] | None = None
        for off in _EQ3_OFFSETS_DEG:  # the free side is the negative angle for both joints
            for f in _EQ3_KP_FACTORS:
                u = unit.replace(engagement_angle=anchor - math.radians(off),
                                 parallel_stiffness=f * unit.parallel_stiffness)
                design = case.result.design.replace_joint(u)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    trace = simulate_design(design, gait, timestep=settings.timestep, settings=rollout,
                                            catalogue=settings.catalogue)
                m = joint_metrics(trace, design, joint, options=settings.electrical,
                                  motors=settings.catalogue)
                cost, _, _ = evaluate_cost(problem, {k: np.array([v]) for k, v in m.items()})
                if best is None or cost[0] < best[0]:
                    v = verdict(problem, m)
                    best = (float(cost[0]), dataclasses.replace(
                        case.result, design=design, metrics=m, trace=trace, feasible=v.feasible, verdict=v))
        if best is None:
            continue
        cases[(joint, "lps", SENSITIVITY_MOTOR)] = dataclasses.replace(case, result=best[1])
        u = best[1].design.joint(joint)
        notes.append(f"{joint}: theta_r {math.degrees(u.engagement_angle):.1f} deg (lock at "
                     f"{math.degrees(anchor):.1f} deg), K_p {u.parallel_stiffness:.0f} N·m/rad")
    supply = tuple(
        supply_case(s.name, cases[("ankle", ankle_cfg, SENSITIVITY_MOTOR)].result,
                    cases[("knee", knee_cfg, SENSITIVITY_MOTOR)].result, gait, settings, fallback=False,
                    lock=rollout.lock) if "lps" in (ankle_cfg, knee_cfg) else s
        for s in baseline.supply for ankle_cfg, knee_cfg in (COMBINATIONS[s.name],))
    ratios = _ratios(dataclasses.replace(baseline, cases=tuple(cases.values()), supply=supply))
    return ratios, "; ".join(notes) + "; the LPS supply combination simulated under eq. 3"


def within_band(ratios: Mapping[str, float]) -> list[str]:
    """The comparison rows (:data:`PAPER` order) whose ratio in ``ratios`` is within :data:`TOLERANCE` of the
    paper's; a row missing from ``ratios`` or NaN (not computed) is not."""
    return [k for k, paper in PAPER.items()
            if math.isfinite(ratios.get(k, math.nan)) and abs(ratios[k] - paper) <= TOLERANCE]


def band_count(ratios: Mapping[str, float]) -> str:
    """``"N of 9"`` rows of ``ratios`` within the band (:func:`within_band`), and how many are not computed,
    e.g. ``"1 of 9 (6 not computed)"``."""
    missing = sum(not math.isfinite(ratios.get(k, math.nan)) for k in PAPER)
    return f"{len(within_band(ratios))} of {len(PAPER)}" + (f" ({missing} not computed)" if missing else "")


def applied_to_study(sens: SensitivityResult, variant: str, study: Mapping[str, float]) -> dict[str, float]:
    """Variant ``variant``'s shift (its ratio minus the baseline's, both at the sensitivity budget) added to
    each of the study's ratios ``study`` (``{row: ratio}``, NaN where not computed); a row the variant or
    the baseline did not compute is NaN. The verdicts' estimate, for every row at once."""
    out = {}
    for k in PAPER:
        base, v, ours = sens.ratio("baseline", k), sens.ratio(variant, k), study.get(k, math.nan)
        out[k] = ours + (v - base) if math.isfinite(base) else v
    return out


def sensitivity_rows(sens: SensitivityResult, study: Mapping[str, float] | None = None,
                     ) -> tuple[list[str], list[list[str]]]:
    """The sensitivity table: one row per variant, one column per comparison row (its ratio, %), and how
    many of the nine rows it puts within :data:`TOLERANCE` of the paper: its own ratios, and, with the
    study's ratios ``study`` (``{row: ratio}``), its shift applied to them (:func:`applied_to_study`)."""
    keys = list(PAPER)
    band = f"rows within {100 * TOLERANCE:.0f} points"
    header = ["choice", "value", "method", *keys, band]
    header += [f"{band}, applied to this study"] if study else []
    out = [["(the paper)", "-", "-", *[signed_percent(PAPER[k]) for k in keys], "-"]
           + (["-"] if study else [])]
    for r in sens.rows:
        out.append([r["choice"], r["value"], r["method"],
                    *["-" if not math.isfinite(r["ratios"].get(k, math.nan)) else
                      signed_percent(r['ratios'][k]) for k in keys], band_count(r["ratios"])]
                   + ([band_count(applied_to_study(sens, r["variant"], study))] if study else []))
    return header, out


def verdicts(rows: Sequence[Mapping[str, Any]], sens: SensitivityResult | None) -> dict[str, dict[str, Any]]:
    """``{row: {"verdict", "cause", "evidence", "variant_rows_within", "variant_moves_out"}}`` for the
    comparison rows ``rows`` (:func:`comparison`).

    ``reproduced``: within :data:`TOLERANCE` of the paper. ``explained``: a cause of :data:`CAUSES` brings
    the row within the tolerance: its shift in ``sens`` (variant minus baseline, both at the sensitivity
    budget) added to this study's ratio (the evidence names the command, the column and the figures). Of
    the causes that do, the one that keeps the most of the nine rows within the tolerance (its shift applied
    to every row of this study, :func:`applied_to_study`) is named; ``variant_rows_within`` is that count
    and ``variant_moves_out`` the rows this study reproduces that it moves out of the band; the evidence says
    both. ``differs``: none does, or there is no sensitivity table (the evidence then says which command
    would tell). Unless explained, ``variant_rows_within`` is ``None`` and ``variant_moves_out`` empty.
    """
    study = {r["figure"]: r["our_change"] for r in rows}
    n = len(PAPER)
    out: dict[str, dict[str, Any]] = {}
    for r in rows:
        key, paper, ours = r["figure"], r["paper_change"], r["our_change"]
        causes, why = CAUSES[key]
        if not math.isfinite(ours):
            out[key] = {"verdict": "differs", "cause": r.get("note") or "not compared: no ratio",
                        "evidence": f"{key}: our ratio is not computed (see its note)"}
            continue
        gap = ours - paper
        if abs(gap) <= TOLERANCE:
            out[key] = {"verdict": "reproduced", "cause": "",
                        "evidence": f"{signed_percent(ours)} against the paper's {signed_percent(paper)} "
                                    f"(within {100 * TOLERANCE:.0f} points)"}
            continue
        if sens is None:
            out[key] = {"verdict": "differs", "cause": why,
                        "evidence": f"{signed_percent(ours)} against {signed_percent(paper)}; run "
                                    f"`{SENSITIVITY_COMMAND}` to test the causes "
                                    f"{', '.join(causes)}"}
            continue
        base = sens.ratio("baseline", key)
        tried = []
        hits = []
        for c in causes:
            shifted = applied_to_study(sens, c, study)
            est = shifted[key]
            tried.append(f"{c} {signed_percent(est)}" if math.isfinite(est) else f"{c} -")
            if math.isfinite(est) and abs(est - paper) <= TOLERANCE:
                hits.append((c, sens.ratio(c, key), est, within_band(shifted)))
        if hits:
            c, v, est, kept = max(hits, key=lambda h: len(h[3]))  # the first of the best (CAUSES order)
            variant = next(x for x in VARIANTS if x.key == c)
            moved_out = [k for k in within_band(study) if k not in kept]
            cost = (f"; applied to all {n} rows it keeps {len(kept)} of {n} within {100 * TOLERANCE:.0f} "
                    "points" + (f" and moves {len(moved_out)} reproduced row(s) out of the band "
                                f"({', '.join(moved_out)})" if moved_out else
                                ", every reproduced row among them"))
            out[key] = {"verdict": "explained",
                        "cause": f"{variant.choice}: {variant.value}",
                        "evidence": f"`{SENSITIVITY_COMMAND}`, column {key}: the {c} row moves the "
                                    f"ratio from {signed_percent(base)} (baseline) to {signed_percent(v)}; "
                                    f"applied to this study's {signed_percent(ours)} that gives "
                                    f"{signed_percent(est)} against the paper's "
                                    f"{signed_percent(paper)}" + cost,
                        "variant_rows_within": len(kept), "variant_moves_out": moved_out}
        else:
            out[key] = {"verdict": "differs", "cause": why,
                        "evidence": f"{signed_percent(ours)} against {signed_percent(paper)}; tried with "
                                    f"`{SENSITIVITY_COMMAND}` (this study's ratio shifted by each cause): "
                                    + ", ".join(tried)}
    return {k: {**v, "variant_rows_within": v.get("variant_rows_within"),
                "variant_moves_out": v.get("variant_moves_out", [])} for k, v in out.items()}


def gait_work_candidates() -> list[dict[str, Any]]:
    """Net joint work per stride of the embedded Winter stride under the processings that could give the
    paper's +16 J (ankle) / -12 J (knee) / 4 J (sum): ``{"processing", "ankle_J", "knee_J", "sum_J"}``."""
    from mjleg.sim.gait import PAPER_MASS_KG, WINTER_MASS_KG

    out = []
    for label, cutoff in (("", None), (", 8 Hz", 8.0)):
        g = load_gait(None, cutoff_hz=cutoff)
        n = 4000
        t = np.linspace(0.0, g.period, n, endpoint=False)
        s = g.sample(t)
        stance = t < g.events.toe_off * g.period
        work = {}
        for j in ("ankle", "knee"):
            p = s.torque(j) * s.velocity(j) * g.period / n
            work[j] = {"stride": p.sum(), "stance": p[stance].sum(), "positive": p[p > 0].sum(),
                       "negative": p[p < 0].sum(), "stance negative": p[stance & (p < 0)].sum()}
        scale = WINTER_MASS_KG / PAPER_MASS_KG
        cands = [
            (f"whole stride, 75 kg{label}", work["ankle"]["stride"], work["knee"]["stride"]),
            (f"stance only, 75 kg{label}", work["ankle"]["stance"], work["knee"]["stance"]),
            (f"whole stride, Winter's 56.7 kg unscaled{label}", scale * work["ankle"]["stride"],
             scale * work["knee"]["stride"]),
            (f"stance only, 56.7 kg{label}", scale * work["ankle"]["stance"], scale * work["knee"]["stance"]),
            (f"ankle positive / knee negative work, 75 kg{label}", work["ankle"]["positive"],
             work["knee"]["negative"]),
            (f"ankle stance / knee stance negative, 75 kg{label}", work["ankle"]["stance"],
             work["knee"]["stance negative"]),
        ]
        out += [{"processing": c[0], "ankle_J": float(c[1]), "knee_J": float(c[2]),
                 "sum_J": float(c[1] + c[2])} for c in cands]
    return out
