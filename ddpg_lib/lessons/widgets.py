"""Sliders whose plot updates in place, in JupyterLab, classic Jupyter and Colab, with a static fallback.

Used in ``notebooks/01_sum_tree`` (alpha and beta) and ``notebooks/04_beta_schedules`` (the estimates).

Each widget draws with matplotlib into a PNG and puts the bytes into an ``ipywidgets.Image``, so a
slider move replaces one picture: no figure stacks up (as ``interact`` has done in Colab) and no
``Output`` widget can stay blank. The widget is displayed together with a plain PNG of the default
values in the same output, so a viewer that cannot run widgets (GitHub, nbviewer, a CI run) shows
that picture instead.
"""

from __future__ import annotations

import base64
import io
from collections.abc import Callable
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import ArrayLike

from ddpg_lib.core.replay import is_weights, sampling_probabilities  # the PER formulas; widgets plot them
from ddpg_lib.core.validation import finite_array, number


def figure_png(draw: Callable[..., None], figsize: tuple[float, float] = (7.0, 3.4), **values: Any) -> bytes:
    """Call ``draw(fig, **values)`` on a fresh figure and return it as PNG bytes."""
    fig = plt.figure(figsize=figsize)
    try:
        draw(fig, **values)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
        return buf.getvalue()
    finally:
        plt.close(fig)


SLIDER_WIDTH = "440px"  # name, readout and a track of about 300 px (the default track is about 120 px)


def readout_format(*values: float, least: int = 2, most: int = 6) -> str:
    """The ``readout_format`` that writes each of ``values`` (a slider's ends, step and default) exactly,
    with ``least`` to ``most`` decimals: ``.2f`` for 0 to 1 by 0.05, ``.3f`` where the top is 0.999 (which
    ``.2f`` would show as 1.00)."""
    for digits in range(least, most + 1):
        if all(abs(round(v, digits) - v) <= 1e-9 * max(1.0, abs(v)) for v in values):
            return f".{digits}f"
    return f".{most}f"


def float_slider(name: str, low: float, high: float, step: float, default: float) -> Any:
    """An ``ipywidgets.FloatSlider`` named ``name`` that updates on release, :data:`SLIDER_WIDTH` wide,
    its name in full and its readout with the digits that tell its values apart."""
    import ipywidgets as widgets

    check_slider(name, low, high, step, default)
    return widgets.FloatSlider(value=default, min=low, max=high, step=step, description=name,
                               continuous_update=False, readout_format=readout_format(low, high, step, default),
                               layout=widgets.Layout(width=SLIDER_WIDTH), style={"description_width": "initial"})


def check_slider(name: str, low: float, high: float, step: float, default: float) -> None:
    """``ValueError`` naming the slider unless its ends, step and default are finite numbers with
    ``low < high``, ``0 < step <= high - low`` and ``low <= default <= high``."""
    low, high, step, default = (number(f"slider {name!r}: {part}", value) for part, value in
                                (("min", low), ("max", high), ("step", step), ("default", default)))
    if not low < high:
        raise ValueError(f"slider {name!r}: min must be below max, got min={low}, max={high}")
    if not 0 < step <= high - low:
        raise ValueError(f"slider {name!r}: step must be in (0, max - min], got {step}")
    if not low <= default <= high:
        raise ValueError(f"slider {name!r}: default must be in [min, max] = [{low}, {high}], got {default}")


def _td_errors(values: ArrayLike) -> np.ndarray:
    """``values`` as |delta|, largest first, if they are at least one finite number, else ``ValueError``."""
    td = finite_array("td_errors", values)
    if td.size == 0:
        raise ValueError("td_errors must hold at least one TD error, got none")
    return np.sort(np.abs(td))[::-1]


class SliderPlot:
    """Float sliders plus one picture redrawn from them. ``sliders``: name -> (min, max, step, default)."""

    def __init__(self, draw: Callable[..., None], sliders: dict[str, tuple[float, float, float, float]],
                 figsize: tuple[float, float] = (7.0, 3.4)) -> None:
        import ipywidgets as widgets

        self.draw, self.figsize = draw, figsize
        self.sliders = {name: float_slider(name, *spec) for name, spec in sliders.items()}
        self.image = widgets.Image(format="png", value=self.render())
        for slider in self.sliders.values():
            slider.observe(lambda _change: self.refresh(), names="value")
        row = widgets.HBox(list(self.sliders.values()), layout=widgets.Layout(flex_flow="row wrap"))
        self.widget = widgets.VBox([row, self.image])

    def values(self) -> dict[str, float]:
        """The sliders' values; ``ValueError`` naming one set to NaN or infinity (a slider clamps to its
        range, but not NaN)."""
        values = {name: float(s.value) for name, s in self.sliders.items()}
        for name, value in values.items():
            if not np.isfinite(value):
                raise ValueError(f"slider {name!r} must hold a finite number, got {value}")
        return values

    def render(self) -> bytes:
        return figure_png(self.draw, self.figsize, **self.values())

    def refresh(self) -> None:
        self.image.value = self.render()

    def _repr_mimebundle_(self, **kwargs: Any) -> dict[str, Any]:
        # The widget view written out, as ipywidgets 8's own _repr_mimebundle_ does; ipywidgets 7.7
        # (Colab's) has no such method, and both front ends read this bundle.
        view = {"version_major": 2, "version_minor": 0, "model_id": self.widget.model_id}
        return {"application/vnd.jupyter.widget-view+json": view,
                "image/png": base64.b64encode(self.image.value).decode(),
                "text/plain": "(interactive plot: sliders " + ", ".join(self.sliders) + ")"}


def alpha_widget(td_errors: ArrayLike) -> SliderPlot:
    """How alpha flattens (0: uniform) or sharpens (1: proportional) the sampling distribution."""
    td = _td_errors(td_errors)

    def draw(fig: plt.Figure, alpha: float) -> None:
        ax = fig.subplots()
        probs = sampling_probabilities(td, alpha)
        ax.bar(np.arange(td.size), probs, color="tab:blue")
        ax.axhline(1 / td.size, color="k", ls="--", lw=1, label="uniform 1/N")
        ax.set(xlabel="transition, sorted by |δ|", ylabel="P(i)", title=f"sampling probabilities, α = {alpha:.2f}")
        ax.legend()

    return SliderPlot(draw, {"alpha": (0.0, 1.0, 0.05, 0.6)})


def beta_widget(td_errors: ArrayLike, alpha: float = 0.6) -> SliderPlot:
    """How beta sets the importance-sampling weights that undo the bias of prioritised sampling."""
    td, alpha = _td_errors(td_errors), number("alpha", alpha, ge=0.0, le=10.0)
    probs = sampling_probabilities(td, alpha)

    def draw(fig: plt.Figure, beta: float) -> None:
        ax = fig.subplots()
        ax.bar(np.arange(td.size), is_weights(probs, beta), color="tab:orange")
        ax.set(xlabel="transition, sorted by |δ|", ylabel="w_i", ylim=(0, 1.05),
               title=f"IS weights, α = {alpha:.2f}, β = {beta:.2f}  (β = 0: all ones)")

    return SliderPlot(draw, {"beta": (0.0, 1.0, 0.05, 0.4)})

