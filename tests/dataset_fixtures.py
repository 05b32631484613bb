"""Fixtures in the published dataset layouts, built from the embedded Winter (2009) stride so that the
expected mjleg result is known: the stride resampled onto LocoHub's 150 phase points, written as

* a LocoHub phase-indexed Parquet file (current spelling: moments per kg, GRF in body weights; or the earlier
  one: absolute moments, GRF in newtons, the subject's weight in ``subject_metadata``);
* a Camargo et al. (2021) subject folder (``SubjectInfo.mat`` in the parent; ``ik/``, ``id/``, ``gcRight/``
  MATLAB tables in OpenSim's signs and units: degrees, knee flexion negative, N·m);
* the same stride as an mjleg gait CSV (the reference: what the readers must reproduce).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mjleg.sim.gait import WINTER_MASS_KG, default_gait, read_table

POINTS = 150
PERIOD_S = 1.06
G = 9.81
#: Toe-off rule of the readers (5 % of the cycle's peak vertical reaction), recomputed here independently.
TOE_OFF_FRACTION = 0.05


def winter_cycle() -> dict[str, np.ndarray]:
    """Winter's stride on the 150-point phase grid, in mjleg's signs: angles [rad], moments per kg of Winter's
    subject [N·m/kg], thigh angle from +x [rad], vertical GRF [body weights]."""
    gait = default_gait(subject_mass_kg=WINTER_MASS_KG, period_s=PERIOD_S)
    phase = np.linspace(0.0, 1.0, POINTS)
    t = phase * PERIOD_S
    _, header, data, _ = read_table(None)
    pct = data[:, header.index("percent_stride")] / 100.0
    grf = np.nan_to_num(data[:, header.index("grf_y_N")])
    return {
        "phase": phase,
        "knee_angle": gait.channel("knee_angle", t),
        "ankle_angle": gait.channel("ankle_angle", t),
        "knee_moment": gait.channel("knee_torque", t) / WINTER_MASS_KG,
        "ankle_moment": gait.channel("ankle_torque", t) / WINTER_MASS_KG,
        "thigh_angle": gait.channel("thigh_angle", t),
        "grf_bw": np.interp(phase, pct, grf) / (WINTER_MASS_KG * G),
    }


def toe_off_percent(grf: np.ndarray) -> float:
    """Where ``grf`` first falls below :data:`TOE_OFF_FRACTION` of its peak after it [% of the cycle]."""
    phase = np.linspace(0.0, 100.0, grf.size)
    k0 = int(np.argmax(grf))
    level = TOE_OFF_FRACTION * grf[k0]
    k = k0 + int(np.flatnonzero(grf[k0:] < level)[0])
    return float(np.interp(level, [grf[k], grf[k - 1]], [phase[k], phase[k - 1]]))


def write_reference_csv(path: Path, cycle: dict[str, np.ndarray] | None = None, *,
                        scale: float = 1.0) -> Path:
    """The cycle as an mjleg gait CSV (moments per kg, period and toe-off in header lines)."""
    c = cycle or winter_cycle()
    lines = [f"# period_s = {PERIOD_S!r}", f"# toe_off_percent = {toe_off_percent(c['grf_bw'])!r}",
             "percent_stride,knee_flexion_rad,knee_flexor_moment_Nm_per_kg,ankle_dorsiflexion_rad,"
             "ankle_dorsiflexor_moment_Nm_per_kg,thigh_angle_rad"]
    for i in range(POINTS):
        row = (100.0 * c["phase"][i], c["knee_angle"][i], scale * c["knee_moment"][i], c["ankle_angle"][i],
               scale * c["ankle_moment"][i], c["thigh_angle"][i])
        lines.append(",".join(repr(float(v)) for v in row))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


#: One condition of a fixture: task, subject, body mass [kg], cycles, moment scale (1: Winter's stride).
Condition = tuple[str, str, float, int, float]
#: The tasks of examples/day.toml, each Winter's stride with its moments scaled (a fixture, not the activity).
DAY_CONDITIONS: tuple[Condition, ...] = (
    ("level_walking", "GT21_AB06", 70.0, 3, 1.0), ("incline_walking", "GT21_AB06", 70.0, 2, 1.2),
    ("decline_walking", "GT21_AB06", 70.0, 2, 0.8), ("stair_ascent", "GT21_AB06", 70.0, 2, 1.4),
    ("stair_descent", "GT21_AB06", 70.0, 2, 0.7))


def write_day(folder: Path) -> None:
    """``examples/day.toml`` and the fixture data it names (``gtech_2021_phase_clean.parquet``), plus a
    Camargo folder ``camargo/AB06``, in ``folder``."""
    import shutil

    shutil.copy(Path(__file__).resolve().parents[1] / "examples" / "day.toml", folder / "day.toml")
    write_locohub(folder / "gtech_2021_phase_clean.parquet", DAY_CONDITIONS)
    write_camargo(folder / "camargo", "AB06", 70.0)


def locohub_table(conditions: Sequence[Condition], *, spelling: str = "current",
                  wobble: float = 0.0) -> dict[str, list]:
    """LocoHub columns (a dict of lists) for ``conditions``; ``wobble``: cycle i of 3 gets its angles and
    moments shifted by (i - 1)·wobble [rad, N·m/kg], so that three cycles average to Winter's stride."""
    c = winter_cycle()
    cols: dict[str, list] = {k: [] for k in ("subject", "subject_metadata", "task", "task_id", "task_info",
                                             "step", "phase_ipsi", "phase_ipsi_dot")}
    per_kg = spelling == "current"
    names = {"knee_angle": "knee_flexion_angle_ipsi_rad", "ankle_angle": "ankle_dorsiflexion_angle_ipsi_rad",
             "knee_moment": "knee_flexion_moment_ipsi_Nm" + ("_kg" if per_kg else ""),
             "ankle_moment": "ankle_dorsiflexion_moment_ipsi_Nm" + ("_kg" if per_kg else ""),
             "thigh": "thigh_sagittal_angle_ipsi_rad",
             "grf": "grf_vertical_ipsi_BW" if per_kg else "vertical_grf_ipsi_N"}
    for n in names.values():
        cols[n] = []
    for task, subject, mass, cycles, scale in conditions:
        for k in range(cycles):
            shift = (k - 1) * wobble if cycles == 3 else 0.0
            cols["subject"] += [subject] * POINTS
            cols["subject_metadata"] += [f"age:30,weight_kg:{mass!r},height_m:1.75"] * POINTS
            cols["task"] += [task] * POINTS
            cols["task_id"] += [task] * POINTS
            cols["task_info"] += ["speed_m_s:1.2,treadmill:false"] * POINTS
            cols["step"] += [k + 1] * POINTS
            cols["phase_ipsi"] += list(100.0 * c["phase"])
            cols["phase_ipsi_dot"] += [100.0 / PERIOD_S] * POINTS
            factor = 1.0 if per_kg else mass
            cols[names["knee_angle"]] += list(c["knee_angle"] + shift)
            cols[names["ankle_angle"]] += list(c["ankle_angle"] - shift)
            cols[names["knee_moment"]] += list((scale * c["knee_moment"] + shift) * factor)
            cols[names["ankle_moment"]] += list((scale * c["ankle_moment"] - shift) * factor)
            cols[names["thigh"]] += list(c["thigh_angle"] - math.pi / 2)
            cols[names["grf"]] += list(c["grf_bw"] * (1.0 if per_kg else mass * G))
    return cols


