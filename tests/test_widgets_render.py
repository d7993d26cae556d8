"""Widgets redraw in place and fall back to a static PNG; rendering gives non-blank frames and a GIF."""

from __future__ import annotations

import base64

import numpy as np
import pytest

from ddpg_lib.lessons.render import frames_to_gif, is_blank, rollout_frames
from ddpg_lib.lessons.widgets import (
    alpha_widget,
    beta_widget,
    figure_png,
    is_weights,
    sampling_probabilities,
)


@pytest.mark.parametrize("make", [lambda: alpha_widget(np.arange(1.0, 11.0)),
                                  lambda: beta_widget(np.arange(1.0, 11.0))])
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


@pytest.mark.parametrize("alpha", [-2.0, 10.5, float("nan")])
def test_a_slider_picture_of_an_alpha_out_of_range_is_refused_naming_alpha(alpha):
    plot = alpha_widget(np.arange(1.0, 11.0))
    with pytest.raises(ValueError, match=r"alpha must be"):
        figure_png(plot.draw, alpha=alpha)
    with pytest.raises(ValueError, match=r"alpha must be"):
        sampling_probabilities(np.arange(3.0), alpha)


@pytest.mark.parametrize("beta", [-0.5, 1.5, float("inf")])
def test_importance_weights_refuse_a_beta_outside_0_1(beta):
    with pytest.raises(ValueError, match=r"beta must be"):
        is_weights(np.full(4, 0.25), beta)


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
    from ddpg_lib.lessons.render import animate

    animation, total = animate(ConstantPolicy(), "InvertedPendulumBulletEnv-v0", max_steps=20, every=5)
    assert animation is not None and animation.data[:6] == b"GIF89a" and total > 0

    class Broken:
        def act(self, obs, explore=False):
            raise RuntimeError("no OpenGL context")

    animation, total = animate(Broken(), "InvertedPendulumBulletEnv-v0", max_steps=5)
    assert animation is None and total is None
    assert "cannot render InvertedPendulumBulletEnv-v0" in capsys.readouterr().out


def test_frames_at_a_requested_size_and_side_by_side_with_labels():
    """``size`` sets PyBullet's render size; ``side_by_side`` joins episodes of different lengths, the
    shorter holding its last frame, and ``animate_side_by_side`` makes one GIF of them."""
    from PIL import Image

    from ddpg_lib.lessons.render import animate_side_by_side, side_by_side

    frames, _ = rollout_frames(ConstantPolicy(), "InvertedPendulumBulletEnv-v0", max_steps=6, every=2,
                               size=(160, 120), camera_distance=2.0)
    assert frames[0].shape == (120, 160, 3) and not is_blank(frames[0])
    short = [np.full((4, 5, 3), 200, np.uint8)]
    long = [np.full((4, 6, 3), k * 10, np.uint8) for k in range(3)]
    combined = side_by_side([short, long], ["", ""])
    assert len(combined) == 3 and combined[0].shape == (4, 11, 3)
    for k, frame in enumerate(combined):
        np.testing.assert_array_equal(frame[:, 5:], long[k])  # no label text fits in 4 pixels: untouched
        np.testing.assert_array_equal(frame[:, :5], short[0])  # the ended episode holds its last frame
    gif, returns = animate_side_by_side([ConstantPolicy(), ConstantPolicy()], ["a", "b"],
                                        "InvertedPendulumBulletEnv-v0", max_steps=6, every=3, size=(160, 120))
    assert gif is not None and len(returns) == 2 and returns[0] == returns[1] > 0
    import io

    assert Image.open(io.BytesIO(gif.data)).size == (320, 120)


def test_plot_seeds_marks_each_seed_at_its_maximum():
    import matplotlib

    matplotlib.use("Agg")
    from ddpg_lib.experiments.plotting import plot_seeds
    from ddpg_lib.run.results import RunResult

    runs = []
    for seed, means in enumerate(([1.0, 5.0, 2.0], [1.0, 2.0, 3.0])):
        run = RunResult(config={"seed": seed})
        for k, m in enumerate(means):
            run.add_evaluation(1000 * (k + 1), np.array([m]))
        runs.append(run)
    fig = plot_seeds({"panel": {"group": runs}})
    stars = [tuple(line.get_xydata()[0]) for line in fig.axes[0].lines if line.get_marker() == "*"]
    assert stars == [(2000.0, 5.0), (3000.0, 3.0)]
    assert "mean 4)" in fig.axes[0].get_legend().get_texts()[0].get_text()  # mean of the maxima, (5 + 3) / 2


FOLLOW_CHECK = """
import mujoco, numpy as np
from ddpg_lib.lessons.render import set_view
from ddpg_lib.run.envs import make_env

def robot_pixels(follow):
    env = make_env("Hopper-v5", seed=0, render_mode="rgb_array")
    if follow:
        set_view(env)
    env.reset(seed=0)
    env.unwrapped.data.qpos[0] += 3.0  # the hopper 3 m further on
    mujoco.mj_forward(env.unwrapped.model, env.unwrapped.data)
    frame = np.asarray(env.render()).astype(int)
    env.close()
    return int(((frame[..., 0] > 150) & (frame[..., 1] < 120) & (frame[..., 2] < 90)).sum())  # its orange

print(robot_pixels(False), robot_pixels(True))
"""


def test_the_mujoco_camera_follows_the_hopper():
    """gymnasium renders Hopper-v5 with a free camera, so a hopper that moves 3 m leaves the picture;
    ``set_view`` makes the camera track its torso, and the robot stays in the frame."""
    import os
    import subprocess
    import sys

    pytest.importorskip("mujoco")
    result = subprocess.run([sys.executable, "-c", FOLLOW_CHECK], capture_output=True, text=True, timeout=300,
                            env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")})
    if result.returncode != 0:
        pytest.skip(f"MuJoCo cannot render headless here: {result.stderr.strip().splitlines()[-1:]}")
    free, followed = map(int, result.stdout.split())
    assert free < 50 < 300 < followed  # gone from the free camera's frame, in the tracking camera's
