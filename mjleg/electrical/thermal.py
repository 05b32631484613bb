"""Motor heat stage: lumped thermal network of the winding and housing, at the periodic steady state.

Two-node model (default), temperatures in °C::

    C_w dT_w/dt = P_cu - (T_w - T_h)/R_wh
    C_h dT_h/dt = (T_w - T_h)/R_wh - (T_h - T_amb)/R_ha
    P_cu = i²·R_ref·(1 + alpha·(T_w - T_ref)),   C_w = tau_w/R_wh,  C_h = tau_m/R_ha   (datasheet convention)

The one-node option lumps both: C = C_w + C_h, R = R_wh + R_ha (the form of MuJoCo's ``dcmotor`` thermal
model). Because P_cu is linear in T_w, the network is a *linear* ODE with stride-periodic coefficients.
Holding i² constant over each sample interval, each step is exact (matrix exponential), and the periodic
orbit solves ``x0 = Phi·x0 + Gamma`` over one stride (``Phi``, ``Gamma`` the stride's monodromy): no
brute-force run over the thousands of strides the ~1000 s housing time constant would need. A spectral
radius of ``Phi`` >= 1 means thermal runaway (the copper loss grows faster with temperature than the
network sheds it).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from enum import StrEnum

import numpy as np
from scipy.linalg import expm

from mjleg.electrical.motor import COPPER_ALPHA_PER_K
from mjleg.electrical.pipeline import PerJointResult, PipelineContext, ResultBase, StageBase
from mjleg.motors import Motor
from mjleg.options import set_choice, set_flag, set_range

__all__ = [
    "ThermalModel",
    "ThermalOptions",
    "ThermalNetwork",
    "ThermalJoint",
    "ThermalResult",
    "ThermalStage",
    "ThermalRunawayWarning",
    "batched_expm",
    "MotorOverheatWarning",
    "periodic_steady_state",
    "periodic_winding_peaks",
    "rowwise_expm",
    "prefix_products",
]


class ThermalRunawayWarning(RuntimeWarning):
    """The winding temperature has no periodic steady state (copper loss outgrows heat removal)."""


class MotorOverheatWarning(RuntimeWarning):
    """The periodic peak winding temperature exceeds the motor's maximum."""


class ThermalModel(StrEnum):
    TWO_NODE = "two_node"  #: winding and housing nodes (default)
    ONE_NODE = "one_node"  #: one lumped node, C = C_w + C_h, R = R_wh + R_ha (as MuJoCo's dcmotor)


@dataclasses.dataclass(frozen=True, kw_only=True)
class ThermalOptions:
    """Options of the thermal stage.

    Attributes:
        model: ``"two_node"`` (default) or ``"one_node"``.
        ambient_C: ambient temperature [°C]; 25 °C, the maxon catalogue reference ambient.
        alpha_per_K: temperature coefficient of the winding resistance [1/K]; copper 0.00393.
        temperature_dependent_resistance: scale R with the winding temperature (default on).
        settle_tolerance_K: tolerance for the reported number of strides from a cold start to the periodic
            state [K].
    """

    model: ThermalModel | str = ThermalModel.TWO_NODE
    ambient_C: float = 25.0
    alpha_per_K: float = COPPER_ALPHA_PER_K
    temperature_dependent_resistance: bool = True
    settle_tolerance_K: float = 0.5

    def __post_init__(self) -> None:
        set_choice(self, "model", ThermalModel)
        set_range(self, "ambient_C", low=-50.0, high=100.0)
        set_range(self, "alpha_per_K", low=0.0, high=0.01)
        set_flag(self, "temperature_dependent_resistance")
        set_range(self, "settle_tolerance_K", low=0.0, low_inclusive=False)


