"""Rerun recordings of a replayed stride (viz/): written headless, read back with Rerun's own reader."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

rr = pytest.importorskip("rerun")
from mjleg.viz import (  # noqa: E402
    TIMELINE_FRAME,
    TIMELINE_PERCENT,
    TIMELINE_TIME,
    EntityPaths,
    RecordingError,
    record_stride,
)
from mjleg.viz.poses import quat_wxyz_to_xyzw  # noqa: E402
from mjleg.viz.recorder import first_stance, recorded_samples  # noqa: E402
from rerun.chunk import RrdReader  # noqa: E402 - rerun-sdk 0.41-0.47: RrdReader(path).store() -> LazyStore

from mjleg.errors import MjlegError  # noqa: E402
from mjleg.params import default_design  # noqa: E402
from mjleg.sim.kinematics import load_stride  # noqa: E402
from mjleg.sim.rollout import simulate_design, thigh_pose  # noqa: E402

STRIDES = 2
BODIES = ("thigh", "shank", "knee_rotor", "knee_carriage", "ankle_rotor", "ankle_carriage", "foot")


@pytest.fixture(scope="module")
def replay():
    design, gait = default_design(), load_stride()  # tabulated, with the force plate
    trace = simulate_design(design, gait)
    try:
        from mjleg.electrical.energy import run_electrical
    except ImportError:  # electrical pipeline not in this build
        electrical = None
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # e.g. MotorOverheatWarning on the default design
            electrical = run_electrical(trace, design)
    return design, gait, trace, electrical


@pytest.fixture(scope="module")
def recording(replay, tmp_path_factory):
    design, gait, trace, electrical = replay
    path = tmp_path_factory.mktemp("rrd") / "replay.rrd"
    out = record_stride(path, trace, design=design, gait=gait, electrical=electrical, strides=STRIDES)
    return out, RrdReader(out).store()


def _column(store, entity: str, component: str, timeline: str = TIMELINE_TIME):
    """All rows of one component of ``entity`` over the chunks, sorted by ``timeline``: (times, values)."""
    entity = "/" + entity.lstrip("/")
    times, values = [], []
    for chunk in store.stream():
        if chunk.entity_path != entity or chunk.is_static:
            continue
        rb = chunk.to_record_batch()
        if component not in rb.schema.names:
            continue
        times.append(rb.column(timeline).to_numpy())
        values.extend(rb.column(component).to_pylist())
    t = np.concatenate(times)
    order = np.argsort(t, kind="stable")
    return t[order], [values[i] for i in order]


def _series_keys(store, panel: str) -> list[str]:
    """The series keys (``<joint or mode>/<name>``) of a panel entity, in instance order."""
    _, keys = _column_static(store, panel, "series_keys", first=False)
    return list(keys)


def _series(store, group: str, owner: str, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(sim_time, values) of series ``owner/name``: an instance of the panel entity ``plots/<group>``."""
    panel = EntityPaths().group(group)
    i = _series_keys(store, panel).index(f"{owner}/{name}")
    t, v = _column(store, panel, "Scalars:scalars")
    return t, np.array([row[i] for row in v])


def _kept(trace) -> np.ndarray:
    """The frame indices the per-frame data is recorded at (every stride)."""
    n = trace.time.size
    return (np.arange(STRIDES)[:, None] * n + recorded_samples(trace)[None, :]).ravel()


def test_file_written_atomically_and_nothing_left_behind(recording):
    path, _ = recording
    assert path.is_file() and path.stat().st_size > 0
    assert [p.name for p in path.parent.iterdir()] == [path.name]


