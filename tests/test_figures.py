"""Figures save reproducibly: the same drawing gives the same bytes (SVG and PNG), so a rebuild of the
committed figures from unchanged run files leaves the git tree clean; long legend labels stay in
their panel."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import pytest

from ddpg_lib.experiments import write_outputs
from ddpg_lib.experiments.plotting import LEGEND_WIDTH, ReproducibleFigure, plot_groups, plot_run, plot_seeds
from ddpg_lib.run.results import RunResult

RUNS = Path(__file__).resolve().parent.parent / "results" / "runs"
PENDULUM_DDPG = [RUNS / f"InvertedPendulumBulletEnv-v0__ddpg__seed{seed}.json" for seed in (0, 1, 2)]


def _panels() -> dict[str, dict[str, list[RunResult]]]:
    runs = [RunResult.load(path) for path in PENDULUM_DDPG]
    long_label = "critic_decay_biases=True, eval_repeat_starts=True, final_init=torch, per_skip_newest=True"
    return {"left": {"DDPG": runs, long_label: runs[:2]}, "right": {"DDPG": runs[1:]}}


def _saved_twice(make_figure, tmp_path: Path, ext: str) -> tuple[bytes, bytes]:
    """The bytes of two figures built alike by ``make_figure`` and saved as ``ext``."""
    contents = []
    for k in range(2):
        fig = make_figure()
        path = tmp_path / f"figure{k}.{ext}"
        fig.savefig(path, dpi=60, bbox_inches="tight")
        plt.close(fig)
        contents.append(path.read_bytes())
    return contents[0], contents[1]


@pytest.mark.parametrize("ext", ["svg", "png"])
@pytest.mark.parametrize("plot", ["groups", "seeds", "run"])
def test_the_same_figure_saves_to_the_same_bytes(tmp_path, ext, plot):
    make = {"groups": lambda: plot_groups(_panels(), title="t"), "seeds": lambda: plot_seeds(_panels(), title="t"),
            "run": lambda: plot_run(RunResult.load(PENDULUM_DDPG[0]))}[plot]
    first, second = _saved_twice(make, tmp_path, ext)
    assert first == second
    if ext == "svg":
        assert b"<dc:date>" not in first


def test_explicit_metadata_still_wins(tmp_path):
    fig = plt.figure(FigureClass=ReproducibleFigure)
    fig.savefig(tmp_path / "f.svg", metadata={"Date": "2020-01-01"})
    plt.close(fig)
    assert b"<dc:date>2020-01-01</dc:date>" in (tmp_path / "f.svg").read_bytes()


def test_a_rebuilt_report_is_byte_identical(tmp_path):
    """``report`` over unchanged run files twice: every figure and table file the same."""
    (tmp_path / "runs").mkdir()
    for path in PENDULUM_DDPG:
        (tmp_path / "runs" / path.name).write_bytes(path.read_bytes())
    folder = write_outputs("table1", tmp_path, verbose=False)
    first = {f.name: f.read_bytes() for f in folder.iterdir()}
    write_outputs("table1", tmp_path, verbose=False)
    assert {"figure.png", "figure.svg", "table.md", "table.csv"} <= set(first)
    assert {f.name: f.read_bytes() for f in folder.iterdir()} == first


def test_long_legend_labels_are_wrapped_below_the_panel():
    fig = plot_groups(_panels())
    legend = fig.axes[0].get_legend()
    texts = [t.get_text() for t in legend.get_texts()]
    plt.close(fig)
    assert len(texts) == 2 and "\n" in texts[1]
    assert all(len(line) <= LEGEND_WIDTH for text in texts for line in text.splitlines())
    assert legend.get_bbox_to_anchor().y0 < fig.axes[0].get_window_extent().y0  # under the axes


def test_many_legend_entries_grow_the_figure_not_shrink_the_axes():
    runs = [RunResult.load(path) for path in PENDULUM_DDPG]
    few = plot_groups({"p": {"a": runs}})
    many = plot_groups({"p": {f"setting {k}, " * 8: runs for k in range(10)}})
    heights = [fig.axes[0].get_position().height * fig.get_figheight() for fig in (few, many)]
    grown = many.get_figheight() > few.get_figheight()
    plt.close(few)
    plt.close(many)
    assert grown and heights[1] > 0.8 * heights[0]  # the axes keep their height, whatever the legend below
