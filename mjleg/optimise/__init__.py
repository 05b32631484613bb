"""The design search: a design space, the problem it is scored on, and the searches over it — particle swarm
(PSO), NSGA-II trade-off fronts, multi-gait sets, seed repeats and exhaustive grid sweeps.

Front door: :func:`mjleg.optimise.optimiser.optimise` (with :func:`~mjleg.optimise.objective.make_problem` and
:class:`~mjleg.optimise.swarm.PSOSettings`); :func:`mjleg.optimise.pareto.run_pareto` and
:func:`mjleg.optimise.sweep.run_sweep` for fronts and sweeps.

Layer 4. May import the foundations, :mod:`mjleg.sim`, :mod:`mjleg.electrical` and :mod:`mjleg.runs`; never
:mod:`mjleg.checks`, :mod:`mjleg.study` or the command line.
"""
