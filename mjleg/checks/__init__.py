"""Checks of a simulated design: the overcenter lock's timing against the foot–floor contact.

Layer 3, beside :mod:`mjleg.runs`. May import the foundations, :mod:`mjleg.sim` and
:mod:`mjleg.electrical`; never :mod:`mjleg.runs`, :mod:`mjleg.optimise`, :mod:`mjleg.study` or the command
line.
"""
