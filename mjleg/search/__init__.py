"""Design search: design space, objective and constraints, the swarm loop, results, and the paper's study.

Layer 3. May import the foundations, :mod:`mjleg.sim` and :mod:`mjleg.electrical`; never :mod:`mjleg.checks`
or the command line.
"""
