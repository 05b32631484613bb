"""The ultracapacitor supply's ODE over one stride (paper eqs. 20–28), integrated on the trace's own grid.

State ``y = (u_cap, E_batt, E_diode, E_wire, E_conv, ∫i_d², E_bus)``: the capacitor voltage [V] and six
accumulators of the stride (energies [J], ∫i_d² [A²·s]) that feed nothing back. The bus power is the trace's,
linear between its samples, so the right-hand side is smooth inside a cell except where the diode turns on or
off (``u_batt − G·u_cap − u_ft`` changes sign) or the converter changes direction (``i_bc`` changes sign); at
both the right-hand side is continuous and only its slope jumps (eqs. 24–27).

Each cell of the grid is one classical Runge–Kutta (RK4) step, or ``substeps`` equal ones, with every switch
inside the cell located (secant-bisection on the switching function along the step, to rounding) and the
cell split there, so every RK4 step integrates one smooth branch: the error is RK4's truncation error on
time constants of ≥ 0.3 s (the diode's R_s·C/G²) against a 1 ms cell, and the steps never straddle a kink of
the power nor a switch. :func:`substeps_for` doubles ``substeps`` until halving the steps changes a stride's
figures by less than a relative tolerance.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

__all__ = ["CapacitorBus", "StrideSolution", "integrate_stride", "substeps_for", "DEPLETED_V"]

#: Capacitor voltage taken as empty [V] (the bus current p_bus/(G·u_cap) diverges as u_cap -> 0).
DEPLETED_V = 1e-3

#: Most switches located inside one cell (more: the rest of the cell is one step on the branch it ends on).
_MAX_SWITCHES_PER_CELL = 4
_ROOT_ITERATIONS = 80
#: An accumulator below this (1 mJ, 1 mA²·s) is judged by :func:`substeps_for` on this scale, not its own.
_SMALLEST_TOTAL = 1e-3


@dataclasses.dataclass(frozen=True, kw_only=True)
class CapacitorBus:
    """Parameters of the supply with energy transfer and the stride's bus power.

    Attributes:
        power: bus power at each sample of the stride, closed periodically (``n + 1`` values) [W].
        dt: sample spacing [s].
        gain: G_cap [-]; battery_V: u_batt [V]; diode_V: u_ft [V]; resistance: R_s [Ω];
        efficiency: eta_b [-]; capacitance: C [F].
    """

    power: tuple[float, ...]
    dt: float
    gain: float
    battery_V: float
    diode_V: float
    resistance: float
    efficiency: float
    capacitance: float

    @property
    def n(self) -> int:
        return len(self.power) - 1

    @property
    def period(self) -> float:
        """The stride period, ``n · dt`` [s]."""
        return self.dt * self.n

    def power_at(self, t: float) -> float:
        """Bus power at ``t`` [s] into the stride (linear between samples) [W]."""
        s = (t % self.period) / self.dt
        k = min(int(s), self.n - 1)
        return self.power[k] + (self.power[k + 1] - self.power[k]) * (s - k)

    def currents(self, u_cap: float, p_bus: float) -> tuple[float, float, float, float]:
        """(u_bus, i_bus, i_d, i_bc) for a capacitor voltage [V] and bus power [W] (eqs. 20–26)."""
        u_bus = self.gain * u_cap
        i_bus = p_bus / u_bus
        i_d = max(self.battery_V - u_bus - self.diode_V, 0.0) / self.resistance
        return u_bus, i_bus, i_d, i_bus - i_d

    def branch(self, u_cap: float, p_bus: float) -> tuple[bool, bool]:
        """(diode conducting, converter feeding the bus) at this state."""
        _, _, i_d, i_bc = self.currents(u_cap, p_bus)
        return i_d > 0.0, i_bc > 0.0

    def switching(self, u_cap: float, p_bus: float, branch: tuple[bool, bool]) -> tuple[float, float]:
        """The two switching functions on ``branch`` (their signs give the branch): diode forward voltage
        beyond u_ft [V], converter current i_bc [A]."""
        u_bus = self.gain * u_cap
        forward = self.battery_V - u_bus - self.diode_V
        i_d = forward / self.resistance if branch[0] else 0.0
        return forward, p_bus / u_bus - i_d

    def rates(self, u_cap: float, p_bus: float, branch: tuple[bool, bool]) -> tuple[float, ...]:
        """dy/dt on ``branch`` (eqs. 24–28, the switches held): du_cap/dt, then the accumulators' rates."""
        u_bus = self.gain * u_cap
        i_d = (self.battery_V - u_bus - self.diode_V) / self.resistance if branch[0] else 0.0
        i_bc = p_bus / u_bus - i_d
        if branch[1]:
            i_cap, conv = self.gain * i_bc / self.efficiency, u_bus * i_bc * (1.0 / self.efficiency - 1.0)
        else:
            i_cap, conv = self.gain * i_bc * self.efficiency, -u_bus * i_bc * (1.0 - self.efficiency)
        return (-i_cap / self.capacitance, self.battery_V * i_d, self.diode_V * i_d,
                self.resistance * i_d * i_d, conv, i_d * i_d, p_bus)


