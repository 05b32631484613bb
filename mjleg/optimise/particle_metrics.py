"""The objective's per-particle metrics: what one stride of a design costs electrically, and whether it may.

The optimiser's rollouts come as banks of legs, so :func:`bank_metrics` computes every figure for a whole bank
in one pass over stacked arrays (``(legs, samples)``), with the electrical stages' own array functions
(:func:`~mjleg.electrical.drivetrain.lossy_motor_torque`, :func:`~mjleg.electrical.motor.motor_arrays`,
:func:`~mjleg.electrical.thermal.periodic_winding_peaks`); :func:`joint_metrics` is the bank of one trace.
A leg's figures do not depend on the legs beside it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from mjleg.electrical.options import ElectricalOptions
from mjleg.motors import Motor
from mjleg.params import LegDesign
from mjleg.sim.trace import StrideTrace

if TYPE_CHECKING:
    from mjleg.electrical.thermal import ThermalNetwork

__all__ = ["METRICS", "THERMAL_BLOCK_S", "THERMAL_SHORTCUT_FACTOR", "PEAK_POWER_WINDOW_S", "JointMetrics",
           "bank_metrics", "joint_metrics", "peak_filtered"]

#: Per-particle metrics produced by :func:`joint_metrics` (all floats, SI units).
METRICS: tuple[str, ...] = (
    "electrical_energy",
    "regenerated_energy",
    "mechanical_energy",
    "joint_work",
    "peak_electrical_power",
    "peak_electrical_power_raw",
    "peak_voltage",
    "rms_lossy_motor_torque",
    "peak_lossy_motor_torque",
    "peak_motor_speed",
    "peak_winding_temperature",
    "rms_gearhead_torque",
    "peak_gearhead_torque",
    "lock_not_periodic",
    "torque_delivery_error",
    "reduction",
)
#: Thermal model resolution inside the objective: i² is averaged over blocks of about this length [s].
THERMAL_BLOCK_S = 0.05
#: Skip the periodic thermal solution when the mean-current steady state already exceeds this multiple of the
#: motor's maximum winding temperature (the design is far infeasible; its value is then that estimate).
THERMAL_SHORTCUT_FACTOR = 1.5
#: Window of the periodic running mean applied to the electrical power before taking its peak [s].
PEAK_POWER_WINDOW_S = 0.01


def peak_filtered(values: np.ndarray, dt: float, window_s: float = PEAK_POWER_WINDOW_S) -> float:
    """Peak |value| after a centred periodic running mean over ``window_s`` (at least one sample ``dt``)."""
    from mjleg.sim.signals import peak_abs, periodic_running_mean

    return peak_abs(periodic_running_mean(values, max(1, int(round(window_s / dt)))))


@dataclasses.dataclass(frozen=True)
class JointMetrics:
    """A problem's metric function (picklable): ``metrics(trace, design, joint)`` gives one stride's
    :func:`joint_metrics`, :meth:`bank` a whole bank's, with these electrical options and user motors."""

    options: ElectricalOptions = dataclasses.field(default_factory=ElectricalOptions)
    motors: Mapping[str, Motor] | None = None

    def __call__(self, trace: StrideTrace, design: LegDesign, joint: str) -> dict[str, float]:
        return self.bank([trace], [design], joint)[0]

    def bank(self, traces: Sequence[StrideTrace], designs: Sequence[LegDesign], joint: str
             ) -> list[dict[str, float]]:
        return bank_metrics(traces, designs, joint, options=self.options, motors=self.motors)


def joint_metrics(
    trace: StrideTrace,
    design: LegDesign,
    joint: str,
    *,
    options: ElectricalOptions | None = None,
    motors: Mapping[str, Motor] | None = None,
) -> dict[str, float]:
    """Electrical figures of ``joint`` on one stride, from the electrical plugins' functions.

    ``options`` (default: the paper's) give the drivetrain, motor and thermal models; ``motors`` extends the
    built-in catalogue.

    Drivetrain losses (eq. 11), motor current, voltage and power (eqs. 12–17) and the periodic winding
    temperature (two-node thermal network). The thermal network is driven by i² averaged over blocks of
    about :data:`THERMAL_BLOCK_S` (the winding time constants are 2–22 s; the peak temperature moves by
    < 0.1 K against the full resolution, see docs/optimise.md), which makes it ~25× faster. A design whose
    mean-current steady state is already above :data:`THERMAL_SHORTCUT_FACTOR` × the maximum gets that
    estimate instead.

    The peak electrical power is taken on the power after a periodic running mean over
    :data:`PEAK_POWER_WINDOW_S` (10 ms): the raw peak is a spike at the lock transitions whose height grows as
    the timestep shrinks (18 % median change from 1 ms to 0.5 ms on random designs), the filtered one
    converges (see docs/optimise.md); the raw value is kept as ``peak_electrical_power_raw``.

    Returns:
        ``{metric: value}`` for every name in :data:`METRICS`; non-finite values mark a failed rollout.
    """
    return bank_metrics([trace], [design], joint, options=options, motors=motors)[0]


