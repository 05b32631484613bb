"""A sweep's outputs: ``sweep.parquet`` and ``sweep.csv`` (one row per design), ``sweep.json`` (what produced
them, the best feasible design) and ``landscape.png`` (energy over two chosen parameters, feasible region
marked)."""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mjleg.electrical.feasibility import relax_text
from mjleg.errors import MjlegError, OptimiseError
from mjleg.files import atomic_write_bytes, atomic_write_text
from mjleg.optimise.sweep import SweepResult, column_units

__all__ = ["import_pyarrow", "sweep_metadata", "write_sweep", "plot_landscape", "colour_range"]


def import_pyarrow() -> Any:
    """``pyarrow.parquet``, or a clear error naming the extra to install."""
    try:
        import pyarrow.parquet as pq
    except ImportError:
        raise MjlegError("mjleg sweep writes Parquet: pip install 'mjleg[sweep]' (pyarrow)") from None
    return pq


def _num(v: Any) -> Any:
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return v


def sweep_metadata(result: SweepResult) -> dict[str, Any]:
    """What produced the sweep, its counts and its best feasible design (JSON-able)."""
    from importlib.metadata import version

    import mujoco

    from mjleg import __version__

    spec, p = result.spec, result.spec.problem
    best = result.best_feasible()
    cols = result.columns
    return {
        "joint": p.joint,
        "config": p.space.config.value,
        "motor": p.space.motor,
        "method": spec.method,
        "points": spec.points,
        "seed": spec.seed,
        "chunk": spec.chunk,
        "designs": result.size,
        "feasible_designs": int(np.count_nonzero(cols["feasible"])),
        "bounds": {q.name: [q.low, q.high, q.unit] for q in p.space.parameters},
        "fixed": {k: v for k, v in p.space.base.to_dict().items() if k not in p.space.names},
        "objective": {"energy_weight_per_J": p.energy_weight, "power_weight_per_W": p.power_weight},
        "limits": p.limits,
        "relax": dict(p.relax),
        "supply_voltage_V": p.supply_voltage,
        "timestep_s": p.timestep,
        "max_strides": p.max_strides,
        "fingerprint": p.fingerprint(),
        "best_feasible": None if best is None else {k: _num(v[best]) for k, v in cols.items()},
        "columns": column_units(spec),
        "versions": {"mjleg": __version__, "mujoco": mujoco.__version__, "numpy": np.__version__,
                     "pyarrow": version("pyarrow")},
        "executor": result.executor,
        "resumed_chunks": result.resumed_chunks,
        "wall_time_s": result.wall_time_s,
    }