@dataclasses.dataclass(frozen=True, kw_only=True)
class StrideSolution:
    """One stride of the capacitor ODE from ``u_cap[0]``.

    Attributes:
        u_cap: capacitor voltage at the grid's samples and the stride's end, ``(n + 1,)`` [V] (NaN after a
            depletion).
        totals: the accumulators over the stride (E_batt, E_diode, E_wire, E_conv [J], ∫i_d² [A²·s],
            E_bus [J]).
        depleted_at: time into the stride at which u_cap fell to :data:`DEPLETED_V` [s] (``None``: it did
            not).
    """

    u_cap: np.ndarray
    totals: tuple[float, ...]
    depleted_at: float | None


def _rk4(bus: CapacitorBus, u: float, t0: float, h: float, p0: float, slope: float,
         branch: tuple[bool, bool]) -> tuple[float, tuple[float, ...]]:
    """One RK4 step of size ``h`` on ``branch`` from ``u`` at time ``t0`` of a cell whose power is
    ``p0 + slope·t``; returns the new u_cap (NaN when it or a stage is not above :data:`DEPLETED_V`) and the
    accumulators' increments."""
    pa, pm, pb = p0 + slope * t0, p0 + slope * (t0 + 0.5 * h), p0 + slope * (t0 + h)
    k1 = bus.rates(u, pa, branch)
    u2 = u + 0.5 * h * k1[0]
    if not u2 > DEPLETED_V:
        return math.nan, ()
    k2 = bus.rates(u2, pm, branch)
    u3 = u + 0.5 * h * k2[0]
    if not u3 > DEPLETED_V:
        return math.nan, ()
    k3 = bus.rates(u3, pm, branch)
    u4 = u + h * k3[0]
    if not u4 > DEPLETED_V:
        return math.nan, ()
    k4 = bus.rates(u4, pb, branch)
    w = h / 6.0
    u_new = u + w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
    if not u_new > DEPLETED_V:
        return math.nan, ()
    return u_new, tuple(w * (a + 2.0 * b + 2.0 * c + d)
                        for a, b, c, d in zip(k1[1:], k2[1:], k3[1:], k4[1:], strict=True))


def _root(fun: Callable[[float], float], a: float, b: float, fa: float, fb: float) -> float:
    """A zero of ``fun`` in ``[a, b]`` where ``fa``, ``fb`` have opposite signs (secant steps kept inside the
    bracket, bisection otherwise), to rounding."""
    x = 0.5 * (a + b)
    for _ in range(_ROOT_ITERATIONS):
        x = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
        if not a < x < b:
            x = 0.5 * (a + b)
        fx = fun(x)
        if fx == 0.0 or b - a <= 4e-16 * max(abs(a), abs(b), 1e-300):
            return x
        if (fx > 0.0) == (fa > 0.0):
            a, fa = x, fx
        else:
            b, fb = x, fx
    return x


