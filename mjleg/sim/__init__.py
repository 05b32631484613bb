"""The stride simulation: gait data → MuJoCo leg model → overcenter lock → kinematic rollout → stride trace.

Layer 1, above the foundations (:mod:`mjleg.errors`, :mod:`mjleg.params`, :mod:`mjleg.options`,
:mod:`mjleg.motors`, :mod:`mjleg.files`). May import the foundations only, never :mod:`mjleg.electrical`,
:mod:`mjleg.runs`, :mod:`mjleg.checks`, :mod:`mjleg.optimise` or anything above.

Modules, in the order data flows: :mod:`.gait` (Winter's stride, splines), :mod:`.model` (MJCF leg, designs
written into the model), :mod:`.lock` (the overcenter-lock state machine), :mod:`.rollout` (tracking the gait
to the periodic state), :mod:`.trace` (the recorded stride), :mod:`.signals` (periodic signal helpers).
"""
