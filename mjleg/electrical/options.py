"""The options of the built-in electrical stages together, for the layers above (optimiser, configuration).

Kept out of :mod:`mjleg.electrical.energy`, which loads the stages by name only (``tests/test_plugins.py``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

from mjleg.electrical.drivetrain import DrivetrainOptions
from mjleg.electrical.motor import MotorModelOptions
from mjleg.electrical.pipeline import resolve_order
from mjleg.electrical.supply import SupplyOptions
from mjleg.electrical.thermal import ThermalOptions

__all__ = ["ElectricalOptions"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class ElectricalOptions:
    """Options of the built-in electrical stages, one dataclass per stage (defaults: the paper's choices).

    Attributes:
        drivetrain: options of the ``drivetrain`` stage.
        motor_model: options of the ``motor`` stage.
        thermal: options of the ``thermal`` stage.
        supply: options of the ``supply`` stage.
    """

    drivetrain: DrivetrainOptions = dataclasses.field(default_factory=DrivetrainOptions)
    motor_model: MotorModelOptions = dataclasses.field(default_factory=MotorModelOptions)
    thermal: ThermalOptions = dataclasses.field(default_factory=ThermalOptions)
    supply: SupplyOptions = dataclasses.field(default_factory=SupplyOptions)

    def __post_init__(self) -> None:
        for field, kind in (("drivetrain", DrivetrainOptions), ("motor_model", MotorModelOptions),
                            ("thermal", ThermalOptions), ("supply", SupplyOptions)):
            if not isinstance(getattr(self, field), kind):
                raise TypeError(f"ElectricalOptions.{field} must be {kind.__name__}, "
                                f"got {type(getattr(self, field)).__name__}")

    def for_stages(self, stages: Sequence[str]) -> dict[str, Any]:
        """``{stage name: options}`` for the built-in stages among ``stages`` and their dependencies."""
        by_stage = {"drivetrain": self.drivetrain, "motor": self.motor_model, "thermal": self.thermal,
                    "supply": self.supply}
        return {name: by_stage[name] for name in resolve_order(stages) if name in by_stage}
