"""What every study figure shares: one colour per configuration, the designs of each supply combination, and
how a figure flags an infeasible design (:mod:`mjleg.study.figures` and :mod:`mjleg.study.power` draw with
them)."""

from __future__ import annotations

from typing import Any

from mjleg.electrical.feasibility import relax_text as feasibility_relax_text
from mjleg.motors import paper_name
from mjleg.study.runner import FIGURE_MOTOR, StudyResult


def relax_text(relax: dict[str, float]) -> str:
    """``rms_torque ×1.4`` (the relaxations a design was feasible with), ``""`` for none."""
    return feasibility_relax_text(dict(sorted(relax.items())), times="×")

__all__ = ["COMBINATION_DESIGNS", "CONFIG_COLORS", "FLAG_COLOR", "figure_motor", "flag_text",
           "infeasible_designs", "paper_name", "relaxed_designs", "relax_text"]

#: One colour per configuration in every figure (config key of the optimisation; the supply combination
#: ``SEA`` / ``FSS`` / ``LPS`` takes the colour of its ankle configuration).
CONFIG_COLORS: dict[str, str] = {"sea": "#1f77b4", "fss": "#ff7f0e", "lps": "#2ca02c"}


def figure_motor(result: StudyResult) -> str:
    """The motor the figures show: :data:`~mjleg.study.runner.FIGURE_MOTOR` if the study has it, else its
    first motor."""
    motors = result.settings.motors
    return FIGURE_MOTOR if FIGURE_MOTOR in motors else motors[0]


#: Which designs each supply combination uses: (joint, config).
COMBINATION_DESIGNS: dict[str, tuple[tuple[str, str], ...]] = {
    "SEA": (("ankle", "sea"), ("knee", "sea")),
    "FSS": (("ankle", "fss"), ("knee", "sea")),
    "LPS": (("ankle", "lps"), ("knee", "lps")),
}
#: Colour of an infeasibility flag.
FLAG_COLOR = "firebrick"


def _combination_cases(result: StudyResult, name: str) -> list[tuple[str, Any]]:
    """``(joint, StudyCase)`` of each design of supply combination ``name`` the study holds (figure motor)."""
    motor = figure_motor(result)
    out = []
    for joint, config in COMBINATION_DESIGNS.get(name, ()):
        try:
            out.append((joint, result.case(joint, config, motor)))
        except KeyError:
            continue
    return out


def infeasible_designs(result: StudyResult, name: str) -> list[str]:
    """The infeasible designs of supply combination ``name`` (``["ankle sea", ...]``, figure motor)."""
    return [f"{joint} {case.label}" for joint, case in _combination_cases(result, name)
            if not case.result.feasible]


def flag_text(result: StudyResult, name: str, *, sep: str = " ") -> str:
    """``"INFEASIBLE: ankle SEA"`` for a combination with an infeasible design, ``"relaxed: rms_torque ×1.4"``
    for one feasible only after a relaxation (the relaxations of its designs), else ``""``."""
    bad = infeasible_designs(result, name)
    if bad:
        return f"{sep}INFEASIBLE: {', '.join(bad)}"
    texts = sorted({d.partition(" (")[2].rstrip(")") for d in relaxed_designs(result, name)})
    return "" if not texts else f"{sep}relaxed: {', '.join(texts)}"


def relaxed_designs(result: StudyResult, name: str) -> list[str]:
    """The feasible designs of supply combination ``name`` that needed a relaxed limit
    (``["ankle SEA (rms_torque ×1.4)"]``, figure motor)."""
    return [f"{joint} {case.label} ({relax_text(dict(case.result.problem.relax))})"
            for joint, case in _combination_cases(result, name)
            if case.result.feasible and case.result.problem.relax]
