"""Watching a policy: frames from ``render_mode="rgb_array"``, made into a small GIF for a notebook.

PyBullet renders headless with its TinyRenderer (320 x 240). MuJoCo needs an OpenGL backend, e.g.
``MUJOCO_GL=egl`` in Colab.
"""

from __future__ import annotations

import io
from typing import Any

import numpy as np

from ddpg_lib.envs import make_env


def rollout_frames(policy: Any, env_id: str, seed: int = 0, max_steps: int = 1000,
                   every: int = 4) -> tuple[list[np.ndarray], float]:
    """Run one noiseless episode of ``policy.act(obs, explore=False)``; keep every ``every``-th frame.

    Returns the frames and the episode return.
    """
    env = make_env(env_id, seed=seed, render_mode="rgb_array")
    obs, _ = env.reset(seed=seed)
    frames, total = [], 0.0
    try:
        for t in range(max_steps):
            if t % every == 0:
                frames.append(np.asarray(env.render()))
            obs, reward, terminated, truncated, _ = env.step(policy.act(obs, explore=False))
            total += float(reward)
            if terminated or truncated:
                frames.append(np.asarray(env.render()))
                break
    finally:
        env.close()
    return frames, total


def is_blank(frame: np.ndarray) -> bool:
    """True for a frame of (nearly) one colour, as a failed headless render gives."""
    return float(np.asarray(frame, dtype=np.float32).std()) < 1.0


def frames_to_gif(frames: list[np.ndarray], fps: int = 15, scale: float = 0.75) -> bytes:
    """An animated GIF (bytes) of ``frames``, shrunk by ``scale`` to keep notebooks small."""
    from PIL import Image

    if not frames:
        raise ValueError("frames is empty")
    images = []
    for frame in frames:
        img = Image.fromarray(np.asarray(frame, dtype=np.uint8))
        if scale != 1.0:
            img = img.resize((int(img.width * scale), int(img.height * scale)))
        images.append(img.convert("P", palette=Image.Palette.ADAPTIVE, colors=64))
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return buf.getvalue()
