"""Numerics on one periodic stride sampled on a uniform grid: time step, integral, derivative, RMS, edges.

A stride trace holds ``n`` samples at ``t_k = k·dt`` with ``n·dt = period`` (the sample at ``t = period``
is the first one again). On such a grid the trapezoidal rule over the closed period equals the plain sum
times ``dt``, and derivatives are periodic centred differences. A grid that repeats the end sample
(``t[-1] = period``) is refused, because it would count that sample twice.
"""

from __future__ import annotations

import numpy as np

from mjleg.errors import PluginError

__all__ = [
    "periodic_grid", "stride_integral", "periodic_derivative", "periodic_running_mean", "rms", "peak_abs",
    "periodic_edges",
]


def periodic_grid(time: np.ndarray, period: float, *, rtol: float = 1e-6) -> tuple[float, int]:
    """Return ``(dt, n)``: the uniform time step [s] and the number of samples of one period.

    Raises:
        PluginError: the grid is not uniform or does not span the period.
    """
    t = np.asarray(time, dtype=float)
    if t.ndim != 1 or t.size < 3:
        raise PluginError(f"trace time must be a 1-D array of at least 3 samples, got shape {t.shape}")
    steps = np.diff(t)
    dt = float(np.mean(steps))
    if dt <= 0 or np.max(np.abs(steps - dt)) > 1e-6 * dt + 1e-12:
        raise PluginError("trace time grid must be uniform and increasing")
    n = t.size
    if abs(t[-1] - t[0] + dt - period) > 1e-3 * dt + rtol * period:
        raise PluginError(
            f"trace time grid spans {t[-1] - t[0] + dt:.6g} s but the period is {period:.6g} s; "
            "expected n samples t_k = k*dt with n*dt = period (no repeated end sample)"
        )
    return period / n, n


def stride_integral(values: np.ndarray, dt: float) -> float:
    """Integral over one periodic stride (trapezoidal rule on the closed period) [unit·s]."""
    return float(np.sum(values) * dt)


def periodic_derivative(values: np.ndarray, dt: float) -> np.ndarray:
    """Second-order centred difference of a periodic sampled signal along its last axis [unit/s]."""
    return (np.roll(values, -1, axis=-1) - np.roll(values, 1, axis=-1)) / (2.0 * dt)


def periodic_running_mean(values: np.ndarray, width: int) -> np.ndarray:
    """Centred running mean over ``width`` samples of a periodic signal, along axis 0 (1-D or 2-D) [unit].

    The window spans exactly ``width`` sample intervals and is centred on each sample: an odd
    ``width`` averages ``width`` samples, an even one ``width + 1`` samples with half weight on the two end
    samples (a plain even window would be centred half a sample off, a time shift that changes with the
    step). The window wraps around the stride; ``width ≤ 1`` returns the values unchanged.
    """
    y = np.asarray(values, dtype=float)
    if width <= 1:
        return y
    if width % 2:
        kernel = np.ones(width) / width
    else:
        kernel = np.ones(width + 1) / width
        kernel[[0, -1]] *= 0.5
    pad = kernel.size // 2
    wrapped = np.concatenate([y[-pad:], y, y[:pad]], axis=0)
    if y.ndim == 1:
        return np.convolve(wrapped, kernel, mode="valid")
    return np.apply_along_axis(lambda col: np.convolve(col, kernel, mode="valid"), 0, wrapped)


def rms(values: np.ndarray) -> float:
    """Root mean square over the stride (periodic grid)."""
    return float(np.sqrt(np.mean(np.square(values))))


def peak_abs(values: np.ndarray) -> float:
    """Largest absolute value."""
    return float(np.max(np.abs(values)))


def periodic_edges(flags: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(rising, falling)``: sample indices where a periodic boolean signal turns on, and the first sample
    off after it was on (the last sample precedes the first)."""
    f = np.asarray(flags, bool)
    prev = np.roll(f, 1)
    return np.flatnonzero(f & ~prev), np.flatnonzero(~f & prev)
