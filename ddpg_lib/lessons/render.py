"""Watching a policy: frames from ``render_mode="rgb_array"``, made into a small GIF for a notebook.

PyBullet renders headless with its TinyRenderer (320 x 240 unless ``size`` asks for more; its camera
follows the robot's torso). MuJoCo needs an OpenGL backend, e.g. ``MUJOCO_GL=egl``
(``ddpg_lib.lessons.notebook_setup.prepare_notebook`` sets it in Colab). :func:`animate` and
:func:`animate_side_by_side` are what the lessons call: where a machine cannot render headless they
say why instead of failing, so the rest of a lesson still runs.
"""

from __future__ import annotations

import io
from typing import Any

import numpy as np

from ddpg_lib.run.envs import make_env


def set_view(env: Any, size: tuple[int, int] | None = None, camera_distance: float | None = None) -> None:
    """Before ``env``'s first frame: render at ``size = (width, height)`` pixels where given, the camera
    ``camera_distance`` metres from the robot where given (PyBullet's default is 3), and on MuJoCo a
    camera that follows the body its task's camera config names (gymnasium 1.x renders a free camera,
    so a hopper walks out of the picture). For PyBullet's and MuJoCo's renderers; another env keeps its
    own view."""
    base = env.unwrapped
    if hasattr(base, "_render_width") and size is not None:  # PyBullet's MJCFBaseBulletEnv
        base._render_width, base._render_height = size
        if camera_distance is not None:
            base._cam_dist = camera_distance
    renderer = getattr(base, "mujoco_renderer", None)
    if renderer is None:  # gymnasium's MujocoEnv creates its viewer at the first render
        return
    if size is not None:
        base.width, base.height = renderer.width, renderer.height = size
    config = dict(renderer.default_cam_config or {})
    if config.get("trackbodyid", 0) > 0:  # a body to follow (0 is the world)
        import mujoco

        renderer.default_cam_config = {**config, "type": mujoco.mjtCamera.mjCAMERA_TRACKING}
        renderer.camera_id = None  # with -1 every frame would reset the camera to a free one


def rollout_frames(policy: Any, env_id: str, seed: int = 0, max_steps: int = 1000, every: int = 4,
                   size: tuple[int, int] | None = None,
                   camera_distance: float | None = None) -> tuple[list[np.ndarray], float]:
    """Run one noiseless episode of ``policy.act(obs, explore=False)``; keep every ``every``-th frame
    (at ``size`` pixels, see :func:`set_view`) and the frame at the episode's end.

    Returns the frames and the episode return.
    """
    env = make_env(env_id, seed=seed, render_mode="rgb_array")
    set_view(env, size, camera_distance)
    obs, _ = env.reset(seed=seed)
    frames, total = [], 0.0
    try:
        for t in range(max_steps):
            if t % every == 0:
                frames.append(np.asarray(env.render()))
            obs, reward, terminated, truncated, _ = env.step(policy.act(obs, explore=False))
            total += float(reward)
            if terminated or truncated:
                break
        frames.append(np.asarray(env.render()))  # the end: termination, the time limit or max_steps
    finally:
        env.close()
    return frames, total


def is_blank(frame: np.ndarray) -> bool:
    """True for a frame of (nearly) one colour, as a failed headless render gives."""
    return float(np.asarray(frame, dtype=np.float32).std()) < 1.0


def frame_duration_ms(fps: int) -> int:
    """How long a GIF shows each frame at ``fps``: GIF stores hundredths of a second, so the nearest
    multiple of 10 ms (at least 20 ms, the shortest delay browsers honour)."""
    if fps <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    return 10 * max(2, round(100 / fps))


def frames_to_gif(frames: list[np.ndarray], fps: int = 15, scale: float = 0.75) -> bytes:
    """An animated GIF (bytes) of ``frames``, each shown for :func:`frame_duration_ms`, shrunk by
    ``scale`` to keep notebooks small. Identical consecutive frames are merged into one that lasts as
    long (Pillow does so): :func:`stamp_steps` keeps frames apart where a robot stands still."""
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
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=frame_duration_ms(fps),
                   loop=0)
    return buf.getvalue()