def test_entities_present(recording):
    _, store = recording
    p = EntityPaths()
    entities = set(store.schema().entity_paths())
    expected = {f"/{p.body(b)}" for b in BODIES}
    expected |= {
        f"/{p.geom(b, g)}"
        for b, g in [
            ("thigh", "socket"),
            ("shank", "pylon"),
            ("shank", "knee_housing"),
            ("shank", "ankle_housing"),
            ("foot", "foot_shell"),
        ]
    }
    expected |= {
        f"/{p.floor}",
        f"/{p.contacts}",
        f"/{p.spring('knee')}",
        f"/{p.spring('ankle')}",
        f"/{p.events}",
        f"/{p.meta}",
        f"/{p.lock_state('knee')}",
        f"/{p.lock_state('ankle')}",
        f"/{p.contact_state('heel')}",
        f"/{p.contact_state('toe')}",
    }
    expected |= {f"/{p.group(g)}" for g in ("angle", "torque", "spring", "motor_torque", "motor_speed")}
    expected |= {f"/{p.geom(b, g)}" for b, g in [("thigh", "knee_adapter"), ("shank", "knee_hub"),
                                                   ("shank", "ankle_adapter"), ("shank", "ankle_hub")]}
    assert expected <= entities, sorted(expected - entities)
    for j in ("knee", "ankle"):
        assert {f"{j}/angle", f"{j}/reference"} <= set(_series_keys(store, p.group("angle")))
        assert {f"{j}/gait", f"{j}/delivered"} <= set(_series_keys(store, p.group("torque")))
        assert {f"{j}/series", f"{j}/parallel"} <= set(_series_keys(store, p.group("spring")))
        assert f"{j}/torque" in _series_keys(store, p.group("motor_torque"))
        assert f"{j}/speed" in _series_keys(store, p.group("motor_speed"))
    timelines = {c.name for c in store.schema().index_columns()}
    assert {TIMELINE_TIME, TIMELINE_FRAME, TIMELINE_PERCENT} <= timelines


def test_electrical_series_present_when_pipeline_ran(recording, replay):
    *_, electrical = replay
    if electrical is None:
        pytest.skip("no electrical pipeline in this build")
    _, store = recording
    p = EntityPaths()
    entities = set(store.schema().entity_paths())
    for j in ("knee", "ankle"):
        for group, name in [
            ("current", "current"),
            ("voltage", "voltage"),
            ("power", "electrical"),
            ("power", "mechanical"),
            ("temperature", "winding"),
        ]:
            assert f"/{p.group(group)}" in entities
            assert f"{j}/{name}" in _series_keys(store, p.group(group))
    assert "with_transfer/capacitor" in _series_keys(store, p.group("capacitor_voltage"))
    assert "with_transfer/battery" in _series_keys(store, p.group("battery_current"))
    arrays = electrical.arrays()
    _, current = _series(store, "current", "ankle", "current")
    n = arrays["motor/ankle/current"].size
    kept = recorded_samples(replay[2])
    np.testing.assert_allclose(current[: kept.size], arrays["motor/ankle/current"][kept], rtol=0, atol=1e-12)
    assert n == replay[2].time.size


def test_frames_and_time_range(recording, replay):
    _, _, trace, _ = replay
    _, store = recording
    n = trace.time.size
    kept = _kept(trace)
    for body in BODIES:
        t, translation = _column(store, f"/{EntityPaths().body(body)}", "Transform3D:translation")
        assert len(translation) == kept.size
    t_ns = t.astype("timedelta64[ns]").astype(np.int64)
    assert t_ns[0] == 0
    expected_last = (STRIDES - 1) * trace.period + trace.time[recorded_samples(trace)[-1]]
    assert abs(t_ns[-1] * 1e-9 - expected_last) < 1e-9
    frames, _ = _column(store, f"/{EntityPaths().body('foot')}", "Transform3D:translation", TIMELINE_FRAME)
    np.testing.assert_array_equal(frames, kept)
    assert kept[-1] < n * STRIDES
    pct, _ = _column(store, f"/{EntityPaths().body('foot')}", "Transform3D:translation", TIMELINE_PERCENT)
    assert pct[0] == 0 and abs(pct[-1] - 1e4 * expected_last / trace.period) <= 1


def test_recorded_samples_are_every_4_ms_plus_every_state_change(replay):
    """Per-frame data is recorded every 4 ms (every 4th 1 ms sample) and at every sample where a lock or
    contact state changes (so the 3D colours change at the exact sample); 0 s records every sample."""
    _, _, trace, _ = replay
    samples = recorded_samples(trace)
    step = int(round(4e-3 / trace.timestep))
    assert step >= 2 and set(range(0, trace.time.size, step)) <= set(samples.tolist())
    for flag in (trace.knee.lock_state, trace.ankle.lock_state, trace.heel_contact, trace.toe_contact):
        changes = np.flatnonzero(np.asarray(flag) != np.roll(np.asarray(flag), 1))
        assert set(changes.tolist()) <= set(samples.tolist())
    assert samples.size < 0.4 * trace.time.size
    np.testing.assert_array_equal(recorded_samples(trace, 0.0), np.arange(trace.time.size))


