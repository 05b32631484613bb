"""What the parts of a recording share: the buffer they write into, the colours and small send helpers.

:mod:`viz.scene`, :mod:`viz.events`, :mod:`viz.forces` and :mod:`viz.annotations` write through a
:class:`Channels` (the recorder's buffering interface, a protocol) and never import the recorder, which
composes them (:mod:`viz.recorder`).
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
import rerun as rr
import trimesh

from mjleg.sim.lock import LockState

from .paths import EntityPaths

__all__ = [
    "CONTACT_COLORS",
    "LOCK_COLORS",
    "LOCK_LABEL_COLORS",
    "REFERENCE_WIDTH",
    "SIMULATED_WIDTH",
    "Channels",
    "change_frames",
    "mesh3d",
]

#: Lock state colours (RGBA): free grey, armed amber, locked red, fixed (no lock) blue.
LOCK_COLORS: dict[int, tuple[int, int, int, int]] = {
    int(LockState.FREE): (150, 150, 150, 255),
    int(LockState.ARMED): (240, 170, 30, 255),
    int(LockState.LOCKED): (215, 40, 40, 255),
    int(LockState.FIXED): (60, 110, 200, 255),
}
#: The same states as label text (the viewer draws a label in its point's colour on a dark grey box, where
#: the springs' grey and blue would not read): near-white free, amber armed, light red locked, light blue
#: fixed.
LOCK_LABEL_COLORS: dict[int, tuple[int, int, int, int]] = {
    int(LockState.FREE): (235, 235, 235, 255),
    int(LockState.ARMED): (250, 190, 60, 255),
    int(LockState.LOCKED): (255, 120, 120, 255),
    int(LockState.FIXED): (130, 180, 255, 255),
}
#: Heel/toe contact point colours: in contact green, off grey (translucent).
CONTACT_COLORS = {True: (30, 170, 60, 255), False: (170, 170, 170, 120)}
#: Line width of a simulated series [UI points]: thin, drawn over its wide, pale reference.
SIMULATED_WIDTH = 1.5
#: Line width of a reference series (the gait's own angle or moment) [UI points].
REFERENCE_WIDTH = 6.0


class Channels(Protocol):
    """The buffer a recording is written into (implemented by :class:`viz.recorder.StrideRecorder`).

    Attributes:
        paths: the recording's entity paths.
        time: simulation time of every frame [s], ``(frames,)``.
        kept: the frames per-frame data is recorded at (sorted).
    """

    paths: EntityPaths
    time: np.ndarray
    kept: np.ndarray

    def log_static(self, path: str, *archetypes: Any) -> None:
        """Buffer static data for ``path``."""

    def send(self, path: str, columns: Any, frames: np.ndarray | None = None) -> None:
        """Buffer one ``send_columns`` call (rows at ``frames``; ``None``: the kept frames)."""


def change_frames(codes: np.ndarray) -> np.ndarray:
    """Frames where ``codes`` differs from the previous frame (frame 0 always included)."""
    codes = np.asarray(codes)
    if codes.size == 0:
        return np.zeros(0, np.int64)
    return np.flatnonzero(np.r_[True, codes[1:] != codes[:-1]])


def mesh3d(mesh: trimesh.Trimesh, color: tuple[int, int, int, int]) -> rr.Mesh3D:
    """A ``Mesh3D`` of a trimesh mesh (vertices [m], faces, vertex normals) in one colour."""
    return rr.Mesh3D(
        vertex_positions=np.asarray(mesh.vertices, np.float32),
        triangle_indices=np.asarray(mesh.faces, np.uint32),
        vertex_normals=np.asarray(mesh.vertex_normals, np.float32),
        albedo_factor=color,
    )
