"""Entity paths, timelines and plot groups of an mjleg recording (no Rerun import).

Every entity the recorder writes is named here, so the recorder, the blueprint, the tests and the docs agree.
"""

from __future__ import annotations

import dataclasses

__all__ = [
    "TIMELINE_TIME",
    "TIMELINE_FRAME",
    "TIMELINE_PERCENT",
    "EntityPaths",
    "PlotGroup",
    "PLOT_GROUPS",
    "PIPELINE_QUANTITIES",
    "plot_group",
]

#: Simulation time since the start of the first recorded stride (Rerun duration timeline) [s].
TIMELINE_TIME = "sim_time"
#: Sample index over the whole recording, 0 … samples × strides − 1 (sequence timeline).
TIMELINE_FRAME = "frame"
#: Percent of stride × 100, cumulative over the strides (10 000 = one stride; Rerun sequence timelines
#: are integers).
TIMELINE_PERCENT = "stride_percent_x100"


@dataclasses.dataclass(frozen=True, kw_only=True)
class EntityPaths:
    """Entity paths of a recording. Defaults give the layout documented in ``docs/viz.md``.

    Attributes:
        world: root of the 3D scene (z up, x forward).
        leg: parent of one entity per MuJoCo body; each body entity carries its world pose per frame and its
            geoms as static children.
        floor: the floor mesh and grid.
        contacts: heel and toe contact points (colour = contact on/off).
        ground_reaction: the measured ground reaction force, an arrow from the centre of pressure on the foot.
        floor_gap: a line from the foot's lowest point down to the floor while the force plate measures
            stance and the drawn foot is above the floor.
        springs: parent of the schematic parallel springs (colour = lock state).
        plots: parent of the time series: one entity per panel, ``<plots>/<group>``, whose instances are
            its series (keys ``<joint or mode>/<series>`` in the entity's static ``series_keys``).
        pipeline: parent of plugin-pipeline arrays not in a plot group, ``<pipeline>/<stage>/<...>``.
        state: parent of the state timelines (lock state per joint, heel/toe contact).
        events: text log of contact and lock events.
        meta: static markdown document with the design, motors, gait source and versions.
        follow: a point that moves with the hip's forward progression only (the 3D camera tracks it).
        legend: static markdown colour key of the 3D scene and the state codes.
        check: static markdown of a check's verdict and criteria (``mjleg check-lock --rrd``).
        markers: state timeline of external time markers, e.g. the gait data's own heel contact and toe-off.
    """

    world: str = "world"
    leg: str = "world/leg"
    floor: str = "world/floor"
    contacts: str = "world/contacts"
    ground_reaction: str = "world/ground_reaction"
    floor_gap: str = "world/floor_gap"
    springs: str = "world/springs"
    plots: str = "plots"
    pipeline: str = "pipeline"
    state: str = "state"
    events: str = "events"
    meta: str = "meta"
    follow: str = "world/follow"
    legend: str = "legend"
    check: str = "check"
    markers: str = "state/gait_data_events"

    def body(self, name: str) -> str:
        """Entity of MuJoCo body ``name`` (its world pose)."""
        return f"{self.leg}/{name}"

    def geom(self, body: str, geom: str) -> str:
        """Entity of geom ``geom`` in body ``body`` (static geometry in the body frame)."""
        return f"{self.leg}/{body}/{geom}"

    def spring(self, joint: str) -> str:
        return f"{self.springs}/{joint}"

    def group(self, group: str) -> str:
        return f"{self.plots}/{group}"

    @property
    def angle_markers(self) -> str:
        """Points on the joint-angle panel at external time markers (one instance per joint)."""
        return f"{self.group('angle')}/gait_data_events"

    def lock_state(self, joint: str) -> str:
        return f"{self.state}/{joint}_lock"

    def contact_state(self, point: str) -> str:
        return f"{self.state}/{point}_contact"