def write_parquet(path: Path, cols: dict[str, list]) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(pa.table(cols), path)
    return path


def write_locohub(path: Path,
                  conditions: Sequence[Condition] = (("level_walking", "GT21_AB06", 70.0, 3, 1.0),), *,
                  spelling: str = "current", wobble: float = 0.0) -> Path:
    return write_parquet(path, locohub_table(conditions, spelling=spelling, wobble=wobble))


def write_camargo(root: Path, subject: str = "AB06", mass: float = 70.0, *, mode: str = "levelground",
                  cycles: int = 3, trial: str = "levelground_ccw_normal_01_01", scale: float = 1.0) -> Path:
    """A Camargo-layout subject folder ``root/SUBJECT`` with one trial of ``cycles`` identical Winter strides
    (sampled at 149 samples per stride, so that the 150-point resampling hits the samples) and
    ``root/SubjectInfo.mat``. Returns the subject folder."""
    import matio
    import pandas as pd

    c = winter_cycle()
    whole, cut = cycles + 2, 40  # the trial starts and ends mid-stride: `cycles` whole strides in it
    n = whole * (POINTS - 1) + 1
    t = 0.5 + np.arange(n) * (PERIOD_S / (POINTS - 1))

    def tile(y: np.ndarray) -> np.ndarray:
        return np.concatenate([np.tile(y[:-1], whole), y[-1:]])[cut:n - cut]

    t = t[cut:n - cut]
    deg = 180.0 / math.pi
    ik = pd.DataFrame({"Header": t, "pelvis_tilt": np.zeros(t.size),
                       "hip_flexion_r": tile(c["thigh_angle"] - math.pi / 2) * deg,
                       "knee_angle_r": -tile(c["knee_angle"]) * deg,
                       "ankle_angle_r": tile(c["ankle_angle"]) * deg})
    idt = pd.DataFrame({"Header": t, "knee_angle_r_moment": -scale * tile(c["knee_moment"]) * mass,
                        "ankle_angle_r_moment": scale * tile(c["ankle_moment"]) * mass})
    toe = toe_off_percent(c["grf_bw"]) / 100.0
    gc = pd.DataFrame({"Header": t, "HeelStrike": 100.0 * tile(c["phase"]),
                       "ToeOff": np.mod(tile(c["phase"]) - toe, 1.0) * 100.0})
    session = root / subject / "10_09_18" / mode
    for folder, table in (("ik", ik), ("id", idt), ("gcRight", gc)):
        (session / folder).mkdir(parents=True, exist_ok=True)
        matio.save_to_mat(str(session / folder / f"{trial}.mat"), {"data": table}, version="v7")
    info = root / "SubjectInfo.mat"
    rows = pd.DataFrame({"Subject": [subject], "Weight": [mass]})
    if info.exists():
        old = matio.load_from_mat(str(info))["SubjectInfo"]
        rows = pd.concat([old[old["Subject"] != subject], rows], ignore_index=True)
    matio.save_to_mat(str(info), {"SubjectInfo": rows}, version="v7")
    return root / subject