def _csv_text(columns: dict[str, np.ndarray]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    names = list(columns)
    w.writerow(names)
    for row in zip(*(columns[n].tolist() for n in names), strict=True):
        w.writerow([repr(v) if isinstance(v, float) else v for v in row])
    return buf.getvalue()


def write_sweep(
    result: SweepResult, out_dir: str | Path, *, plot: Sequence[str] | None = None,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Path]:
    """Write the sweep's files into ``out_dir`` (each atomically); returns ``{file name: path}``.

    Args:
        plot: the two parameters of the landscape (default the first two swept; one swept parameter: a curve).
        extra: keys added to the metadata (``sweep.json``, the Parquet schema), e.g. the task store's
            provenance.
    """
    import pyarrow as pa

    pq = import_pyarrow()
    out = Path(out_dir)
    meta = {**sweep_metadata(result), **(extra or {})}
    meta_text = json.dumps(meta, indent=2, allow_nan=False)
    table = pa.table({k: pa.array(v) for k, v in result.columns.items()})
    table = table.replace_schema_metadata({"mjleg.sweep": meta_text})
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    written = {
        "sweep.parquet": atomic_write_bytes(out / "sweep.parquet", sink.getvalue().to_pybytes()),
        "sweep.csv": atomic_write_text(out / "sweep.csv", _csv_text(result.columns)),
        "sweep.json": atomic_write_text(out / "sweep.json", meta_text),
    }
    written["landscape.png"] = plot_landscape(result, out / "landscape.png", plot=plot)
    return written


def _cells(values: np.ndarray, bins: int, *, grid: bool) -> tuple[np.ndarray, np.ndarray]:
    """Cell index of every value and the cell edges: a grid's distinct values, else ``bins`` equal bins.

    The outer edges are the lowest and highest value swept (a grid's end cells are half cells), so the axes
    never reach past the bounds (e.g. into a negative stiffness)."""
    distinct = np.unique(values)
    if grid:
        if distinct.size == 1:
            return np.zeros(values.shape, dtype=int), np.array([distinct[0] - 0.5, distinct[0] + 0.5])
        mids = 0.5 * (distinct[1:] + distinct[:-1])
        edges = np.concatenate([[distinct[0]], mids, [distinct[-1]]])
        return np.searchsorted(distinct, values), edges
    edges = np.linspace(values.min(), values.max(), bins + 1)
    return np.clip(np.searchsorted(edges, values, side="right") - 1, 0, bins - 1), edges


def colour_range(
    shown: np.ndarray, *, percentile: float = 90.0, spread: float = 1.5,
) -> tuple[float, float, bool]:
    """Colour scale of the landscape, ``(low, high, clipped)`` in the cells' unit: from the lowest cell to the
    highest, unless the cells above the ``percentile``-th percentile stretch the scale to more than ``spread``
    times the span below it (e.g. one column of the grid far above the rest): then the scale ends at that
    percentile and ``clipped`` is true (the figure says so)."""
    finite = shown[np.isfinite(shown)]
    if not finite.size:
        return 0.0, 1.0, False
    lo, top = float(finite.min()), float(finite.max())
    hi = float(np.percentile(finite, percentile))
    if top - lo <= spread * (hi - lo):
        return lo, (top if top > lo else lo + 1e-9), False
    return lo, hi, True


def _region_edges(inside: np.ndarray, xe: np.ndarray, ye: np.ndarray) -> list[list[tuple[float, float]]]:
    """Segments of the cell edges between cells inside and outside a region (``inside[iy, ix]``)."""
    pad = np.pad(inside, 1)
    segs = []
    for i in range(inside.shape[0] + 1):  # horizontal edges, y = ye[i]
        for j in np.flatnonzero(pad[i, 1:-1] != pad[i + 1, 1:-1]):
            segs.append([(xe[j], ye[i]), (xe[j + 1], ye[i])])
    for j in range(inside.shape[1] + 1):  # vertical edges, x = xe[j]
        for i in np.flatnonzero(pad[1:-1, j] != pad[1:-1, j + 1]):
            segs.append([(xe[j], ye[i]), (xe[j], ye[i + 1])])
    return segs


def _cell_minima(ix: np.ndarray, iy: np.ndarray, energy: np.ndarray, feasible: np.ndarray,
                 shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Per cell: the lowest energy of all its designs and of its feasible ones (NaN: none)."""
    every, ok = np.full(shape, np.nan), np.full(shape, np.nan)
    for i, j, e, f in zip(iy, ix, energy, feasible, strict=True):
        if np.isfinite(e):
            every[i, j] = e if np.isnan(every[i, j]) else min(every[i, j], e)
            if f:
                ok[i, j] = e if np.isnan(ok[i, j]) else min(ok[i, j], e)
    return every, ok


def _hatch(ax: Any, xe: np.ndarray, ye: np.ndarray, cells: np.ndarray) -> None:
    """Plain hatching (not a colour map) over exactly the cells where ``cells[iy, ix]`` is true."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Rectangle

    boxes = [Rectangle((xe[j], ye[i]), xe[j + 1] - xe[j], ye[i + 1] - ye[i]) for i, j in np.argwhere(cells)]
    if boxes:
        ax.add_collection(PatchCollection(boxes, facecolor=(1.0, 1.0, 1.0, 0.35), edgecolor="0.25",
                                          linewidth=0.0, hatch="//", antialiased=False))


def _landscape_2d(ax: Any, fig: Any, result: SweepResult, axes: Sequence[str], energy: np.ndarray) -> str:
    """The 2-D landscape on ``ax``; returns the note on the colour scale for the figure's footer."""
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Patch

    cols, feasible = result.columns, result.columns["feasible"]
    nb = int(np.clip(round(math.sqrt(result.size / 2)), 5, 60))
    grid = result.spec.method == "grid"
    ix, xe = _cells(cols[axes[0]], nb, grid=grid)
    iy, ye = _cells(cols[axes[1]], nb, grid=grid)
    every, ok = _cell_minima(ix, iy, energy, feasible, (ye.size - 1, xe.size - 1))
    any_ok = bool(np.isfinite(ok).any())
    shown = np.where(np.isnan(ok), every, ok)
    lo, hi, clipped = colour_range(shown)
    mesh = ax.pcolormesh(xe, ye, np.ma.masked_invalid(shown), cmap="viridis", shading="flat",
                         vmin=lo, vmax=hi)
    what = ("the cell's lowest among its feasible designs, hatched: among all" if any_ok
            else "the cell's lowest; no design is feasible")
    fig.colorbar(mesh, ax=ax, extend="max" if clipped else "neither",
                 label=f"electrical energy per stride [J]\n({what})")
    _hatch(ax, xe, ye, np.isnan(ok) & np.isfinite(every))
    handles = []
    if any_ok:
        region = _region_edges(np.isfinite(ok), xe, ye)
        ax.add_collection(LineCollection(region, colors="red", linewidths=1.5))
        best = result.best_feasible()
        if best is not None:
            handles += ax.plot(cols[axes[0]][best], cols[axes[1]][best], "*", color="red", ms=14, mec="white",
                               label="best feasible (lowest objective)")
        handles.append(Patch(facecolor="none", edgecolor="red", label="feasible region"))
    handles.append(Patch(facecolor="white", hatch="//", edgecolor="0.25",
                         label="no feasible design in the cell"))
    if np.isnan(every).any():
        handles.append(Patch(facecolor="white", edgecolor="0.6", label="no design in the cell"))
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=len(handles), fontsize=8,
              frameon=False)
    return (f"; colours clipped at {hi:.4g} J (90th percentile of the cells; brighter cells are higher)"
            if clipped else "")


def plot_landscape(result: SweepResult, path: Path, *, plot: Sequence[str] | None = None) -> Path:
    """PNG of the electrical energy per stride over two parameters (cells: the grid's values, or bins of a
    Latin hypercube); each cell shows its lowest energy among feasible designs, or among all designs when it
    has no feasible one (then hatched); the feasible region is outlined in red, the best feasible design
    starred. With more swept parameters, "lowest" is over the others. The axes end at the swept bounds; the
    colours span the lowest cell to the 90th percentile of the cells, the clipping stated on the figure. A
    sweep without a feasible design says so in its title."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(result.spec.problem.space.names)
    axes = list(plot) if plot else names[:2]
    for a in axes:
        if a not in names:
            raise OptimiseError(f"--plot {a!r} is not a swept parameter; swept: {names}")
    if len(axes) != min(2, len(names)) or len(set(axes)) != len(axes):
        raise OptimiseError(f"--plot needs {min(2, len(names))} different swept parameters, got {axes}")
    cols, units = result.columns, column_units(result.spec)
    energy = np.where(np.isfinite(cols["electrical_energy"]), cols["electrical_energy"], np.nan)
    feasible = cols["feasible"]
    n_ok = int(np.count_nonzero(feasible))
    p = result.spec.problem
    fig, ax = plt.subplots(figsize=(7.5, 5.8), dpi=120)
    title = f"{p.joint} {p.space.config.value}, {p.space.motor}: electrical energy per stride [J]"
    if n_ok == 0:
        title += " (NO FEASIBLE DESIGN)"
    note = ""
    if len(axes) == 1:
        x = cols[axes[0]]
        order = np.argsort(x)
        ax.plot(x[order], energy[order], color="0.6", lw=1, label="all designs")
        if n_ok:
            ax.plot(np.where(feasible, x, np.nan)[order], np.where(feasible, energy, np.nan)[order], "o-",
                    color="tab:green", ms=3, label="feasible")
        ax.set_ylabel("electrical energy per stride [J]")
        ax.set_xlim(x.min(), x.max())
        ax.set_title(title, fontsize=10)
        ax.legend(fontsize=8)
    else:
        note = _landscape_2d(ax, fig, result, axes, energy)
        extra = f"; lowest over {', '.join(n for n in names if n not in axes)}" if len(names) > 2 else ""
        ax.set_title(title + extra, fontsize=9)
        ax.set_ylabel(f"{axes[1]} [{units[axes[1]]}]")
    ax.set_xlabel(f"{axes[0]} [{units[axes[0]]}]")
    relax = relax_text(p.relax, times="×")
    fig.text(0.01, 0.01, f"{result.size} designs ({result.spec.method}), {n_ok} feasible under the "
             f"{p.limits!r} limits" + (f" ({relax})" if relax else "") + note, fontsize=7)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())