def stamp_steps(frames: list[np.ndarray], every: int) -> list[np.ndarray]:
    """``frames`` (one every ``every`` environment steps, the last at the episode's end) with their step
    written at the bottom left: ``step 0``, ``step 8``, ..., ``end``. A policy that stands still then
    still plays at a steady rate, its step counter running, instead of freezing on one merged frame."""
    from PIL import Image, ImageDraw

    stamped = []
    for k, frame in enumerate(frames):
        image = Image.fromarray(np.asarray(frame, dtype=np.uint8))
        text = "end" if k == len(frames) - 1 and k > 0 else f"step {k * every}"
        ImageDraw.Draw(image).text((8, image.height - 16), text, fill=(0, 0, 0))
        stamped.append(np.asarray(image))
    return stamped


def side_by_side(episodes: list[list[np.ndarray]], labels: list[str]) -> list[np.ndarray]:
    """Frames of several episodes next to each other, each labelled at its top left; an episode that
    ended early holds its last frame."""
    from PIL import Image, ImageDraw

    length = max(len(frames) for frames in episodes)
    combined = []
    for k in range(length):
        row = np.concatenate([frames[min(k, len(frames) - 1)] for frames in episodes], axis=1)
        image = Image.fromarray(np.asarray(row, dtype=np.uint8))
        draw, x = ImageDraw.Draw(image), 0
        for frames, label in zip(episodes, labels):
            ended = " (episode over)" if k >= len(frames) else ""
            draw.text((x + 8, 6), label + ended, fill=(0, 0, 0))
            x += frames[0].shape[1]
        combined.append(np.asarray(image))
    return combined


def _frames_or_reason(env_id: str, roll: Any) -> tuple[list[np.ndarray] | None, float | None]:
    """``roll()``'s frames and return, or ``(None, ...)`` with a printed reason where rendering fails."""
    try:
        frames, episode_return = roll()
    except Exception as err:  # the renderer's own errors differ by backend
        print(f"cannot render {env_id} on this machine ({type(err).__name__}: {err}); "
              "MuJoCo needs MUJOCO_GL=egl or MUJOCO_GL=osmesa set before it is first imported")
        return None, None
    if not frames or any(is_blank(f) for f in frames):
        print(f"rendering {env_id} gave blank frames on this machine: no animation")
        return None, episode_return
    return frames, episode_return


def animate_side_by_side(policies: list[Any], labels: list[str], env_id: str, seed: int = 0,
                         max_steps: int = 1000, every: int = 4, fps: int = 15,
                         size: tuple[int, int] = (480, 360),
                         camera_distance: float | None = 2.0) -> tuple[Any, list[float | None]]:
    """One noiseless episode of each policy from the same start, as one GIF with the episodes side by
    side at ``size`` pixels each (the camera follows each robot); and the episodes' returns."""
    from IPython.display import Image

    episodes, returns = [], []
    for policy in policies:
        frames, episode_return = _frames_or_reason(env_id, lambda p=policy: rollout_frames(
            p, env_id, seed=seed, max_steps=max_steps, every=every, size=size, camera_distance=camera_distance))
        if frames is None:
            return None, returns + [episode_return]
        episodes.append(frames)
        returns.append(episode_return)
    combined = stamp_steps(side_by_side(episodes, labels), every)
    return Image(data=frames_to_gif(combined, fps=fps, scale=1.0), format="gif"), returns


def animate(policy: Any, env_id: str, seed: int = 0, max_steps: int = 1000, every: int = 4, fps: int = 15,
            scale: float = 0.75) -> tuple[Any, float | None]:
    """One noiseless episode as an animated GIF (an IPython ``Image``) and its return.

    Returns ``(None, return or None)`` with a printed reason where rendering fails or gives blank
    frames (no OpenGL backend for MuJoCo: set ``MUJOCO_GL=egl`` or ``osmesa`` before the first import).
    """
    from IPython.display import Image

    frames, episode_return = _frames_or_reason(env_id, lambda: rollout_frames(
        policy, env_id, seed=seed, max_steps=max_steps, every=every))
    if frames is None:
        return None, episode_return
    return Image(data=frames_to_gif(stamp_steps(frames, every), fps=fps, scale=scale), format="gif"), episode_return