@dataclasses.dataclass(frozen=True, kw_only=True)
class PlotGroup:
    """One time-series panel: a physical quantity in one unit.

    Attributes:
        key: path segment under ``plots/``.
        title: panel title, with the unit (per-joint panels are titled ``"<Joint> <title>"``).
        tab: blueprint tab the panel goes into (``"none"``: recorded, but no panel in the default layout).
        per_joint: one panel per joint (``plots/<key>/<joint>``) rather than one for the group (off for
            every built-in group: one panel per quantity keeps each tab to one screen).
    """

    key: str
    title: str
    tab: str
    per_joint: bool = False


PLOT_GROUPS: tuple[PlotGroup, ...] = (
    PlotGroup(key="angle", title="Joint angle [deg]", tab="Mechanics"),
    PlotGroup(key="torque", title="Joint torque: gait vs delivered [N·m]", tab="Mechanics"),
    PlotGroup(key="spring", title="Spring torques τ_ss / τ_ps / knee stop [N·m]", tab="Mechanics"),
    PlotGroup(key="foot", title="Foot above the floor in the force plate's stance [mm]", tab="Mechanics"),
    PlotGroup(key="motor_torque", title="Motor torque [N·m]", tab="Motor"),
    PlotGroup(key="motor_speed", title="Motor speed [rad/s]", tab="Motor"),
    PlotGroup(key="current", title="Motor current [A]", tab="Motor"),
    PlotGroup(key="voltage", title="Motor voltage and back-EMF [V]", tab="Motor"),
    PlotGroup(key="power", title="Power: electrical / mechanical [W]", tab="Energy"),
    PlotGroup(key="losses", title="Power losses [W]", tab="Energy"),
    PlotGroup(key="temperature", title="Winding and housing temperature [°C]", tab="Energy"),
    PlotGroup(key="efficiency", title="Drivetrain efficiency factor [-]", tab="none"),
    PlotGroup(key="capacitor_voltage", title="Supply voltages: capacitor and bus [V]", tab="Supply"),
    PlotGroup(key="battery_current", title="Battery current [A]", tab="Supply"),
    PlotGroup(key="bus_current", title="Bus and capacitor currents [A]", tab="Supply"),
    PlotGroup(
        key="state_code",
        title="State codes (lock: 0 free, 1 armed, 2 locked, 3 fixed; contact: 0 off, 1 on)",
        tab="none",
    ),
)

#: Plugin-pipeline quantity (last segment of an ``arrays()`` key) → (plot group, series name). Matching is by
#: quantity name only, so a user stage that replaces a built-in one with the same array names is
#: plotted alike.
PIPELINE_QUANTITIES: dict[str, tuple[str, str]] = {
    "current": ("current", "current"),
    "voltage": ("voltage", "voltage"),
    "back_emf": ("voltage", "back_emf"),
    "electrical_power": ("power", "electrical"),
    "mechanical_power": ("power", "mechanical"),
    "terminal_power": ("power", "terminal"),
    "series_power": ("power", "series_spring"),
    "copper_loss": ("losses", "copper"),
    "transmission_loss_power": ("losses", "transmission"),
    "efficiency_factor_loss": ("losses", "efficiency_factor"),
    "efficiency_factor": ("efficiency", "efficiency"),
    "motor_torque": ("motor_torque", "lossy"),
    "friction_torque": ("motor_torque", "friction"),
    "winding_temperature": ("temperature", "winding"),
    "housing_temperature": ("temperature", "housing"),
    "capacitor_voltage": ("capacitor_voltage", "capacitor"),
    "bus_voltage": ("capacitor_voltage", "bus"),
    "battery_current": ("battery_current", "battery"),
    "bus_current": ("bus_current", "bus"),
    "capacitor_current": ("bus_current", "capacitor"),
}


def plot_group(key: str) -> PlotGroup:
    """The :class:`PlotGroup` named ``key``; ``KeyError`` listing the groups otherwise."""
    for g in PLOT_GROUPS:
        if g.key == key:
            return g
    raise KeyError(f"unknown plot group {key!r}; known: {[g.key for g in PLOT_GROUPS]}")
