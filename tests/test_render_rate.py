"""Animations play at a steady rate: every frame lasts as long, even where the robot stands still."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from ddpg_lib.lessons.render import frame_duration_ms, frames_to_gif, rollout_frames, stamp_steps


def _durations(gif: bytes) -> list[int]:
    image, durations = Image.open(io.BytesIO(gif)), []
    for k in range(image.n_frames):
        image.seek(k)
        durations.append(image.info["duration"])
    return durations


def test_frame_duration_is_a_whole_number_of_hundredths():
    assert frame_duration_ms(15) == 70 and frame_duration_ms(12) == 80 and frame_duration_ms(100) == 20
    with pytest.raises(ValueError, match="fps"):
        frame_duration_ms(0)


def test_a_still_robot_plays_at_a_steady_rate_once_its_frames_are_stamped():
    still = [np.full((60, 80, 3), 180, np.uint8) for _ in range(10)]
    assert _durations(frames_to_gif(still, fps=15, scale=1.0)) == [700]  # merged: one frame, a 0.7 s freeze
    stamped = stamp_steps(still, every=8)
    assert _durations(frames_to_gif(stamped, fps=15, scale=1.0)) == [70] * 10
    assert not np.array_equal(stamped[0], stamped[1]) and np.array_equal(still[0], still[1])


def test_rollouts_end_with_the_final_frame():
    class Still:
        def act(self, obs, explore=False):
            return np.zeros(1, np.float32)

    frames, _ = rollout_frames(Still(), "InvertedPendulumBulletEnv-v0", max_steps=6, every=4)
    assert len(frames) == 3  # steps 0 and 4, then the state after the sixth step
