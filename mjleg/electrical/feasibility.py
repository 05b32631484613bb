"""Feasibility of a design: named limit sets, each constraint's value, limit and margin, a verdict per joint.

This is the one place that decides whether a design is feasible. The optimiser's penalty
(:mod:`mjleg.optimise.objective`, vectorised over a swarm through :meth:`LimitSet.violations`), its constraint
reports, ``mjleg replay``, ``mjleg check-lock`` and the study's tables (through :meth:`LimitSet.check`) all
call it, so they cannot disagree on a verdict.

Limit sets (:data:`LIMIT_SETS`):

* ``paper`` (default), the paper's constraints (section IV.C: "maximum motor voltage, RMS torque and maximum
  speed within the motor specifications", plus its thermal check): ``voltage`` peak motor terminal voltage ≤
  the bus (24 V battery); ``rms_torque`` RMS lossy motor torque (drivetrain stage) ≤ the motor's nominal
  torque; ``motor_speed`` peak motor speed ≤ the motor's maximum speed; ``winding_temperature`` periodic peak
  winding temperature ≤ the motor's maximum.
* ``strict``: ``paper`` plus the limits of the reference gearhead (maxon GP 32 HP 326666, ``gearheads.toml``)
  the catalogue knows, applied only when the design has a gearhead (N_red / 150 > 1; N_red = 150 is the ball
  screw alone): ``gearhead_speed`` peak motor speed (= gearhead input) ≤ its max. continuous input speed
  (8000 rpm); ``gearhead_torque_rms`` RMS gearhead output torque ≤ its max. continuous output torque (8 N·m);
  ``gearhead_torque_peak`` peak gearhead output torque ≤ its max. intermittent output torque (12 N·m).

The gearhead output torque drives the ball screw: |tau_ss| / (150 · eta_s), the series-spring torque brought
back through the screw with its efficiency taken against the motor (an upper bound; 0.93 N·m for a 120 N·m
joint torque, so the torque limits rarely bind).

A relaxation multiplies a limit by a factor ≥ 1 (the paper's "+20 % to 40 %" RMS torque for the ankle SEA);
it may name any constraint of the active set. The relative excess of a violated constraint is
``value / limit − 1``, for the winding temperature that of the rise over ambient,
``(T − T_amb) / (T_max − T_amb) − 1``; it is what the optimiser's penalty sums and what a verdict line prints
(``INFEASIBLE: voltage +14 %, rms_torque +37 %``; the temperature as kelvin over its limit).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from mjleg.errors import LimitsError
from mjleg.motors import Motor
from mjleg.params import BALL_SCREW_REDUCTION, check_range
from mjleg.sim.signals import peak_abs
from mjleg.sim.trace import StrideTrace

__all__ = [
    "ALL_CONSTRAINTS",
    "CONSTRAINT_DEFS",
    "DEFAULT_LIMITS",
    "FEASIBILITY_METRICS",
    "LIMIT_SETS",
    "ConstraintCheck",
    "ConstraintDef",
    "LimitSet",
    "Verdict",
    "design_feasibility",
    "format_verdicts",
    "gearhead_output_torque",
    "limit_set",
    "pipeline_metrics",
    "trace_metrics",
    "stride_issues",
    "stride_violations",
    "torque_delivery_error",
    "TORQUE_DELIVERY_LIMIT",
]


@dataclasses.dataclass(frozen=True, kw_only=True)
class ConstraintDef:
    """One constraint: which metric it bounds and by what.

    Attributes:
        name: constraint name (``--relax NAME=FACTOR``).
        metric: metric it bounds (:data:`FEASIBILITY_METRICS`).
        unit: unit of value and limit.
        limit: what the limit is, in words (reports and docs).
        gearhead_only: applies only to designs with a gearhead (N_red / 150 > 1).
    """

    name: str
    metric: str
    unit: str
    limit: str
    gearhead_only: bool = False


#: Every constraint mjleg knows, in report order.
CONSTRAINT_DEFS: dict[str, ConstraintDef] = {
    c.name: c
    for c in (
        ConstraintDef(name="voltage", metric="peak_voltage", unit="V", limit="bus (supply) voltage"),
        ConstraintDef(name="rms_torque", metric="rms_lossy_motor_torque", unit="N·m",
                      limit="motor nominal (max. continuous) torque"),
        ConstraintDef(name="motor_speed", metric="peak_motor_speed", unit="rad/s", limit="motor max. speed"),
        ConstraintDef(name="winding_temperature", metric="peak_winding_temperature", unit="°C",
                      limit="motor max. winding temperature"),
        ConstraintDef(name="gearhead_speed", metric="peak_motor_speed", unit="rad/s",
                      limit="gearhead max. continuous input speed", gearhead_only=True),
        ConstraintDef(name="gearhead_torque_rms", metric="rms_gearhead_torque", unit="N·m",
                      limit="gearhead max. continuous output torque", gearhead_only=True),
        ConstraintDef(name="gearhead_torque_peak", metric="peak_gearhead_torque", unit="N·m",
                      limit="gearhead max. intermittent output torque", gearhead_only=True),
    )
}
ALL_CONSTRAINTS: tuple[str, ...] = tuple(CONSTRAINT_DEFS)
_PAPER = ("voltage", "rms_torque", "motor_speed", "winding_temperature")
#: Named limit sets: constraint names, in report order.
LIMIT_SETS: dict[str, tuple[str, ...]] = {
    "paper": _PAPER,
    "strict": (*_PAPER, "gearhead_speed", "gearhead_torque_rms", "gearhead_torque_peak"),
}
DEFAULT_LIMITS = "paper"
#: Metrics a verdict needs, per joint (SI units; ``reduction`` decides whether the gearhead limits apply).
FEASIBILITY_METRICS: tuple[str, ...] = (
    "peak_voltage",
    "rms_lossy_motor_torque",
    "peak_motor_speed",
    "peak_winding_temperature",
    "rms_gearhead_torque",
    "peak_gearhead_torque",
    "lock_not_periodic",
    "torque_delivery_error",
    "reduction",
)
#: Largest RMS torque-delivery error of a reported stride, as a fraction of the peak gait torque [-]: beyond
#: it the joint does not get the torque its energies are computed for.
TORQUE_DELIVERY_LIMIT = 0.05
#: Largest relative excess counted per constraint (keeps non-finite metrics ordered in the penalty).
MAX_EXCESS = 1e3


def _ambient_C() -> float:
    from mjleg.electrical.thermal import ThermalOptions

    return float(ThermalOptions().ambient_C)


def _reference_gearhead() -> Mapping[str, Any]:
    from mjleg.electrical.drivetrain import gearhead_data

    return gearhead_data()["reference_gearhead"]


def _screw_efficiency() -> float:
    from mjleg.electrical.drivetrain import DrivetrainOptions

    return float(DrivetrainOptions().screw_efficiency)


# ------------------------------------------------------------------------------------------- limit sets
@dataclasses.dataclass(frozen=True, kw_only=True)
class LimitSet:
    """A named set of constraints with its relaxations (build it with :func:`limit_set`, which validates).

    Attributes:
        name: ``paper`` or ``strict`` (:data:`LIMIT_SETS`).
        constraints: the set's constraint names, in report order.
        relax: ``{constraint name: factor ≥ 1}`` multiplying that constraint's limit.
        supply_voltage: bus voltage the motor voltage must stay within [V].
        ambient_C: ambient the winding temperature's relative excess is measured from [°C].
    """

    name: str
    constraints: tuple[str, ...]
    relax: Mapping[str, float] = dataclasses.field(default_factory=dict)
    supply_voltage: float = 24.0
    ambient_C: float = 25.0

    def nominal_limits(self, motor: Motor, reduction: float | np.ndarray) -> dict[str, np.ndarray]:
        """Unrelaxed limit of each constraint of the set; inf where a gearhead limit does not apply."""
        red = np.asarray(reduction, dtype=float)
        has_gearhead = red / BALL_SCREW_REDUCTION > 1.0 + 1e-12
        gh = _reference_gearhead()
        raw = {
            "voltage": self.supply_voltage,
            "rms_torque": motor.nominal_torque_Nm,
            "motor_speed": motor.max_speed_rad_s,
            "winding_temperature": motor.max_winding_temperature_C,
            "gearhead_speed": float(gh["max_input_speed_rad_s"]),
            "gearhead_torque_rms": float(gh["max_continuous_output_torque_Nm"]),
            "gearhead_torque_peak": float(gh["max_intermittent_output_torque_Nm"]),
        }
        out = {}
        for c in self.constraints:
            value = np.full(red.shape, raw[c])
            out[c] = np.where(has_gearhead, value, np.inf) if CONSTRAINT_DEFS[c].gearhead_only else value
        return out

    def limit_values(self, motor: Motor, reduction: float | np.ndarray) -> dict[str, np.ndarray]:
        """Relaxed limit of each constraint of the set (inf: does not apply)."""
        return {k: v * self.relax.get(k, 1.0) for k, v in self.nominal_limits(motor, reduction).items()}

    def _excess(self, name: str, value: np.ndarray, limit: np.ndarray) -> np.ndarray:
        """Relative excess ``value/limit − 1`` (temperature: of the rise over ambient), clipped to
        [0, :data:`MAX_EXCESS`]; NaN (a failed rollout) counts as the cap."""
        with np.errstate(invalid="ignore", divide="ignore"):
            if name == "winding_temperature":
                r = (value - self.ambient_C) / (limit - self.ambient_C) - 1.0
            else:
                r = value / limit - 1.0
        r = np.where(np.isnan(r), MAX_EXCESS, r)
        return np.clip(r, 0.0, MAX_EXCESS)

    def violations(self, motor: Motor, metrics: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """Relative excess of every constraint of the set, vectorised over designs (the optimiser's penalty).

        Args:
            motor: the joint's motor.
            metrics: ``{metric: array (n,)}`` holding :data:`FEASIBILITY_METRICS`.
        """
        limits = self.limit_values(motor, metrics["reduction"])
        return {
            **{c: self._excess(c, np.asarray(metrics[CONSTRAINT_DEFS[c].metric], dtype=float), limits[c])
               for c in self.constraints},
            **stride_violations(metrics),
        }

    def check(self, motor: Motor, metrics: Mapping[str, float], *, joint: str) -> Verdict:
        """Verdict of one joint: every constraint of the set with value, limit and margin.

        Args:
            motor: the joint's motor.
            metrics: ``{metric: value}`` holding :data:`FEASIBILITY_METRICS` (SI units; ``None`` or NaN: the
                figure could not be computed, which counts as violated).
            joint: ``knee`` or ``ankle`` (for the report).
        """
        reduction = float(metrics["reduction"])
        nominal = self.nominal_limits(motor, reduction)
        checks = []
        for c in self.constraints:
            d = CONSTRAINT_DEFS[c]
            raw = metrics.get(d.metric)
            value = math.nan if raw is None else float(raw)
            factor = float(self.relax.get(c, 1.0))
            limit = float(nominal[c]) * factor
            applies = math.isfinite(limit)
            excess = float(self._excess(c, np.array(value), np.array(limit)))
            margin = limit - value
            checks.append(
                ConstraintCheck(
                    name=c,
                    value=value,
                    limit=limit,
                    margin=margin,
                    relative_margin=margin / limit if applies and limit != 0.0 else math.inf,
                    excess=excess,
                    satisfied=bool(value <= limit) if applies else True,
                    applies=applies,
                    relaxation=factor,
                    nominal_limit=float(nominal[c]),
                    unit=d.unit,
                )
            )
        return Verdict(joint=joint, limits=self.name, relax=dict(self.relax), checks=tuple(checks),
                       stride_issues=stride_issues(metrics))

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "constraints": list(self.constraints),
            "relax": dict(self.relax),
            "supply_voltage_V": self.supply_voltage,
        }


def limit_set(
    name: str = DEFAULT_LIMITS, *, relax: Mapping[str, float] | None = None, supply_voltage: float = 24.0
) -> LimitSet:
    """The validated limit set ``name`` with relaxations.

    Args:
        name: ``paper`` (default) or ``strict``.
        relax: ``{constraint: factor ≥ 1}``; every name must belong to the set.
        supply_voltage: bus voltage [V], > 0.

    Raises:
        LimitsError: unknown set, a relaxation of a constraint outside the set, a factor < 1 or not finite, or
            a bad supply voltage.
    """
    if name not in LIMIT_SETS:
        raise LimitsError(f"unknown limit set {name!r}; limit sets: {sorted(LIMIT_SETS)}")
    constraints = LIMIT_SETS[name]
    out: dict[str, float] = {}
    for key, factor in (relax or {}).items():
        if key not in constraints:
            other = [s for s, cs in LIMIT_SETS.items() if key in cs]
            hint = f" (it is in limit set {other[0]!r}: use --limits {other[0]})" if other else ""
            raise LimitsError(
                f"relax: unknown constraint {key!r} for limit set {name!r}{hint}; "
                f"constraints: {list(constraints)}"
            )
        f = check_range(f"relax.{key}", factor, error=LimitsError)  # a finite number
        if f < 1.0:
            raise LimitsError(f"relax.{key} = {f:g} must be ≥ 1 (a factor on the limit)")
        out[key] = f
    sv = check_range("supply_voltage", supply_voltage, low=0.0, low_inclusive=False, error=LimitsError)
    return LimitSet(name=name, constraints=constraints, relax=out, supply_voltage=sv, ambient_C=_ambient_C())


# --------------------------------------------------------------------------------------------- verdicts
def _json(v: float) -> float | None:
    return v if math.isfinite(v) else None


@dataclasses.dataclass(frozen=True, kw_only=True)
class ConstraintCheck:
    """One constraint at a design.

    Attributes:
        name: constraint name (:data:`CONSTRAINT_DEFS`).
        value: the design's value [unit] (NaN: could not be computed).
        limit: the relaxed limit [unit]; inf when the constraint does not apply (no gearhead).
        margin: ``limit − value`` [unit] (negative: violated).
        relative_margin: ``margin / limit`` [-].
        excess: relative excess over the limit [-] (0 when satisfied; for the temperature, of the rise over
            ambient), the term the optimiser's penalty sums.
        satisfied: ``value ≤ limit`` (True when the constraint does not apply).
        applies: False for a gearhead limit on a design without gearhead.
        relaxation: factor applied to the nominal limit [-].
        nominal_limit: the unrelaxed limit [unit].
        unit: unit of value, limit and margin.
    """

    name: str
    value: float
    limit: float
    margin: float
    relative_margin: float
    excess: float
    satisfied: bool
    applies: bool
    relaxation: float
    nominal_limit: float
    unit: str

    @property
    def overshoot_text(self) -> str:
        """``voltage +14 %`` (temperature: ``winding_temperature +12 K``): a violated constraint in words."""
        if not math.isfinite(self.value):
            return f"{self.name} not computed"
        if self.name == "winding_temperature":
            return f"{self.name} +{_excess(self.value - self.limit)} K"
        return f"{self.name} +{_excess(100.0 * (self.value / self.limit - 1.0))} %"

    def to_dict(self) -> dict[str, Any]:
        """JSON: ``name, value, limit, margin, satisfied`` (the contract), then the rest (inf/NaN: null)."""
        return {
            "name": self.name,
            "value": _json(self.value),
            "limit": _json(self.limit),
            "margin": _json(self.margin),
            "satisfied": self.satisfied,
            "applies": self.applies,
            "unit": self.unit,
            "relative_margin": _json(self.relative_margin),
            "excess": _json(self.excess),
            "relaxation": self.relaxation,
            "nominal_limit": _json(self.nominal_limit),
        }


def relax_text(relax: Mapping[str, float], *, times: str = "x") -> str:
    """``rms_torque x1.4, voltage x1.2`` (in the mapping's order; ``times`` the sign between name and factor,
    ``×`` in figures), ``""`` for no relaxation."""
    return ", ".join(f"{k} {times}{v:g}" for k, v in relax.items())


def _excess(x: float) -> str:
    """A positive excess as an engineer writes it: whole numbers from 0.5 up, two significant digits below
    (never ``0`` for a non-zero excess)."""
    return f"{x:.0f}" if x >= 0.5 else f"{x:.2g}"


@dataclasses.dataclass(frozen=True, kw_only=True)
class Verdict:
    """Feasibility of one joint under one limit set.

    Attributes:
        joint: ``knee`` or ``ankle``.
        limits: name of the limit set.
        relax: relaxations applied.
        checks: one :class:`ConstraintCheck` per constraint of the set.
        stride_issues: why the stride cannot be reported, in words (:func:`stride_issues`: a lock that does
            not repeat, a torque-delivery error above :data:`TORQUE_DELIVERY_LIMIT`); any makes the design
            not feasible, whatever its constraints say.
        supply_mode: the supply mode the verdict judges (:data:`JUDGED_SUPPLY_MODE`), ``None`` when no
            validity flags were given (the optimiser's verdict on its metrics alone).
        validity: this joint's figures outside the model's validity in the judged mode, in words
            (``driver_gain 1.03``); any makes the design not feasible.
        other_mode: the same for the other supply mode: named beside the verdict, not judged.
    """

    joint: str
    limits: str
    relax: Mapping[str, float]
    checks: tuple[ConstraintCheck, ...]
    stride_issues: tuple[str, ...] = ()
    supply_mode: str | None = None
    validity: tuple[str, ...] = ()
    other_mode: tuple[str, ...] = ()

    @property
    def feasible(self) -> bool:
        return all(c.satisfied for c in self.checks) and not self.stride_issues and not self.validity

    @property
    def violated(self) -> tuple[ConstraintCheck, ...]:
        return tuple(c for c in self.checks if not c.satisfied)

    def check(self, name: str) -> ConstraintCheck:
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(f"constraint {name!r} is not in limit set {self.limits!r}")

    @property
    def line(self) -> str:
        """``FEASIBLE`` or ``INFEASIBLE: voltage +14 %, rms_torque +37 %`` (worst excess first)."""
        other = ""
        if self.other_mode:
            mode = OTHER_SUPPLY_MODE.removeprefix("supply ")
            other = f" (outside the model's validity {mode}: {', '.join(self.other_mode)}; not judged)"
        if self.feasible:
            return "FEASIBLE" + other
        worst = sorted(self.violated, key=lambda c: -c.excess)
        issues = [f"{issue} (the stride is not valid)" for issue in self.stride_issues]
        issues += [f"{issue} (outside the model's validity)" for issue in self.validity]
        return "INFEASIBLE: " + ", ".join(issues + [c.overshoot_text for c in worst]) + other

    def to_dict(self) -> dict[str, Any]:
        """JSON form: ``{"feasible", "limits", "constraints": [...]}`` (the contract) plus ``verdict``
        (:attr:`line`) and ``relax``."""
        return {
            "feasible": self.feasible,
            "limits": self.limits,
            "verdict": self.line,
            "relax": dict(self.relax),
            "constraints": [c.to_dict() for c in self.checks],
            "stride_issues": list(self.stride_issues),
            "supply_mode": self.supply_mode,
            "validity": list(self.validity),
            "other_mode_validity": list(self.other_mode),
        }


# --------------------------------------------------------------------------------------------- metrics
def gearhead_output_torque(series_torque: np.ndarray, *, screw_efficiency: float | None = None) -> np.ndarray:
    """Gearhead output torque that drives the ball screw, |tau_ss| / (150 · eta_s) [N·m] (upper bound: the
    screw's efficiency is taken against the motor in both power directions).

    Args:
        series_torque: series-spring torque on the joint over the stride [N·m].
        screw_efficiency: eta_s [-]; default the drivetrain's (0.86).
    """
    eta = _screw_efficiency() if screw_efficiency is None else float(screw_efficiency)
    return np.abs(np.asarray(series_torque, dtype=float)) / (BALL_SCREW_REDUCTION * eta)


#: A gait torque peak below this [N·m] is an unloaded joint: its torque delivery is not judged.
MIN_GAIT_TORQUE_NM = 1e-6


def torque_delivery_error(trace: StrideTrace, joint: str) -> float:
    """RMS of delivered minus gait torque over the peak |gait torque| [-] (0 for an unloaded joint)."""
    jt = trace.joint(joint)
    return float(_delivery_error(np.asarray(jt.torque_error_rms), np.asarray(peak_abs(jt.gait_torque))))


def _delivery_error(error_rms: np.ndarray, peak_gait: np.ndarray) -> np.ndarray:
    """Torque delivery error from the RMS torque error and the peak |gait torque| [N·m] (0 where the joint is
    unloaded: a peak below :data:`MIN_GAIT_TORQUE_NM`)."""
    loaded = peak_gait > MIN_GAIT_TORQUE_NM
    return np.where(loaded, error_rms / np.where(loaded, peak_gait, 1.0), 0.0)


def trace_metrics(trace: StrideTrace, joint: str) -> dict[str, float]:
    """The feasibility metrics that come from the rollout alone: reduction, peak motor speed, the gearhead
    output torque (peak and RMS), and whether the stride can be reported: ``lock_not_periodic`` (1.0 when the
    lock ends the stride in another state than it started it in) and ``torque_delivery_error`` (RMS of
    delivered minus gait torque over the peak gait torque)."""
    return {k: float(v[0]) for k, v in bank_trace_metrics([trace], joint).items()}


def bank_trace_metrics(traces: Sequence[StrideTrace], joint: str) -> dict[str, np.ndarray]:
    """:func:`trace_metrics` of every trace of a bank (same stride grid), as arrays ``(len(traces),)``."""
    jts = [t.joint(joint) for t in traces]

    def stack(name: str) -> np.ndarray:
        return np.stack([getattr(j, name) for j in jts])

    tau = gearhead_output_torque(stack("series_torque"))
    gait = stack("gait_torque")
    peak_gait = np.max(np.abs(gait), axis=-1)
    error_rms = np.sqrt(np.mean((stack("delivered_torque") - gait) ** 2, axis=-1))
    delivery = _delivery_error(error_rms, peak_gait)
    return {
        "reduction": np.array([float(j.reduction) for j in jts]),
        "peak_motor_speed": np.max(np.abs(stack("motor_speed")), axis=-1),
        "rms_gearhead_torque": np.sqrt(np.mean(np.square(tau), axis=-1)),
        "peak_gearhead_torque": np.max(np.abs(tau), axis=-1),
        "lock_not_periodic": np.array([0.0 if j.lock_periodic else 1.0 for j in jts]),
        "torque_delivery_error": delivery,
    }


def stride_violations(metrics: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """Relative excess of the stride checks, vectorised over designs (0 where the stride can be reported):
    ``lock_not_periodic`` (1 per non-repeating lock) and ``torque_delivery`` (error / limit − 1). Metrics
    without these keys (an older caller) give no entry."""
    out: dict[str, np.ndarray] = {}
    if "lock_not_periodic" in metrics:
        out["lock_not_periodic"] = np.asarray(metrics["lock_not_periodic"], dtype=float)
    if "torque_delivery_error" in metrics:
        err = np.asarray(metrics["torque_delivery_error"], dtype=float)
        with np.errstate(invalid="ignore"):
            out["torque_delivery"] = np.clip(np.nan_to_num(err / TORQUE_DELIVERY_LIMIT - 1.0, nan=MAX_EXCESS),
                                             0.0, MAX_EXCESS)
    return out


def stride_issues(metrics: Mapping[str, Any]) -> tuple[str, ...]:
    """The stride checks one design fails, in words (``lock_not_periodic``, ``torque_delivery 18 %``)."""
    out = []
    if float(metrics.get("lock_not_periodic", 0.0)) > 0.0:
        out.append("lock_not_periodic")
    err = float(metrics.get("torque_delivery_error", 0.0))
    if not err <= TORQUE_DELIVERY_LIMIT:
        out.append(f"torque_delivery {100.0 * err:.0f} %")
    return tuple(out)


def pipeline_metrics(trace: StrideTrace, summary: Mapping[str, Any], joint: str) -> dict[str, float]:
    """:data:`FEASIBILITY_METRICS` of ``joint`` from an electrical pipeline summary
    (:func:`mjleg.electrical.energy.summary_dict`; needs the ``energy`` and ``thermal`` stages) and its trace.

    A figure the summary gives as ``None`` (non-finite, e.g. thermal runaway) becomes inf (violated).
    """
    from mjleg.errors import PluginError

    missing = [s for s in ("energy", "thermal") if s not in summary]
    if missing:
        raise PluginError(f"feasibility needs the electrical stage(s) {missing}; run them with the pipeline")

    def figure(stage: str, key: str) -> float:
        v = summary[stage].get(joint, {}).get(key)
        return math.inf if v is None else float(v)

    return {
        **trace_metrics(trace, joint),
        "peak_voltage": figure("energy", "peak_voltage"),
        "rms_lossy_motor_torque": figure("energy", "rms_lossy_motor_torque"),
        "peak_winding_temperature": figure("thermal", "peak_winding_temperature"),
    }


#: The supply mode a replayed verdict judges: mjleg's design, the knee's regenerated energy moved to the
#: ankle through the ultracapacitor (the study's comparisons are with transfer too).
JUDGED_SUPPLY_MODE = "supply with transfer"
#: The supply mode named beside the verdict, not judged.
OTHER_SUPPLY_MODE = "supply without transfer"
#: Validity flags the verdict already counts as stride issues.
_STRIDE_QUANTITIES = ("lock_not_periodic", "torque_delivery")


def _flag_words(flag: Mapping[str, Any]) -> str:
    value = flag.get("value")
    shown = f"{value:.4g}" if isinstance(value, int | float) else str(value)
    return f"{flag.get('quantity')} {shown}"


def mode_flags(flags: Sequence[Mapping[str, Any]], joint: str, mode: str) -> tuple[str, ...]:
    """The validity flags (``validity["flags"]`` of a summary) on ``joint``'s figures in the supply ``mode``,
    in words: the joint's own flags, its flags in that mode and the mode's supply flags."""
    wheres = {joint, f"{joint} ({mode})", mode} if mode == JUDGED_SUPPLY_MODE else {f"{joint} ({mode})", mode}
    return tuple(_flag_words(f) for f in flags
                 if f.get("where") in wheres and f.get("quantity") not in _STRIDE_QUANTITIES)


def design_feasibility(
    trace: StrideTrace,
    summary: Mapping[str, Any],
    motors: Mapping[str, Motor],
    limits: LimitSet | None = None,
) -> dict[str, Verdict]:
    """Verdict of every joint of a replayed design (``summary["feasibility"]`` of ``mjleg replay``), on
    :data:`JUDGED_SUPPLY_MODE`: a figure of that mode outside the model's validity (the summary's
    ``validity`` flags) makes it not feasible; one of the other mode is named beside it.

    Args:
        trace: the stride.
        summary: the electrical pipeline's summary dictionary (energy and thermal stages; its ``validity``).
        motors: ``{joint: Motor}`` (:func:`mjleg.electrical.pipeline.resolve_motors`).
        limits: the limit set (default: ``paper``, no relaxation).
    """
    ls = limits if limits is not None else limit_set()
    flags = (summary.get("validity") or {}).get("flags") or []
    out = {}
    for j in trace.joints:
        v = ls.check(motors[j], pipeline_metrics(trace, summary, j), joint=j)
        violated = {c.name for c in v.violated}  # a flag a violated constraint already names is said once
        judged = tuple(w for w in mode_flags(flags, j, JUDGED_SUPPLY_MODE) if w.split()[0] not in violated)
        out[j] = dataclasses.replace(v, supply_mode=JUDGED_SUPPLY_MODE, validity=judged,
                                     other_mode=mode_flags(flags, j, OTHER_SUPPLY_MODE))
    return out


def format_verdicts(verdicts: Mapping[str, Verdict]) -> str:
    """Plain-text constraint table (value, limit, margin per constraint and joint) and one verdict line per
    joint."""
    if not verdicts:
        return ""
    first = next(iter(verdicts.values()))
    relax = relax_text(first.relax) or "none"
    mode = "" if first.supply_mode is None else f", judged on the {first.supply_mode}"
    lines = [f"Feasibility (limit set {first.limits!r}, relaxation: {relax}{mode})",
             f"  {'joint':6s}{'constraint':22s}{'value':>12s}{'limit':>12s}{'margin':>12s}  unit    status"]
    for joint, v in verdicts.items():
        for c in v.checks:
            if not c.applies:
                lines.append(f"  {joint:6s}{c.name:22s}{c.value:12.4g}{'-':>12s}{'-':>12s}  {c.unit:6s}  "
                             "n/a (no gearhead)")
                continue
            status = "ok" if c.satisfied else "VIOLATED"
            lines.append(f"  {joint:6s}{c.name:22s}{c.value:12.4g}{c.limit:12.4g}{c.margin:12.4g}  "
                         f"{c.unit:6s}  {status}")
    lines += [f"  {joint} verdict: {v.line}" for joint, v in verdicts.items()]
    return "\n".join(lines)
