"""mjleg: MuJoCo simulation and design optimisation of energy-efficient powered knee-ankle prostheses."""

__version__ = "0.1.0"
