"""Electrical plugins: the stages that run on a simulated stride's actuator forces.

Layer 2. May import the foundations and :mod:`mjleg.sim`; never :mod:`mjleg.runs`, :mod:`mjleg.checks`,
:mod:`mjleg.optimise` or anything above.

:mod:`.pipeline` is the plugin protocol, registry (entry-point group ``mjleg.plugins``) and runner; the
built-in stages, in pipeline order: :mod:`.drivetrain` (screw and gearhead → motor shaft), :mod:`.motor`
(winding current and voltage), :mod:`.thermal` (winding and housing temperatures), :mod:`.supply`
(battery, ultracapacitor and energy transfer), :mod:`.metrics` (energy per stride); :mod:`.energy` runs
them all on a trace and formats the results.
"""
