"""Watching a policy: frames from ``render_mode="rgb_array"``, made into a small GIF for a notebook.

PyBullet renders headless with its TinyRenderer (320 x 240). MuJoCo needs an OpenGL backend, e.g.
``MUJOCO_GL=egl`` (``ddpg_lib.bootstrap.prepare_notebook`` sets it in Colab). :func:`animate` is
what the lessons call: where a machine cannot render headless it says why instead of failing, so
the rest of a lesson still runs.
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


def animate(policy: Any, env_id: str, seed: int = 0, max_steps: int = 1000, every: int = 4, fps: int = 15,
            scale: float = 0.75) -> tuple[Any, float | None]:
    """One noiseless episode as an animated GIF (an IPython ``Image``) and its return.

    Returns ``(None, return or None)`` with a printed reason where rendering fails or gives blank
    frames (no OpenGL backend for MuJoCo: set ``MUJOCO_GL=egl`` or ``osmesa`` before the first import).
    """
    from IPython.display import Image

    try:
        frames, episode_return = rollout_frames(policy, env_id, seed=seed, max_steps=max_steps, every=every)
    except Exception as err:  # the renderer's own errors differ by backend
        print(f"cannot render {env_id} on this machine ({type(err).__name__}: {err}); "
              "MuJoCo needs MUJOCO_GL=egl or MUJOCO_GL=osmesa set before it is first imported")
        return None, None
    if not frames or any(is_blank(f) for f in frames):
        print(f"rendering {env_id} gave blank frames on this machine: no animation")
        return None, episode_return
    return Image(data=frames_to_gif(frames, fps=fps, scale=scale), format="gif"), episode_return
