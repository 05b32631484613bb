"""mjleg: MuJoCo simulation and design optimisation of energy-efficient powered knee-ankle prostheses.

Packages, lowest layer first (each may import only the layers below it; ``tests/test_layout.py`` enforces it):

* foundations: :mod:`mjleg.errors`, :mod:`mjleg.params` (designs), :mod:`mjleg.options`, :mod:`mjleg.motors`
  (the motor catalogue; the MuJoCo model needs rotor inertias), :mod:`mjleg.files` (atomic outputs),
  :mod:`mjleg.identity` (version and code digest);
* :mod:`mjleg.sim`: gait → MuJoCo model → overcenter lock → rollout → stride trace;
* :mod:`mjleg.electrical`: the plugin pipeline on a stride's actuator forces (drivetrain, motor, thermal,
supply);
* :mod:`mjleg.runs` (where coarse tasks run, the task store) and :mod:`mjleg.checks` (lock timing);
* :mod:`mjleg.optimise` (design space, objective, PSO, Pareto fronts, sweeps);
* :mod:`mjleg.study` (the paper's study: tables, figures, sensitivity);
* :mod:`mjleg.viz` (Rerun recordings; the repository's ``viz/`` folder) and :mod:`mjleg.config` (the run
  configuration), then :mod:`mjleg.cli` on top.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import importlib.util
import sys
from pathlib import Path

__version__ = "0.2.0"


class _SourceVizFinder(importlib.abc.MetaPathFinder):
    """Finds ``mjleg.viz`` in a source checkout, where it is the repository's top-level ``viz/`` folder.

    Wheels ship that folder as ``mjleg/viz`` (``pyproject.toml``, force-include), so this finder only acts
    when the package has no ``viz`` subfolder of its own.
    """

    def __init__(self, folder: Path) -> None:
        self._folder = folder

    def find_spec(
        self, fullname: str, path: object = None, target: object = None
    ) -> importlib.machinery.ModuleSpec | None:
        if fullname != "mjleg.viz":
            return None
        init = self._folder / "__init__.py"
        return importlib.util.spec_from_file_location(
            fullname, init, submodule_search_locations=[str(self._folder)]
        )


_here = Path(__file__).resolve().parent
if not (_here / "viz").is_dir() and (_here.parent / "viz" / "recorder.py").is_file():
    sys.meta_path.append(_SourceVizFinder(_here.parent / "viz"))
