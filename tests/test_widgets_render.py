"""Widgets redraw in place and fall back to a static PNG; rendering gives non-blank frames and a GIF."""

from __future__ import annotations

import base64

import numpy as np
import pytest

from ddpg_lib.render import frames_to_gif, is_blank, rollout_frames
from ddpg_lib.widgets import alpha_widget, beta_widget, is_weights, sampling_probabilities, schedule_widget


@pytest.mark.parametrize("make", [lambda: alpha_widget(np.arange(1.0, 11.0)),
                                  lambda: beta_widget(np.arange(1.0, 11.0)), lambda: schedule_widget(1000)])
def test_slider_redraws_one_image_in_place(make):
    plot = make()
    before = plot.image.value
    assert before[:4] == b"\x89PNG"
    slider = next(iter(plot.sliders.values()))
    slider.value = 0.95
    assert plot.image.value != before  # the same Image widget got a new picture
    assert len(plot.widget.children) == 2
    bundle = plot._repr_mimebundle_()
    assert "application/vnd.jupyter.widget-view+json" in bundle
    assert base64.b64decode(bundle["image/png"]) == plot.image.value  # static fallback = current picture


def test_probability_and_weight_formulas():
    td = np.array([0.0, 1.0, 3.0])
    np.testing.assert_allclose(sampling_probabilities(td, 0.0), [1 / 3] * 3)
    p = sampling_probabilities(td, 1.0)
    np.testing.assert_allclose(p, (td + 1e-6) / (td + 1e-6).sum())
    np.testing.assert_allclose(is_weights(p, 0.0), 1.0)
    w = is_weights(p, 1.0)
    np.testing.assert_allclose(w, p.min() / p)  # (N P)^-1 normalised by its max


class ConstantPolicy:
    def act(self, obs, explore=False):
        return np.zeros(1, np.float32)


def test_pybullet_frames_are_not_blank_and_make_a_gif():
    frames, total = rollout_frames(ConstantPolicy(), "InvertedPendulumBulletEnv-v0", max_steps=20, every=5)
    assert len(frames) >= 2 and frames[0].shape == (240, 320, 3)
    assert not any(is_blank(f) for f in frames)
    assert is_blank(np.zeros((10, 10, 3)))
    gif = frames_to_gif(frames)
    assert gif[:6] in (b"GIF89a", b"GIF87a") and len(gif) < 500_000
    assert total > 0


def test_animate_gives_a_gif_or_says_why_not(capsys):
    from ddpg_lib.render import animate

    animation, total = animate(ConstantPolicy(), "InvertedPendulumBulletEnv-v0", max_steps=20, every=5)
    assert animation is not None and animation.data[:6] == b"GIF89a" and total > 0

    class Broken:
        def act(self, obs, explore=False):
            raise RuntimeError("no OpenGL context")

    animation, total = animate(Broken(), "InvertedPendulumBulletEnv-v0", max_steps=5)
    assert animation is None and total is None
    assert "cannot render InvertedPendulumBulletEnv-v0" in capsys.readouterr().out
