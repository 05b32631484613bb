"""The Camargo et al. (2021) layout (J Biomech 119:110320; Mendeley Data doi:10.17632/fcgm3chfff.2):
a subject folder ``AB06/SESSION/MODE/{ik,id,gcRight,...}/TRIAL.mat`` (modes ``levelground``, ``ramp``,
``stair``, ``treadmill``), each file a MATLAB table (variable ``data``, read with the ``mat-io`` package:
scipy cannot read MATLAB tables) with the time ``Header`` [s]; the subjects' masses in ``SubjectInfo.mat``
(a table with ``Subject`` and ``Weight`` [kg]) in the subject folder's parent (or in the folder itself).

Columns read, in OpenSim's units and signs (as LocoHub's conversion of this dataset reads them):

* ``ik/``: ``knee_angle_r`` [deg, flexion negative], ``ankle_angle_r`` [deg, dorsiflexion positive], and for
  the thigh ``hip_flexion_r`` + ``pelvis_tilt`` [deg] if both are there;
* ``id/``: ``knee_angle_r_moment`` [N·m, along knee_angle_r: extensor positive], ``ankle_angle_r_moment``
  [N·m, dorsiflexor positive], divided by the subject's ``Weight``;
* ``gcRight/``: ``HeelStrike`` and ``ToeOff``, each a 0–100 % ramp that restarts at the right foot's event: a
  cycle runs from one ``HeelStrike`` restart to the next, its toe-off is the ``ToeOff`` restart between them.

Selector keys: ``mode`` (required), ``session`` (the date folder; default: every one), ``trial`` (a file stem;
default: every trial of the mode) and ``cycle`` (one cycle: its number, from 1, over the selected trials).
Every complete cycle of a trial is averaged: a stair or ramp trial also holds the level strides before and
after the flight and the turn (select them with ``trial=`` and ``cycle=``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from mjleg.datasets.selection import DatasetSource
from mjleg.datasets.strides import POINTS, Cycles, check_values, mean_stride
from mjleg.errors import GaitError
from mjleg.reading import regular_file
from mjleg.sim.gait_format import StrideTable

__all__ = ["read_camargo", "KEYS"]

KEYS = ("mode", "session", "trial", "cycle")
#: Largest MATLAB file read [bytes] (a Camargo trial file is a few MB).
MAX_FILE_BYTES = 256 * 2**20
_DEG = math.pi / 180.0


def _load(path: Path) -> Any:  # noqa: ANN401 - a pandas DataFrame (mat-io's MATLAB table)
    """The MATLAB table in ``path`` (the variable ``data``, else the first table)."""
    regular_file(path, what="Camargo .mat file", error=GaitError, limit=MAX_FILE_BYTES)
    try:
        import matio
    except ImportError:
        raise GaitError("reading a Camargo folder needs mat-io: pip install 'mjleg[datasets]'") from None
    try:
        loaded = matio.load_from_mat(str(path))
    except Exception as exc:  # noqa: BLE001 - mat-io raises several types for a bad file
        raise GaitError(f"{path}: not a readable MATLAB file ({type(exc).__name__}: {exc})") from None
    tables = {k: v for k, v in loaded.items() if hasattr(v, "columns")}
    if not tables:
        raise GaitError(f"{path}: holds no MATLAB table (variables {sorted(loaded)})")
    return tables.get("data", next(iter(tables.values())))


def _columns(path: Path, table: Any, columns: tuple[str, ...]) -> dict[str, np.ndarray]:  # noqa: ANN401
    """The numeric ``columns`` of ``table`` (read from ``path``) and its ``Header``, checked: present,
    numeric, finite, the time strictly increasing."""
    out = {}
    for name in ("Header", *columns):
        if name not in table.columns:
            raise GaitError(f"{path}: missing column {name!r} (the table has {list(table.columns)[:12]})")
        try:
            out[name] = np.asarray(table[name], dtype=float)
        except (TypeError, ValueError):
            raise GaitError(f"{path}: column {name!r} is not numeric") from None
    if out["Header"].size < 2 or np.any(~(np.diff(out["Header"]) > 0)):
        raise GaitError(f"{path}: column 'Header' (time [s]) is not strictly increasing")
    return out


def _subject_mass(folder: Path) -> float:
    """The subject's ``Weight`` [kg] from ``SubjectInfo.mat`` next to (or in) the subject folder."""
    candidates = [folder.parent / "SubjectInfo.mat", folder / "SubjectInfo.mat"]
    info = next((p for p in candidates if p.is_file()), None)
    if info is None:
        raise GaitError(f"{folder}: no SubjectInfo.mat in {folder.parent} or {folder} (the subjects' masses; "
                        "the moments are in N·m)")
    table = _load(info)
    if "Subject" not in table.columns or "Weight" not in table.columns:
        raise GaitError(f"{info}: expected a table with columns 'Subject' and 'Weight'")
    rows = [i for i, s in enumerate(table["Subject"]) if str(s) == folder.name]
    if len(rows) != 1:
        raise GaitError(f"{info}: {len(rows)} rows for subject {folder.name!r} in column 'Subject'")
    try:
        mass = float(table["Weight"].iloc[rows[0]])
    except (TypeError, ValueError):
        raise GaitError(f"{info}: subject {folder.name}: column 'Weight' is not a number") from None
    if not 20.0 <= mass <= 250.0:
        raise GaitError(f"{info}: subject {folder.name}: Weight = {mass:g} is out of [20, 250] kg")
    return mass


