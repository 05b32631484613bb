"""Published multi-activity gait datasets read into mjleg strides, and the activity mix of a day.

A gait source is what ``--gait`` (or ``[gait] file``) names: a stride CSV, or a dataset with a selector after
``#``:

* ``FILE.parquet#task=stair_ascent[&subject=AB06][&speed=1.2][&step=3]``: a LocoHub phase-indexed Parquet
  file (:mod:`mjleg.datasets.locohub`, needs ``pyarrow``: ``pip install 'mjleg[datasets]'``);
* ``SUBJECT_DIR#mode=stair[&trial=NAME][&cycle=N]``: a Camargo et al. (2021) subject folder
  (:mod:`mjleg.datasets.camargo`, needs ``mat-io``).

Each gives a :class:`~mjleg.sim.gait_format.StrideTable`: the mean stride of the selected cycles in mjleg's
conventions (rad, knee flexion and ankle dorsiflexion positive, moments per kg along the positive angle), the
stride period from the cycles' durations and the stance phase from the vertical ground reaction or the gait
events, with the source, subjects and cycle count in its :class:`~mjleg.sim.gait_format.GaitOrigin`.
:func:`~mjleg.datasets.sources.open_gait_source` is the front door; :mod:`mjleg.datasets.mix` reads an
activity mix (conditions and their share of a day's strides).

Layer 2: imports :mod:`mjleg.sim.gait_format` and the foundations only.
"""

from mjleg.datasets.selection import DatasetSource
from mjleg.datasets.sources import (
    dataset_source,
    open_gait_source,
    resolve_source,
    source_file,
    source_label,
)

__all__ = ["DatasetSource", "dataset_source", "open_gait_source", "resolve_source", "source_file",
           "source_label"]
