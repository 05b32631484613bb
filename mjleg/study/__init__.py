"""The paper's study: every configuration and motor optimised, the supply combinations, Tables II/III, the
figures, the power budget and the sensitivity of the results to the choices the paper leaves open.

Front door: :func:`mjleg.study.runner.run_study` (settings in :mod:`mjleg.study.settings`), then
:func:`mjleg.study.report.write_report`.

Layer 5. May import the foundations and layers 1–4 (:mod:`mjleg.sim`, :mod:`mjleg.electrical`,
:mod:`mjleg.runs`, :mod:`mjleg.checks`, :mod:`mjleg.optimise`); never :mod:`mjleg.viz`, :mod:`mjleg.config` or
the command line.
"""