def _trials(source: DatasetSource) -> list[tuple[Path, str]]:
    """The selected ``(mode folder, trial stem)`` pairs, sorted; refusals list what the folder holds."""
    folder = source.path
    mode = source.value("mode")
    sessions = sorted(p for p in folder.iterdir() if p.is_dir() and not p.name.startswith("."))
    modes = sorted({m.name for s in sessions for m in s.iterdir() if (m / "ik").is_dir()})
    if mode is None or mode not in modes:
        what = "name a mode with #mode=..." if mode is None else f"no mode {mode!r}"
        raise GaitError(f"{folder}: {what} (the subject folder holds {modes})")
    session = source.value("session")
    if session is not None:
        if session not in [s.name for s in sessions]:
            raise GaitError(f"{folder}: no session {session!r} (sessions {[s.name for s in sessions]})")
        sessions = [s for s in sessions if s.name == session]
    found = [(s / mode, f.stem) for s in sessions if (s / mode / "ik").is_dir()
             for f in sorted((s / mode / "ik").glob("*.mat"))]
    trial = source.value("trial")
    if trial is not None:
        chosen = [x for x in found if x[1] == trial]
        if not chosen:
            raise GaitError(f"{folder}: no trial {trial!r} in mode {mode} (trials {[x[1] for x in found]})")
        found = chosen
    if not found:
        raise GaitError(f"{folder}: mode {mode} has no ik/*.mat trial file")
    return found


def _restarts(ramp: np.ndarray) -> np.ndarray:
    """Indices where a 0–100 % event ramp restarts (drops by over half its range)."""
    return np.flatnonzero(np.diff(ramp) < -50.0) + 1