def _cell(bus: CapacitorBus, u: float, p0: float, slope: float,
          h: float) -> tuple[float, list[float], float | None]:
    """Integrate a cell of length ``h`` with power ``p0 + slope·t`` from ``u``, split at every switch it
    crosses; returns u at its end, the accumulators' increments and the time of a depletion (``None``)."""
    totals = [0.0] * 6
    t = 0.0
    branch = bus.branch(u, p0)
    for _ in range(_MAX_SWITCHES_PER_CELL + 1):
        u_end, inc = _rk4(bus, u, t, h - t, p0, slope, branch)
        if math.isnan(u_end):
            def level(s: float, u: float = u, t: float = t, branch: tuple[bool, bool] = branch) -> float:
                us = _rk4(bus, u, t, s, p0, slope, branch)[0]
                return -DEPLETED_V if math.isnan(us) else us - DEPLETED_V
            return math.nan, totals, t + _root(level, 0.0, h - t, u - DEPLETED_V, -DEPLETED_V)
        after = bus.branch(u_end, p0 + slope * h)
        if after == branch:
            break
        which = 0 if after[0] != branch[0] else 1

        def along(s: float, u: float = u, t: float = t, branch: tuple[bool, bool] = branch,
                  which: int = which) -> float:
            us = _rk4(bus, u, t, s, p0, slope, branch)[0]
            return -1.0 if math.isnan(us) else bus.switching(us, p0 + slope * (t + s), branch)[which]

        start, end = bus.switching(u, p0 + slope * t, branch)[which], along(h - t)
        if start == 0.0 or (start > 0.0) == (end > 0.0):
            break  # the branch test and the switching function disagree only at rounding: stay
        s = _root(along, 0.0, h - t, start, end)
        u, inc = _rk4(bus, u, t, s, p0, slope, branch)
        totals = [a + b for a, b in zip(totals, inc, strict=True)]
        t += s
        branch = (not branch[0], branch[1]) if which == 0 else (branch[0], not branch[1])
    else:
        u_end, inc = _rk4(bus, u, t, h - t, p0, slope, branch)
        if math.isnan(u_end):
            return math.nan, totals, t
    return u_end, [a + b for a, b in zip(totals, inc, strict=True)], None


def integrate_stride(bus: CapacitorBus, u0: float, *, substeps: int = 1) -> StrideSolution:
    """One stride of the ODE from ``u_cap = u0`` [V], ``substeps`` RK4 steps (each split at switches) per
    cell."""
    n, h = bus.n, bus.dt / substeps
    u_cap = np.full(n + 1, math.nan)
    u_cap[0] = u = u0
    totals = [0.0] * 6
    for k in range(n):
        slope = (bus.power[k + 1] - bus.power[k]) / bus.dt
        for j in range(substeps):
            u, inc, depleted = _cell(bus, u, bus.power[k] + slope * j * h, slope, h)
            if depleted is not None:
                return StrideSolution(u_cap=u_cap, totals=tuple(totals),
                                      depleted_at=k * bus.dt + j * h + depleted)
            totals = [a + b for a, b in zip(totals, inc, strict=True)]
        u_cap[k + 1] = u
    return StrideSolution(u_cap=u_cap, totals=tuple(totals), depleted_at=None)


def substeps_for(bus: CapacitorBus, u0: float, rtol: float, *,
                 most: int = 64) -> tuple[int, StrideSolution]:
    """The fewest RK4 steps per cell (1, 2, 4, …, ``most``) for which halving the step changes one stride
    from ``u0`` by at most ``rtol`` relative in its final u_cap and in every accumulator (each against its own
    size, or :data:`_SMALLEST_TOTAL` if smaller); returns them with that stride's solution."""
    coarse, substeps = integrate_stride(bus, u0, substeps=1), 1
    while substeps < most and coarse.depleted_at is None:
        fine = integrate_stride(bus, u0, substeps=2 * substeps)
        if fine.depleted_at is not None:
            return 2 * substeps, fine
        du = abs(coarse.u_cap[-1] - fine.u_cap[-1]) / abs(fine.u_cap[-1])
        de = max(abs(a - b) / max(abs(b), _SMALLEST_TOTAL)
                 for a, b in zip(coarse.totals, fine.totals, strict=True))
        if du <= rtol and de <= rtol:
            break
        coarse, substeps = fine, 2 * substeps
    return substeps, coarse