def test_logged_torques_equal_the_trace(recording, replay):
    _, _, trace, _ = replay
    _, store = recording
    p = EntityPaths()
    kept = _kept(trace)
    _, delivered = _series(store, "torque", "ankle", "delivered")
    _, gait = _series(store, "torque", "ankle", "gait")
    assert delivered.size == kept.size
    np.testing.assert_array_equal(delivered, np.tile(trace.ankle.delivered_torque, STRIDES)[kept])
    np.testing.assert_array_equal(gait, np.tile(trace.ankle.gait_torque, STRIDES)[kept])
    # 4 ms sampling keeps the peaks to within the torque's change over 3 ms
    slope = np.max(np.abs(np.diff(trace.ankle.delivered_torque)))
    assert delivered.min() - trace.ankle.delivered_torque.min() <= 3 * slope
    _, angle = _series(store, "angle", "knee", "angle")
    np.testing.assert_allclose(angle, np.degrees(np.tile(trace.knee.angle, STRIDES))[kept])
    assert p.plots == "plots"


def test_body_poses_follow_the_gait(recording, replay):
    _, gait, trace, _ = replay
    _, store = recording
    _, translation = _column(store, f"/{EntityPaths().body('thigh')}", "Transform3D:translation")
    _, quat = _column(store, f"/{EntityPaths().body('thigh')}", "Transform3D:quaternion")
    pos = np.array(translation).reshape(-1, 3)  # one Translation3D per row
    k = recorded_samples(trace)
    s = gait.sample(trace.time[k])
    n = k.size
    np.testing.assert_allclose(pos[:n, 0], s.hip_x, atol=1e-6)
    np.testing.assert_allclose(pos[:n, 2], s.hip_y, atol=1e-6)
    np.testing.assert_allclose(pos[n:, 0] - pos[:n, 0], gait.stride_length, atol=1e-6)  # progression
    q = np.array(quat).reshape(-1, 4)[:n]
    expected = quat_wxyz_to_xyzw(thigh_pose(s)[1])
    np.testing.assert_allclose(np.abs(np.sum(q * expected, axis=1)), 1.0, atol=1e-6)


def test_events_and_state_timeline(recording, replay):
    _, _, trace, _ = replay
    _, store = recording
    p = EntityPaths()
    _, text = _column(store, f"/{p.events}", "TextLog:text")
    lines = [row[0] if isinstance(row, list) else row for row in text]
    assert sum(line.startswith("heel contact") for line in lines) == STRIDES
    assert sum(line.startswith("toe-off") for line in lines) == STRIDES
    # The force plate's events next to MuJoCo's, and its ground reaction as an arrow at the CoP.
    assert sum(line.startswith("force plate heel contact") for line in lines) == STRIDES
    assert sum(line.startswith("force plate toe-off") for line in lines) == STRIDES
    _, origins = _column(store, f"/{p.ground_reaction}", "Arrows3D:origins")
    assert len(origins) == _kept(trace).size
    assert sum(" lock " in line for line in lines) == STRIDES * len(trace.events)
    _, states = _column(store, f"/{p.lock_state('ankle')}", "StateChange:state")
    names = [row[0] for row in states]
    assert {"armed", "locked", "free"} <= set(names)


def test_blueprint_and_metadata(recording):
    path, store = recording
    reader = RrdReader(path)
    assert len(reader.blueprints()) == 1
    _, doc = _column_static(store, f"/{EntityPaths().meta}", "TextDocument:text")
    assert "EC30_4p" in doc and "winter2009" in doc and rr.__version__ in doc


def _column_static(store, entity: str, component: str, *, first: bool = True):
    """The static value of ``component`` on ``entity`` (its first instance, or all of them)."""
    entity = "/" + entity.lstrip("/")
    for chunk in store.stream():
        if chunk.entity_path == entity and chunk.is_static:
            rb = chunk.to_record_batch()
            names = [n for n in rb.schema.names if n == component or n.endswith(f":{component}")]
            if names:
                v = rb.column(names[0]).to_pylist()[0]
                if not first:
                    return None, v
                return None, v[0] if isinstance(v, list) else v
    raise AssertionError(f"no static {component} on {entity}")


