"""The example figures say what they show: an empty Pareto front says so in words (no "distance nan"), a
sweep landscape's axes stay inside the swept bounds, its colour scale is clipped (and says so) when a few
cells are far above the rest, and its colour bar never claims feasible designs when there are none."""

from __future__ import annotations

import numpy as np
import pytest

from mjleg.optimise.objective import make_problem
from mjleg.optimise.pareto import ParetoResult, ParetoSettings, plot_front
from mjleg.optimise.sweep_report import _cells, colour_range


def _empty_front() -> ParetoResult:
    problem = make_problem("knee", "lps")
    d = len(problem.space.names)
    return ParetoResult(problem=problem, settings=ParetoSettings(population=4, generations=1),
                        x=np.zeros((0, d)), objectives=np.zeros((0, 2)), metrics={},
                        archive_x=np.zeros((4, d)),
                        archive_objectives=np.ones((4, 2)), archive_feasible=np.zeros(4, dtype=bool),
                        generations=1, resumed_from=0, wall_time_s=0.0)


def test_an_empty_front_says_so_in_words(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    texts: list[str] = []
    real_savefig = plt.Figure.savefig

    def spy(fig, *args, **kwargs):
        for ax in fig.axes:
            texts.extend(t.get_text() for t in ax.texts)
            legend = ax.get_legend()
            if legend is not None:
                texts.extend(t.get_text() for t in legend.get_texts())
        return real_savefig(fig, *args, **kwargs)

    monkeypatch.setattr(plt.Figure, "savefig", spy)
    optimum = {"electrical_energy": 1.0, "peak_electrical_power": 80.0, "energy_weight": 1.0,
               "power_weight": 0.01}
    path = plot_front(_empty_front(), tmp_path / "front.png", optimum=optimum)
    assert path.stat().st_size > 0
    joined = " | ".join(texts)
    assert "EMPTY FRONT" in joined and "no feasible design" in joined
    assert "nan" not in joined.lower()


def test_grid_cells_end_at_the_swept_bounds():
    values = np.repeat(np.linspace(100.0, 3000.0, 16), 3)
    idx, edges = _cells(values, 10, grid=True)
    assert edges[0] == pytest.approx(100.0) and edges[-1] == pytest.approx(3000.0)
    assert edges.size == 17 and idx.max() == 15


ONE_HIGH_COLUMN = np.r_[50.0 + np.arange(92) * 0.1, np.full(8, 900.0)]


@pytest.mark.parametrize("cells, clipped", [(ONE_HIGH_COLUMN, True), (np.linspace(40.0, 60.0, 100), False)])
def test_colour_scale_is_not_dominated_by_a_few_cells(cells, clipped):
    lo, hi, was_clipped = colour_range(cells.reshape(10, 10))
    assert lo == pytest.approx(cells.min())
    assert was_clipped is clipped
    assert hi < 100.0 if clipped else hi > 50.0


def test_hatching_covers_exactly_the_cells_without_a_feasible_design():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mjleg.optimise.sweep_report import _hatch

    fig, ax = plt.subplots()
    cells = np.zeros((4, 5), dtype=bool)
    cells[0, 0] = cells[2, 3] = cells[3, 4] = True
    _hatch(ax, np.arange(6.0), np.arange(5.0), cells)
    (collection,) = ax.collections
    assert len(collection.get_paths()) == 3
    plt.close(fig)