@dataclasses.dataclass(frozen=True, kw_only=True)
class ThermalNetwork:
    """Linear network ``dx/dt = (A0 + i²·A1)·x + (b0 + i²·b1)``, x = node temperatures [°C].

    Build it with :meth:`from_motor`. Node 0 is the winding.
    """

    a0: np.ndarray
    a1: np.ndarray
    b0: np.ndarray
    b1: np.ndarray

    @classmethod
    def from_motor(cls, motor: Motor, options: ThermalOptions) -> ThermalNetwork:
        alpha = options.alpha_per_K if options.temperature_dependent_resistance else 0.0
        r_ref, t_ref, t_amb = (
            motor.resistance_ohm,
            motor.resistance_reference_temperature_C,
            options.ambient_C,
        )
        r_wh = motor.thermal_resistance_winding_housing_K_per_W
        r_ha = motor.thermal_resistance_housing_ambient_K_per_W
        c_w = motor.thermal_capacitance_winding_J_per_K
        c_h = motor.thermal_capacitance_housing_J_per_K
        if options.model is ThermalModel.ONE_NODE:
            r, c = r_wh + r_ha, c_w + c_h
            return cls(
                a0=np.array([[-1.0 / (r * c)]]),
                a1=np.array([[r_ref * alpha / c]]),
                b0=np.array([t_amb / (r * c)]),
                b1=np.array([r_ref * (1.0 - alpha * t_ref) / c]),
            )
        return cls(
            a0=np.array(
                [
                    [-1.0 / (r_wh * c_w), 1.0 / (r_wh * c_w)],
                    [1.0 / (r_wh * c_h), -(1.0 / r_wh + 1.0 / r_ha) / c_h],
                ]
            ),
            a1=np.array([[r_ref * alpha / c_w, 0.0], [0.0, 0.0]]),
            b0=np.array([0.0, t_amb / (r_ha * c_h)]),
            b1=np.array([r_ref * (1.0 - alpha * t_ref) / c_w, 0.0]),
        )

    @property
    def size(self) -> int:
        return self.b0.size

    def step_maps(self, current_sq: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Exact one-step maps ``x[k+1] = Phi[k]·x[k] + Gamma[k]`` for i² held at ``current_sq[k]``.

        Returns:
            ``Phi`` of shape ``(n, m, m)`` and ``Gamma`` of shape ``(n, m)``.
        """
        m = self.size
        e = batched_expm(self.step_generators(current_sq, dt))
        return e[:, :m, :m], e[:, :m, m]

    def cumulative_maps(self, current_sq: np.ndarray, dt: float) -> np.ndarray:
        """Maps from the start to after each step, ``[x[k+1]; 1] = P[k]·[x[0]; 1]``: the products of the
        augmented one-step maps ``[[Phi[k], Gamma[k]], [0, 1]]``, shape ``(n, m + 1, m + 1)``.

        Computed as a prefix product in ⌈log2 n⌉ batched matrix products (no loop over samples); the
        products differ from the sample-by-sample recursion only by rounding (associativity).
        """
        return prefix_products(batched_expm(self.step_generators(current_sq, dt)))

    def step_generators(self, current_sq: np.ndarray, dt: float) -> np.ndarray:
        """``dt·[[A(q), b(q)], [0, 0]]`` per sample, shape ``(n, m + 1, m + 1)``: the matrices whose
        exponentials are the one-step maps of :meth:`step_maps`."""
        q = np.asarray(current_sq, dtype=float)
        m = self.size
        aug = np.zeros((q.size, m + 1, m + 1))
        aug[:, :m, :m] = (self.a0[None] + q[:, None, None] * self.a1[None]) * dt
        aug[:, :m, m] = (self.b0[None] + q[:, None] * self.b1[None]) * dt
        return aug

    def simulate(self, current_sq: np.ndarray, dt: float, x0: np.ndarray) -> np.ndarray:
        """Node temperatures at ``t_k = k·dt``, k = 0..n, from ``x0`` (shape ``(n + 1, m)``) [°C]."""
        m, x0 = self.size, np.asarray(x0, dtype=float)
        p = self.cumulative_maps(current_sq, dt)
        x = np.empty((len(p) + 1, m))
        x[0] = x0
        x[1:] = p[:, :m, :m] @ x0 + p[:, :m, m]
        return x


#: Largest 1-norm the truncated Taylor series of :func:`batched_expm` is evaluated at; the order is chosen so
#: that the first dropped term, ``TAYLOR_MAX_NORM**(n+1)/(n+1)!``, is below double precision.
TAYLOR_MAX_NORM = 1.0 / 16.0
TAYLOR_ORDER = 9
#: Most squarings before :func:`batched_expm` hands a stack to scipy (norm > 2**30 / 16: an absurd current).
MAX_SQUARINGS = 30


def prefix_products(maps: np.ndarray) -> np.ndarray:
    """``P[k] = maps[k] @ maps[k-1] @ … @ maps[0]`` for every ``k`` of a stack ``(n, k, k)`` (an inclusive
    scan: ⌈log2 n⌉ batched products, each pairing a partial product with the one ``shift`` samples
    before it)."""
    out = np.array(maps, dtype=float)
    shift = 1
    while shift < len(out):
        out[shift:] = out[shift:] @ out[:-shift]  # the right side is evaluated before it is stored
        shift *= 2
    return out


def _squarings(norm: float) -> int | None:
    """Squarings :func:`batched_expm` uses for a stack whose largest 1-norm is ``norm`` (``None``: the stack
    goes to scipy)."""
    if not math.isfinite(norm):
        return None
    squarings = max(0, math.ceil(math.log2(norm / TAYLOR_MAX_NORM))) if norm > TAYLOR_MAX_NORM else 0
    return None if squarings > MAX_SQUARINGS else squarings


def batched_expm(mats: np.ndarray) -> np.ndarray:
    """``expm`` of each matrix of a stack ``(n, k, k)``, to double precision (scaling and squaring).

    A thermal step (dt = 1 ms against time constants of seconds) has a 1-norm of ~1e-3, where a degree-9
    Taylor polynomial is exact to rounding (first dropped term < 1e-17 relative at norm 1/16); a stack whose
    largest norm is above 1/16 (large currents) is scaled by 2**-s and the result squared s times. Far cheaper
    than :func:`scipy.linalg.expm` on a stack, which runs one Padé evaluation per matrix; non-finite or absurd
    stacks still go to scipy.
    """
    squarings = _squarings(float(np.max(np.sum(np.abs(mats), axis=-2))) if mats.size else 0.0)
    if squarings is None:
        return expm(mats)
    scaled = mats / 2.0**squarings
    eye = np.broadcast_to(np.eye(mats.shape[-1]), mats.shape)
    out = eye + scaled / TAYLOR_ORDER
    for j in range(TAYLOR_ORDER - 1, 0, -1):  # Horner: I + M(I + M/2(I + M/3(...)))
        out = eye + (scaled @ out) / j
    for _ in range(squarings):
        out = out @ out
    return out


def rowwise_expm(mats: np.ndarray) -> np.ndarray:
    """:func:`batched_expm` of each row of a stack ``(rows, n, k, k)``, every row scaled for its own largest
    norm, so a row's result is the one it gets alone (it does not depend on the rows beside it)."""
    rows = mats.shape[0]
    norms = np.max(np.sum(np.abs(mats), axis=-2).reshape(rows, -1), axis=1) if mats.size else np.zeros(rows)
    keys = [_squarings(float(v)) for v in norms]
    out = np.empty_like(mats, dtype=float)
    for key in set(keys):
        pick = np.array([k == key for k in keys])
        out[pick] = batched_expm(mats[pick].reshape(-1, *mats.shape[-2:])).reshape(out[pick].shape)
    return out


@dataclasses.dataclass(frozen=True, kw_only=True)
class PeriodicOrbit:
    """Periodic solution of a network over one stride.

    Attributes:
        states: node temperatures at the stride's samples, shape ``(n, m)`` [°C] (inf on runaway).
        spectral_radius: of the stride monodromy Phi [-] (>= 1: runaway).
        residual: max |x(period) - x(0)| of the orbit mapped through the stride once more [K] (rounding
            of the solve and the products only).
        strides_to_settle: strides from all nodes at ambient until within the tolerance of the orbit
            (-1: runaway or not counted).
    """

    states: np.ndarray
    spectral_radius: float
    residual: float
    strides_to_settle: int


def periodic_steady_state(
    network: ThermalNetwork, current_sq: np.ndarray, dt: float, *, start: np.ndarray, tolerance: float | None
) -> PeriodicOrbit:
    """Periodic orbit of ``network`` driven by the stride-periodic i² profile ``current_sq`` [A²].

    Args:
        network: thermal network.
        current_sq: i² at each sample of the stride [A²].
        dt: sample spacing [s].
        start: cold-start state (all nodes at ambient) for the settle count [°C].
        tolerance: settle tolerance [K]; ``None`` skips the settle count (``strides_to_settle = -1``).
    """
    m = network.size
    p = network.cumulative_maps(current_sq, dt)
    n = len(p)
    mono, offset = (p[-1, :m, :m], p[-1, :m, m]) if n else (np.eye(m), np.zeros(m))
    rho, x0s = _orbit_starts(mono[None], offset[None])
    if not math.isfinite(x0s[0, 0]):
        return PeriodicOrbit(
            states=np.full((n, m), np.inf),
            spectral_radius=float(rho[0]),
            residual=math.inf,
            strides_to_settle=-1,
        )
    x0 = x0s[0]
    x = np.empty((n + 1, m))
    x[0] = x0
    x[1:] = p[:, :m, :m] @ x0 + p[:, :m, m]
    return PeriodicOrbit(
        states=x[:-1],
        spectral_radius=float(rho[0]),
        residual=float(np.max(np.abs(x[-1] - x0))),
        strides_to_settle=(
            -1 if tolerance is None else _strides_to_settle(mono, np.asarray(start) - x0, tolerance)
        ),
    )


def _orbit_starts(mono: np.ndarray, offset: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Spectral radius of each stride monodromy ``(rows, m, m)`` and the periodic orbit's start
    ``x0 = (I − Phi)⁻¹·offset`` ``(rows, m)``, inf where there is none: a radius ≥ 1 − 1e-12 (runaway) or a
    non-finite monodromy or offset (an absurd current overflowed; reported as a runaway too)."""
    rows, m = offset.shape
    finite = np.all(np.isfinite(mono), axis=(1, 2))
    rho = np.full(rows, math.inf)
    if finite.any():
        rho[finite] = np.max(np.abs(np.linalg.eigvals(mono[finite])), axis=1)
    ok = (rho < 1.0 - 1e-12) & np.all(np.isfinite(offset), axis=1)
    x0 = np.full((rows, m), math.inf)
    if ok.any():
        x0[ok] = np.linalg.solve(np.eye(m) - mono[ok], offset[ok][..., None])[..., 0]
    return rho, x0


def periodic_winding_peaks(network: ThermalNetwork, current_sq: np.ndarray, dt: float) -> np.ndarray:
    """Peak winding temperature on the periodic orbit of each row of ``current_sq`` ``(rows, n)`` [A²], i.e.
    ``max(periodic_steady_state(...).states[:, 0])`` row by row, for a whole bank at once [°C] (inf: no
    periodic orbit, see :func:`periodic_steady_state`)."""
    q = np.atleast_2d(np.asarray(current_sq, dtype=float))
    rows, n = q.shape
    m = network.size
    gens = network.step_generators(q.reshape(-1), dt).reshape(rows, n, m + 1, m + 1)
    p = prefix_products(np.swapaxes(rowwise_expm(gens), 0, 1))  # (n, rows, m + 1, m + 1)
    _, x0 = _orbit_starts(p[-1, :, :m, :m], p[-1, :, :m, m])
    peaks = np.full(rows, math.inf)
    ok = np.isfinite(x0[:, 0])
    if ok.any():
        start = x0[ok]
        winding = np.einsum("krj,rj->kr", p[:-1, ok, 0, :m], start) + p[:-1, ok, 0, m]  # x[1 .. n-1]
        peaks[ok] = np.maximum(start[:, 0], np.max(winding, axis=0, initial=-math.inf))
    return peaks


def _strides_to_settle(mono: np.ndarray, error0: np.ndarray, tolerance: float) -> int:
    """Smallest stride count m with max|Phi^m·e0| < tolerance (bisection on m; e decays monotonically for
    the passive networks here)."""

    def err(k: int) -> float:
        return float(np.max(np.abs(np.linalg.matrix_power(mono, k) @ error0)))

    if err(0) < tolerance:
        return 0
    hi = 1
    while err(hi) >= tolerance:
        hi *= 2
        if hi > 1 << 40:
            return -1
    lo = hi // 2
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if err(mid) < tolerance else (mid, hi)
    return hi


@dataclasses.dataclass(frozen=True, kw_only=True)
class ThermalJoint(ResultBase):
    """Thermal state of one joint's motor over the periodic stride.

    Attributes:
        winding_temperature: T_w [°C].
        housing_temperature: T_h [°C] (the single node for the one-node model).
        copper_loss: i²·R(T_w) [W].
        peak_winding_temperature: max T_w [°C] (inf on runaway).
        max_winding_temperature: the motor's limit [°C].
        within_limit: peak below the limit.
        runaway: no periodic steady state exists.
        spectral_radius: of the stride monodromy [-].
        strides_to_settle: strides from a cold start to within the tolerance (-1 on runaway).
        periodicity_residual: [K].
    """

    winding_temperature: np.ndarray
    housing_temperature: np.ndarray
    copper_loss: np.ndarray
    peak_winding_temperature: float
    max_winding_temperature: float
    within_limit: bool
    runaway: bool
    spectral_radius: float
    strides_to_settle: int
    periodicity_residual: float


@dataclasses.dataclass(frozen=True, kw_only=True)
class ThermalResult(PerJointResult):
    knee: ThermalJoint | None = None
    ankle: ThermalJoint | None = None
    options: ThermalOptions


def thermal_joint(
    motor: Motor, current: np.ndarray, dt: float, options: ThermalOptions, *, joint: str = ""
) -> ThermalJoint:
    """Periodic thermal state of ``motor`` for the stride current profile ``current`` [A]."""
    net = ThermalNetwork.from_motor(motor, options)
    q = np.square(np.asarray(current, dtype=float))
    orbit = periodic_steady_state(
        net, q, dt, start=np.full(net.size, options.ambient_C), tolerance=options.settle_tolerance_K
    )
    t_w = orbit.states[:, 0]
    t_h = orbit.states[:, -1]
    alpha = options.alpha_per_K if options.temperature_dependent_resistance else 0.0
    with np.errstate(invalid="ignore"):
        p_cu = q * motor.resistance_ohm * (1.0 + alpha * (t_w - motor.resistance_reference_temperature_C))
    runaway = orbit.spectral_radius >= 1.0 - 1e-12
    peak = math.inf if runaway else float(np.max(t_w))
    label = f"{joint} motor {motor.key}" if joint else f"motor {motor.key}"
    if runaway:
        warnings.warn(
            f"{label}: thermal runaway, no periodic winding temperature (spectral radius "
            f"{orbit.spectral_radius:.6f}): copper losses grow faster with temperature than the motor can "
            "shed heat, so the printed peak temperature is infinite and the design cannot run continuously; "
            "lower the RMS motor current (RMS torque) or choose a larger motor",
            ThermalRunawayWarning,
            stacklevel=3,
        )
    elif peak > motor.max_winding_temperature_C:
        warnings.warn(
            f"{label}: peak winding temperature {peak:.1f} °C exceeds the maximum "
            f"{motor.max_winding_temperature_C:g} °C: the printed temperature and losses are those of the "
            "periodic steady state, which the winding would not survive in continuous walking; lower the RMS "
            "motor torque (reduction, springs) or choose a motor with a higher nominal torque",
            MotorOverheatWarning,
            stacklevel=3,
        )
    return ThermalJoint(
        winding_temperature=t_w,
        housing_temperature=t_h,
        copper_loss=p_cu,
        peak_winding_temperature=peak,
        max_winding_temperature=motor.max_winding_temperature_C,
        within_limit=bool(peak < motor.max_winding_temperature_C),
        runaway=runaway,
        spectral_radius=orbit.spectral_radius,
        strides_to_settle=orbit.strides_to_settle,
        periodicity_residual=orbit.residual,
    )


class ThermalStage(StageBase):
    """Built-in stage ``thermal``: periodic winding and housing temperatures of each motor."""

    name = "thermal"
    requires = ("motor",)
    provides = ("winding_temperature", "housing_temperature", "copper_loss", "peak_winding_temperature")
    options_type = ThermalOptions

    def run(self, context: PipelineContext) -> ThermalResult:
        options, dt = self.prepare(context)
        motor_result = context.result("motor")
        joints = {
            j: thermal_joint(context.motor(j), motor_result.joint(j).current, dt, options, joint=j)
            for j in context.joints
        }
        return ThermalResult(**joints, options=options)