def test_unwritable_path_raises_mjleg_error(replay, tmp_path):
    design, gait, trace, _ = replay
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("x")
    with pytest.raises(MjlegError, match="not-a-folder"):
        record_stride(blocker / "out.rrd", trace, design=design, gait=gait)
    with pytest.raises(RecordingError, match="folder"):
        record_stride(tmp_path, trace, design=design, gait=gait)
    if os.geteuid() != 0:  # root ignores folder permissions
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        with pytest.raises(RecordingError, match="ro"):
            record_stride(ro / "out.rrd", trace, design=design, gait=gait)


def test_bad_options(replay, tmp_path):
    design, gait, trace, _ = replay
    with pytest.raises(ValueError, match="strides"):
        record_stride(tmp_path / "a.rrd", trace, design=design, gait=gait, strides=0)
    with pytest.raises(RecordingError, match="spawn or connect"):
        record_stride(
            tmp_path / "a.rrd", trace, design=design, gait=gait, spawn=True, connect="rerun+http://x/proxy"
        )
    assert not (tmp_path / "a.rrd").exists()


def test_core_never_imports_rerun():
    code = (
        "import sys, mjleg, mjleg.sim.rollout, mjleg.sim.model, mjleg.sim.gait, mjleg.sim.lock, "
        "mjleg.sim.trace, mjleg.cli; "
        "assert 'rerun' not in sys.modules, sorted(m for m in sys.modules if 'rerun' in m)"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_notes_are_logged_per_path_in_every_stride(replay, tmp_path):
    import dataclasses

    @dataclasses.dataclass(frozen=True)
    class Note:
        time: float
        path: str
        text: str
        level: str

    design, gait, trace, _ = replay
    notes = [Note(0.5 * trace.period, "events/check/ankle", "FAIL something", "WARN"),
             Note(0.1, "events/foot", "heel contact (MuJoCo contact)", "INFO")]
    out = record_stride(tmp_path / "notes.rrd", trace, design=design, gait=gait, strides=STRIDES, notes=notes)
    store = RrdReader(out).store()
    t, text = _column(store, "/events/check/ankle", "TextLog:text")
    assert [row[0] if isinstance(row, list) else row for row in text] == ["FAIL something"] * STRIDES
    seconds = lambda times: times.astype("timedelta64[ns]").astype(np.int64) * 1e-9  # noqa: E731
    np.testing.assert_allclose(seconds(t), 0.5 * trace.period + np.arange(STRIDES) * trace.period,
                               atol=trace.timestep)
    _, level = _column(store, "/events/check/ankle", "TextLog:level")
    assert {row[0] if isinstance(row, list) else row for row in level} == {"WARN"}
    t, _ = _column(store, "/events/foot", "TextLog:text")
    np.testing.assert_allclose(seconds(t), 0.1 + np.arange(STRIDES) * trace.period, atol=trace.timestep)


def _blueprint_components(path) -> dict[str, dict[str, object]]:
    """``{entity: {component: first value}}`` of the recording's blueprint store (static and temporal)."""
    reader = RrdReader(path)
    out: dict[str, dict[str, object]] = {}
    for chunk in reader.store(store=reader.blueprints()[0]).stream():
        rb = chunk.to_record_batch()
        for name in rb.schema.names:
            if ":" in name:
                value = rb.column(name).to_pylist()[0]
                out.setdefault(chunk.entity_path, {})[name] = value[0] if isinstance(value, list) else value
    return out


def test_recording_opens_paused_on_sim_time_with_every_plot_ranged_to_its_data(recording, replay):
    """Read back from the .rrd: the time panel is paused on ``sim_time`` and each time-series panel's y-range
    holds all of its data (joint angles: the panel titled "Joint angle")."""
    _, _, trace, _ = replay
    path, _ = recording
    bp = _blueprint_components(path)
    from mjleg.viz.compat import has_play_state

    if has_play_state():  # rerun-sdk 0.41; 0.47's blueprint has no play state
        assert bp["/time_panel"]["TimePanelBlueprint:play_state"] == 1  # rerun.blueprint PlayState.Paused
    else:
        assert "TimePanelBlueprint:play_state" not in bp["/time_panel"]
    assert bp["/time_panel"]["TimePanelBlueprint:timeline"] == TIMELINE_TIME
    ranges = {e.removesuffix("/ScalarAxis"): v["ScalarAxis:range"] for e, v in bp.items()
              if e.endswith("/ScalarAxis")}
    names = {e: v["ViewBlueprint:display_name"] for e, v in bp.items() if "ViewBlueprint:display_name" in v}
    assert len(ranges) >= 10
    for lo, hi in ranges.values():
        assert np.isfinite(lo) and np.isfinite(hi) and lo < hi
    (angle_view,) = [e for e, n in names.items() if n == "Joint angle [deg]"]
    lo, hi = ranges[angle_view]
    angles = np.degrees(np.concatenate([trace.knee.angle, trace.ankle.angle, trace.knee.reference_angle,
                                        trace.ankle.reference_angle]))
    assert lo <= angles.min() and hi >= angles.max()
    assert hi - lo < 2.0 * (angles.max() - angles.min())  # data and legend fill the panel, not a default ±1


def test_panel_range_fits_the_data_and_puts_the_legend_where_the_curves_leave_room():
    """The y-range is the data's with a 5 % margin when a corner is free for the legend, which goes there;
    when every corner is crossed (a peak in each), one side grows until the legend covers no sample."""
    from mjleg.viz.layout import LEGEND_CORNERS, panel_range

    t = np.linspace(0.0, 1.0, 200)
    rising = 10.0 * t  # low on the left, high on the right: the top left and bottom right are free
    (lo, hi), corner = panel_range([rising])
    assert lo == pytest.approx(-0.5) and hi == pytest.approx(10.5)
    assert corner in ("LeftTop", "RightBottom") and corner in LEGEND_CORNERS
    (lo, hi), corner = panel_range([10.0 - rising])  # falling: the top right and bottom left are free
    assert (lo, hi) == (pytest.approx(-0.5), pytest.approx(10.5)) and corner in ("RightTop", "LeftBottom")
    (lo, hi), _ = panel_range([np.full(10, 3.0)])
    assert lo < 3.0 < hi
    from mjleg.viz.layout import _legend_box

    peaks = np.sin(2 * np.pi * 2 * t) ** 8 - np.sin(2 * np.pi * 2 * t + 0.8) ** 8  # highs and lows everywhere
    (lo, hi), corner = panel_range([peaks], legend_entries=8)
    assert hi - lo > 1.1 * np.ptp(peaks)  # grown
    cols, b0, b1 = _legend_box(corner, lo, hi, t.size, 8, 24)
    assert not np.any((peaks[cols] >= b0) & (peaks[cols] <= b1))  # nothing under the legend


def test_the_mechanics_panels_fill_the_tab_and_fit_their_data(recording, replay):
    """Four Mechanics panels (no empty quarter), each ranged to its data within a 5 % margin (one side grown
    for the legend when every corner would cover the curves); references
    drawn wide and the simulated series thin in the same panel; the foot panel holds the stance only."""
    _, _, trace, _ = replay
    path, store = recording
    p = EntityPaths()
    bp = _blueprint_components(path)
    names = {e: v["ViewBlueprint:display_name"] for e, v in bp.items() if "ViewBlueprint:display_name" in v}
    mechanics = [n for n in names.values() if n.startswith(("Joint angle", "Joint torque", "Spring", "Foot"))]
    assert len(mechanics) == 4, mechanics
    ranges = {names[e.removesuffix("/ScalarAxis")]: v["ScalarAxis:range"] for e, v in bp.items()
              if e.endswith("/ScalarAxis")}
    angles = np.degrees(np.concatenate([trace.knee.angle, trace.ankle.angle, trace.knee.reference_angle,
                                        trace.ankle.reference_angle]))
    lo, hi = ranges["Joint angle [deg]"]
    span = angles.max() - angles.min()
    # the data within a 5 % margin; one side may grow so that the legend sits clear of the curves
    assert lo <= angles.min() - 0.05 * span + 1e-9 and hi >= angles.max() + 0.05 * span - 1e-9
    assert hi - lo <= 2.5 * span
    _, widths = _column_static(store, p.group("angle"), "SeriesLines:widths", first=False)
    keys = _series_keys(store, p.group("angle"))
    width = dict(zip(keys, widths, strict=True))
    assert width["knee/reference"] > 3 * width["knee/angle"]
    _, foot = _column(store, p.group("foot"), "Scalars:scalars")
    heel = np.array([row[_series_keys(store, p.group("foot")).index("foot/heel")] for row in foot])
    assert np.isnan(heel).any() and np.nanmax(heel) < 300.0  # swing left out, stance heights in mm


def test_the_recording_names_its_kinematics_and_the_foot_gap(recording, replay):
    """The 3D view's title and the metadata say which kinematics pose the leg and how far the foot is above
    the floor in stance (the numbers replay prints); the floor-gap line is drawn in stance only."""
    from mjleg.checks.foot_events import contact_summary
    from mjleg.sim.rollout import ContactSchedule

    _, gait, trace, _ = replay
    path, store = recording
    contacts = ContactSchedule(time=trace.time, heel=trace.heel_contact, toe=trace.toe_contact)
    c = contact_summary(contacts, gait)
    caption = (f"tabulated kinematics: foot up to {c['stance_max_foot_height_mm']:.0f} mm above the floor, "
               f"contact {100 * c['stance_contact_fraction']:.0f} % of stance")
    names = [v["ViewBlueprint:display_name"] for v in _blueprint_components(path).values()
             if "ViewBlueprint:display_name" in v]
    assert any(caption in n for n in names if n.startswith("Leg 3D")), names
    _, doc = _column_static(store, f"/{EntityPaths().meta}", "TextDocument:text")
    assert caption in doc
    _, radii = _column(store, EntityPaths().floor_gap, "LineStrips3D:radii")
    shown = np.array([r[0] if isinstance(r, list) else r for r in radii]) > 0
    assert 0 < shown.mean() < 0.65  # the force plate's stance is 62 % of the stride


def test_series_of_a_panel_have_distinct_colours_and_the_colour_key_is_recorded(recording):
    path, store = recording
    p = EntityPaths()
    _, colours = _column_static(store, p.group("spring"), "SeriesLines:colors", first=False)
    _, names = _column_static(store, p.group("spring"), "SeriesLines:names", first=False)
    assert len(colours) == len(names) == len(_series_keys(store, p.group("spring"))) >= 4
    assert len(set(colours)) == len(colours)
    assert all(n.split()[0] in ("knee", "ankle") for n in names)  # joint first in every legend entry
    _, key = _column_static(store, f"/{p.legend}", "TextDocument:text")
    assert "locked" in key and "armed" in key and "joint axes" in key
    _, meta = _column_static(store, f"/{p.meta}", "TextDocument:text")
    assert "## Colour key" in meta


def test_check_lock_recording_has_verdict_criteria_markers_and_each_event_once(replay, tmp_path):
    from mjleg.checks.lock_timing import (
        check_lock,
        rerun_check_markdown,
        rerun_entries,
        rerun_markers,
    )

    design, gait, _, _ = replay
    report = check_lock(design, gait, shifts_ms=())
    out = record_stride(
        tmp_path / "check.rrd", report.trace, design=design, gait=gait, strides=STRIDES,
        notes=rerun_entries(report), markers=rerun_markers(report),
        check_markdown=rerun_check_markdown(report), title="mjleg check-lock (PASS)",
    )
    store = RrdReader(out).store()
    p = EntityPaths()
    _, doc = _column_static(store, f"/{p.check}", "TextDocument:text")
    assert ("PASS" in doc) == report.passed and "| criterion |" in doc
    for c in report.criteria:
        assert c.name in doc
    _, meta = _column_static(store, f"/{p.meta}", "TextDocument:text")
    assert meta.startswith("# mjleg check-lock")
    lock_rows = 0
    for entity in store.schema().entity_paths():
        if entity.startswith(f"/{p.events}"):
            _, text = _column(store, entity, "TextLog:text")
            own = entity.startswith(f"/{p.events}/lock")
            lines = [row[0] if isinstance(row, list) else row for row in text]
            lock_rows += sum(1 for line in lines if own or " lock " in line)
    assert lock_rows == STRIDES * len(report.transitions)
    t, states = _column(store, f"/{p.markers}", "StateChange:state")
    labels = [row[0] for row in states]
    data_events = [e for e in report.foot_events if e.data is not None]
    assert len(labels) == STRIDES * len(data_events) and all("(gait data)" in s for s in labels)
    seconds = t.astype("timedelta64[ns]").astype(np.int64) * 1e-9
    np.testing.assert_allclose(sorted(seconds)[: len(data_events)], sorted(e.data for e in data_events),
                               atol=report.trace.timestep)


def test_recording_opens_on_the_first_stance_with_a_tracking_camera_and_few_chunks(recording, replay):
    """Read back from the .rrd: the time panel's selection is the first stance phase (heel contact to
    MuJoCo toe-off), the 3D camera tracks the follow point (which advances one stride length per stride),
    and the recording is about a hundred small chunks (one entity per plot panel, 4 ms sampling)."""
    _, gait, trace, _ = replay
    path, store = recording
    bp = _blueprint_components(path)
    selection = bp["/time_panel"]["TimePanelBlueprint:time_selection"]
    start, end = first_stance(trace)
    assert selection == {"min": 0, "max": int(round(end * 1e9))} and start == 0.0
    toe = np.asarray(trace.toe_contact, bool)
    assert toe[int(round(end / trace.timestep)) - 1] and not toe[int(round(end / trace.timestep))]
    key = "EyeControls3D:tracking_entity"
    tracked = [v[key] for v in bp.values() if key in v]
    p = EntityPaths()
    assert [t.strip("/") for t in tracked] == [p.follow]
    t, follow = _column(store, p.follow, "Transform3D:translation")
    x = np.array(follow).reshape(-1, 3)[:, 0]
    seconds = t.astype("timedelta64[ns]").astype(np.int64) * 1e-9
    speed = gait.stride_length / trace.period  # translations are float32
    np.testing.assert_allclose(np.diff(x) / np.diff(seconds), speed, rtol=1e-3)
    chunks = list(store.stream())
    uncompressed = sum(c.to_record_batch().nbytes for c in chunks)
    assert len(chunks) <= 110 and uncompressed < 3e6, (len(chunks), uncompressed)
    # the blueprint is sent after the data, as the active blueprint
    assert len(RrdReader(path).blueprints()) == 1


def test_joint_connectors_close_the_gaps_between_the_segments():
    """The socket's adapter reaches from the socket down into the knee hub, the knee hub reaches the knee
    housing, and the ankle adapter reaches from the ankle housing into the ankle hub, which reaches the foot
    shell (straight leg, heights along the segments' z axes)."""
    from mjleg.viz.scene import joint_connectors

    from mjleg.sim.model import LegGeometry, segment_meshes

    g = LegGeometry()
    seg, con = segment_meshes(g), joint_connectors(g)
    zmin = lambda m: float(m.bounds[0, 2])  # noqa: E731
    zmax = lambda m: float(m.bounds[1, 2])  # noqa: E731
    knee = -g.thigh_length  # thigh frame; the shank frame starts at the knee
    assert zmax(con["thigh", "knee_adapter"]) >= zmin(seg["socket"])
    assert zmin(con["thigh", "knee_adapter"]) <= knee + zmax(con["shank", "knee_hub"])
    assert zmin(con["shank", "knee_hub"]) <= zmax(seg["knee_housing"])
    assert zmax(con["shank", "ankle_adapter"]) >= zmin(seg["ankle_housing"])
    ankle_hub = con["shank", "ankle_hub"]
    assert zmin(con["shank", "ankle_adapter"]) <= zmax(ankle_hub)
    assert zmin(ankle_hub) + g.shank_length <= zmax(seg["foot_shell"])  # foot frame at the ankle


def test_screenshot_errors_are_one_line_with_exit_2(tmp_path, capsys):
    """``python -m mjleg.viz.screenshot`` on a missing recording, or a bad ``--size``: one line, exit 2."""
    from mjleg.viz.screenshot import main

    assert main([str(tmp_path / "missing.rrd"), str(tmp_path / "shot.png")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("python -m mjleg.viz.screenshot: error: ") and err.count("\n") == 1
    assert "missing.rrd" in err and "Traceback" not in err
    with pytest.raises(SystemExit) as exc:
        main([str(tmp_path / "missing.rrd"), str(tmp_path / "shot.png"), "--size", "big"])
    assert exc.value.code == 2
    assert not (tmp_path / "shot.png").exists()


def test_screenshot_flag_needs_rrd():
    """``mjleg replay --screenshot`` without ``--rrd`` is refused before any work (exit 2, one line)."""
    out = subprocess.run([sys.executable, "-m", "mjleg", "replay", "--screenshot", "shot.png"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "--screenshot needs --rrd" in out.stderr and "Traceback" not in out.stderr
