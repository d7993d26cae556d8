"""Sliders read out every value they can take distinctly, and get a track wide enough to aim with."""

from __future__ import annotations

import pytest

from ddpg_lib.lessons.widgets import SLIDER_WIDTH, SliderPlot, alpha_widget, readout_format


@pytest.mark.parametrize("values, expected", [((0.0, 1.0, 0.05, 0.6), ".2f"), ((0.0, 0.999, 0.01, 0.4), ".3f"),
                                              ((0, 10, 1, 3), ".2f"), ((0.0, 1.0, 1e-7, 0.5), ".6f")])
def test_readout_format_writes_each_value_exactly(values, expected):
    assert readout_format(*values) == expected


def test_lesson_01_descent_slider_tops_out_below_one():
    """Lesson 01's fraction slider ends at 0.999: its readout must not say 1.00."""
    plot = SliderPlot(lambda fig, fraction: fig.subplots(), {"fraction": (0.0, 0.999, 0.01, 0.4)})
    slider = plot.sliders["fraction"]
    assert format(slider.max, slider.readout_format) == "0.999"
    assert format(slider.value, slider.readout_format) == "0.400"


def test_sliders_are_wide_and_show_their_names_in_full():
    slider = alpha_widget([1.0, 2.0, 3.0]).sliders["alpha"]
    assert slider.layout.width == SLIDER_WIDTH
    assert slider.style.description_width == "initial"
    assert slider.readout_format == ".2f"
