"""Checks of a simulated design: the overcenter lock's timing against the foot–floor contact.

Layer 3, beside :mod:`mjleg.search`. May import the foundations, :mod:`mjleg.sim` and
:mod:`mjleg.electrical`; never :mod:`mjleg.search` or the command line.
"""
