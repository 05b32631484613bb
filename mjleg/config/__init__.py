"""Run configuration (layer 4): one TOML file resolving the options of every layer below.

:class:`RunConfig` holds one frozen section per table (``[gait]``, ``[knee]``/``[ankle]``, ``[drivetrain]``,
``[motor_model]``, ``[thermal]``, ``[supply]``, ``[limits]``, ``[rollout]``, ``[optimise]``, ``[motors]``);
it sits above the simulation, electrical and search layers because it builds their options.
"""

from mjleg.config.run_config import (
    COMMANDS,
    SECTIONS,
    RunConfig,
    config_from_mapping,
    load_config,
    provenance,
    render_toml,
    template,
    versions,
)

__all__ = [
    "COMMANDS",
    "SECTIONS",
    "RunConfig",
    "config_from_mapping",
    "load_config",
    "provenance",
    "render_toml",
    "template",
    "versions",
]