def bank_metrics(
    traces: Sequence[StrideTrace],
    designs: Sequence[LegDesign],
    joint: str,
    *,
    options: ElectricalOptions | None = None,
    motors: Mapping[str, Motor] | None = None,
) -> list[dict[str, float]]:
    """:func:`joint_metrics` of every trace of a bank (``designs[i]`` made ``traces[i]``), computed for the
    legs that share a motor and a stride grid at once.

    Raises:
        ValueError: ``traces`` and ``designs`` differ in length.
    """
    from mjleg.electrical.pipeline import resolve_motors

    if len(traces) != len(designs):
        raise ValueError(f"{len(traces)} traces but {len(designs)} designs")
    opts = options or ElectricalOptions()
    out: list[dict[str, float]] = [{} for _ in traces]
    groups: dict[tuple[str, int, float], list[int]] = {}
    chosen: dict[str, Motor] = {}
    for i, (trace, design) in enumerate(zip(traces, designs, strict=True)):
        jt = trace.joint(joint)
        if not (np.all(np.isfinite(jt.motor_torque)) and np.all(np.isfinite(jt.motor_speed))):
            out[i] = {k: math.inf for k in METRICS} | {"reduction": float(jt.reduction)}
            continue
        motor = resolve_motors(design, motors)[joint]
        chosen[motor.key] = motor
        groups.setdefault((motor.key, trace.time.size, trace.period), []).append(i)
    for (key, _, _), rows in groups.items():
        for i, row in zip(rows, _group_metrics([traces[i] for i in rows], joint, chosen[key], opts),
                          strict=True):
            out[i] = row
    return out


def _group_metrics(traces: list[StrideTrace], joint: str, motor: Motor, opts: ElectricalOptions
                   ) -> list[dict[str, float]]:
    """The metrics of traces on one stride grid driven by one motor (stacked ``(legs, n)``)."""
    from mjleg.electrical.drivetrain import chain, lossy_motor_torque, viscous_coefficient
    from mjleg.electrical.feasibility import bank_trace_metrics
    from mjleg.electrical.motor import motor_arrays
    from mjleg.sim.signals import periodic_running_mean

    jts = [t.joint(joint) for t in traces]
    n = traces[0].time.size
    dt = traces[0].period / n

    def stack(name: str) -> np.ndarray:
        return np.stack([getattr(j, name) for j in jts])

    def column(values: list[float]) -> np.ndarray:
        return np.array(values, dtype=float)[:, None]

    chains = [chain(float(j.reduction), opts.drivetrain) for j in jts]
    omega = stack("motor_speed")
    lossy = lossy_motor_torque(
        motor_torque=stack("motor_torque"), series_torque=stack("series_torque"), motor_speed=omega,
        motor_acceleration=stack("motor_acceleration"), reduction=column([float(j.reduction) for j in jts]),
        chain_efficiency=column([c.chain_efficiency for c in chains]),
        gearhead_inertia=column([c.gearhead_inertia for c in chains]),
        viscous_friction=viscous_coefficient(motor, opts.drivetrain), mode=opts.drivetrain.efficiency_mode)
    tau = lossy.motor_torque
    mot = motor_arrays(motor, tau, omega, dt, opts.motor_model)
    p_e = mot.electrical_power
    width = max(1, int(round(PEAK_POWER_WINDOW_S / dt)))
    figures = {
        "electrical_energy": np.sum(p_e, axis=-1) * dt,
        "regenerated_energy": -(np.sum(np.minimum(p_e, 0.0), axis=-1) * dt),
        "mechanical_energy": np.sum(tau * omega, axis=-1) * dt,
        "joint_work": np.sum(stack("gait_torque") * stack("velocity"), axis=-1) * dt,
        "peak_electrical_power": np.max(np.abs(periodic_running_mean(p_e.T, width)), axis=0),
        "peak_electrical_power_raw": np.max(np.abs(p_e), axis=-1),
        "peak_voltage": np.max(np.abs(mot.voltage), axis=-1),
        "rms_lossy_motor_torque": np.sqrt(np.mean(np.square(tau), axis=-1)),
        "peak_lossy_motor_torque": np.max(np.abs(tau), axis=-1),
        "peak_winding_temperature": _winding_peaks(motor, mot.current, dt, opts),
        **bank_trace_metrics(traces, joint),
    }
    return [{k: float(v[i]) for k, v in figures.items()} for i in range(len(traces))]


def _block_length(n: int, dt: float) -> int:
    target = max(1, int(round(THERMAL_BLOCK_S / dt)))
    for b in range(target, 0, -1):
        if n % b == 0:
            return b
    return 1


def _winding_peaks(motor: Motor, current: np.ndarray, dt: float, opts: ElectricalOptions) -> np.ndarray:
    """Peak winding temperature of each leg's periodic thermal orbit under i² averaged over blocks of about
    :data:`THERMAL_BLOCK_S` [°C]; the mean-current steady state for a leg already above
    :data:`THERMAL_SHORTCUT_FACTOR` × the limit (inf: runaway)."""
    from mjleg.electrical.thermal import ThermalNetwork, periodic_winding_peaks

    net = ThermalNetwork.from_motor(motor, opts.thermal)
    legs, n = current.shape
    b = _block_length(n, dt)
    q = np.square(current).reshape(legs, -1, b).mean(axis=2)
    peaks = _mean_winding_temperatures(net, np.mean(q, axis=1))
    orbit = peaks <= THERMAL_SHORTCUT_FACTOR * motor.max_winding_temperature_C
    if orbit.any():
        peaks[orbit] = periodic_winding_peaks(net, q[orbit], dt * b)
    return peaks


def _mean_winding_temperatures(net: ThermalNetwork, mean_current_sq: np.ndarray) -> np.ndarray:
    """Winding temperature of the network's steady state under each stride-mean i² [°C] (inf: runaway)."""
    a = net.a0[None] + mean_current_sq[:, None, None] * net.a1[None]
    b = -(net.b0[None] + mean_current_sq[:, None] * net.b1[None])
    out = np.full(mean_current_sq.size, math.inf)
    stable = np.max(np.linalg.eigvals(a).real, axis=1) < 0.0
    if stable.any():
        out[stable] = np.linalg.solve(a[stable], b[stable][..., None])[:, 0, 0]
    return out