def _trial_cycles(mode_dir: Path, trial: str, mass: float) -> tuple[dict[str, list[np.ndarray]], list[float],
                                                                     list[float]]:
    """One trial's cycles: channels on the phase grid, durations [s] and toe-offs [fraction]."""
    name = f"{trial}.mat"
    ik_path, id_path, gc_path = (mode_dir / f / name for f in ("ik", "id", "gcRight"))
    ik_table = _load(ik_path)
    has_thigh = all(c in ik_table.columns for c in ("hip_flexion_r", "pelvis_tilt"))
    ik = _columns(ik_path, ik_table, ("knee_angle_r", "ankle_angle_r")
                  + (("hip_flexion_r", "pelvis_tilt") if has_thigh else ()))
    idt = _columns(id_path, _load(id_path), ("knee_angle_r_moment", "ankle_angle_r_moment"))
    gc = _columns(gc_path, _load(gc_path), ("HeelStrike", "ToeOff"))
    for table, path in ((ik, ik_path), (idt, id_path)):
        for column, values in table.items():
            check_values(str(path), column, values)
    t = gc["Header"]
    strikes = t[_restarts(np.nan_to_num(gc["HeelStrike"], nan=-1e9))]
    toe_offs = t[_restarts(np.nan_to_num(gc["ToeOff"], nan=-1e9))]
    toe_ramp = np.nan_to_num(gc["ToeOff"])
    phase = np.linspace(0.0, 1.0, POINTS)
    channels: dict[str, list[np.ndarray]] = {k: [] for k in ("knee_angle", "ankle_angle", "knee_moment",
                                                             "ankle_moment", "thigh_angle")}
    durations, toes = [], []
    for a, b in zip(strikes[:-1], strikes[1:], strict=True):
        inside = [x for x in toe_offs if a < x < b]
        if len(inside) != 1 or a < ik["Header"][0] or b > ik["Header"][-1] or a < idt["Header"][0] \
                or b > idt["Header"][-1]:
            continue  # not one whole cycle with one toe-off, inside the kinematics and the moments
        k = int(np.searchsorted(t, inside[0]))
        toe_time = inside[0] - toe_ramp[k] / 100.0 * (b - a)
        q = a + phase * (b - a)
        channels["knee_angle"].append(-np.interp(q, ik["Header"], ik["knee_angle_r"]) * _DEG)
        channels["ankle_angle"].append(np.interp(q, ik["Header"], ik["ankle_angle_r"]) * _DEG)
        channels["knee_moment"].append(-np.interp(q, idt["Header"], idt["knee_angle_r_moment"]) / mass)
        channels["ankle_moment"].append(np.interp(q, idt["Header"], idt["ankle_angle_r_moment"]) / mass)
        if has_thigh:
            thigh = np.interp(q, ik["Header"], ik["hip_flexion_r"] + ik["pelvis_tilt"]) * _DEG
            channels["thigh_angle"].append(thigh + math.pi / 2)
        durations.append(float(b - a))
        toes.append(float((toe_time - a) / (b - a)))
    if not has_thigh:
        del channels["thigh_angle"]
    return channels, durations, toes


def read_camargo(source: DatasetSource) -> StrideTable:
    """The mean stride of the Camargo cycles ``source`` selects (see the module docstring).

    Raises:
        GaitError: a missing folder, file or column (named), no mode or an unknown one (the message lists the
            modes), a missing subject mass, a non-finite value, or no complete cycle.
    """
    source.check_keys(KEYS)
    folder = source.path
    if not folder.is_dir():
        raise GaitError(f"{folder}: no such Camargo subject folder")
    trials = _trials(source)
    mass = _subject_mass(folder)
    channels: dict[str, list[np.ndarray]] = {}
    durations: list[float] = []
    toes: list[float] = []
    for mode_dir, trial in trials:
        ch, d, t = _trial_cycles(mode_dir, trial, mass)
        for k, v in ch.items():
            channels.setdefault(k, []).extend(v)
        durations += d
        toes += t
    if "thigh_angle" in channels and len(channels["thigh_angle"]) != len(durations):
        del channels["thigh_angle"]  # not every trial has the thigh
    picked = np.arange(len(durations))
    cycle = source.value("cycle")
    if cycle is not None:
        try:
            number = int(cycle)
        except ValueError:
            number = 0
        if not 1 <= number <= len(durations):
            raise GaitError(f"{source.text()}: cycle={cycle}: the selection has {len(durations)} complete "
                            f"cycle(s), numbered from 1")
        picked = np.array([number - 1])
    arrays: dict[str, Any] = {k: np.asarray(v)[picked] for k, v in channels.items() if v}
    n = picked.size
    cycles = Cycles(channels=arrays, durations_s=np.asarray(durations)[picked] if n else np.empty(0),
                    toe_off=np.asarray(toes)[picked] if n else np.empty(0), subjects=(folder.name,) * n,
                    masses_kg=(mass,) * n, toe_off_source="gcRight ToeOff restarts",
                    notes=(f"moments divided by SubjectInfo.mat Weight {mass:g} kg",
                           f"trials: {', '.join(t for _, t in trials)}"))
    used = {"knee_angle": "ik knee_angle_r", "ankle_angle": "ik ankle_angle_r",
            "knee_moment": "id knee_angle_r_moment", "ankle_moment": "id ankle_angle_r_moment",
            "thigh_angle": "ik hip_flexion_r + pelvis_tilt", "duration": "gcRight HeelStrike"}
    return mean_stride(cycles, source=source.text(), layout="camargo", file=str(folder),
                       selection=source.selector(), columns=used)
