"""Deterministic episodes of a `Policy` on its task, their returns with a confidence interval, and
a video of the first one.

`episodes` runs N episodes from fresh resets in one jitted, vmapped scan: the trainer's own
evaluation (`symrl.train.rollout.eval_episodes`), with every episode's return and length kept and
the states of episode 0 recorded for the video. A non-finite state ends its episode, as in training.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import jax
import numpy as np

VIDEO_SUFFIXES = (".gif", ".mp4", ".png")
VIDEO_NEEDS = {".gif": (("PIL",), "Pillow"), ".png": (("PIL",), "Pillow"),
               ".mp4": (("imageio.v3", "imageio_ffmpeg"), "imageio imageio-ffmpeg")}
"""Per video suffix: the modules that write it, and what to ``pip install`` for them."""
VIDEO_SIZE = {".gif": (240, 180), ".mp4": (480, 360), ".png": (480, 360)}
"""Default frame size (width, height) per video suffix: a GIF stores every pixel of every frame."""
GIF_MAX_FPS = 25.0
"""A GIF plays at most this many frames per second (`gif_frames`): viewers play shorter frame
durations than 20 ms slower, not faster, and each frame costs a README page its bytes."""
STRIP_FRAMES = 4
"""Frames a .png "video" shows side by side: evenly spaced from the reset to the episode's end."""
STRIP_GAP = 4
"""White pixels between the frames of a .png strip."""


@dataclasses.dataclass(frozen=True)
class Episodes:
    """What `episodes` returns: per episode, its return and length (control steps); `frames_state`:
    the states of episode 0 at its reset and after each of its steps, as the env's `render_frames`
    takes them (host arrays with a leading time axis)."""

    returns: np.ndarray
    lengths: np.ndarray
    frames_state: object
    dt: float
    """Control step [s] (the video's frame interval)."""

    def summary(self, seed: int = 0) -> dict:
        """Mean return with its bootstrap 95% interval (`symrl.stats.bootstrap_mean_ci`),
        standard deviation, and the episode lengths' mean."""
        from symrl.stats import bootstrap_mean_ci

        lo, hi = bootstrap_mean_ci(self.returns, seed=seed)
        return {"episodes": int(self.returns.size), "return_mean": float(np.mean(self.returns)),
                "return_std": float(np.std(self.returns)), "return_ci95": [float(lo), float(hi)],
                "length_mean": float(np.mean(self.lengths)), "returns": [float(r) for r in self.returns],
                "lengths": [int(n) for n in self.lengths]}


def episodes(policy, env, n: int, seed: int = 0, length: int | None = None) -> Episodes:
    """`n` deterministic episodes of `policy` on `env` from resets drawn with ``PRNGKey(seed)``,
    each at most `length` steps (default the env's episode length)."""
    from symrl.train.rollout import eval_episodes

    run = jax.jit(lambda key: eval_episodes(env, policy, key, n, int(length or env.episode_length), _recorder(env)))
    ret, steps, frames = jax.device_get(run(jax.random.PRNGKey(seed)))
    # episode 0's frames: its reset and each step up to and including the one that ended it
    end = int(steps[0]) + 1
    frames = jax.tree_util.tree_map(lambda x: np.asarray(x)[:end], frames)
    return Episodes(np.asarray(ret), np.asarray(steps).astype(np.int64), frames, float(env.dt))


def _recorder(env):
    """state -> what `render_frames` needs of env 0: the MJX data's qpos (and mocap poses), or the
    whole (small) simulator state of a pure-JAX env."""
    if hasattr(env, "mj_model"):
        return lambda s: {"qpos": s.pipeline_state.qpos[0], "mocap_pos": s.pipeline_state.mocap_pos[0],
                          "mocap_quat": s.pipeline_state.mocap_quat[0]}
    return lambda s: jax.tree_util.tree_map(lambda x: x[0], s.pipeline_state)


def strip_indices(n: int, k: int = STRIP_FRAMES) -> list[int]:
    """Which of `n` frames a .png strip shows: `k` evenly spaced, the first and the last included."""
    return sorted({round(i * (n - 1) / max(k - 1, 1)) for i in range(k)})


def gif_stride(fps: float, max_fps: float = GIF_MAX_FPS) -> int:
    """k: a GIF of frames recorded at `fps` keeps every k-th, the smallest stride that plays at most `max_fps`."""
    return max(1, math.ceil(fps / max_fps - 1e-6))


def gif_frames(n: int, fps: float, max_fps: float = GIF_MAX_FPS) -> tuple[list[int], int]:
    """Which of `n` frames recorded at `fps` a GIF keeps, and each kept frame's duration [ms]: every
    k-th frame from the first (`gif_stride`), each shown k / fps seconds rounded to the 10 ms a GIF
    can store (at least 20 ms), so that the GIF plays in real time. Frames already taken every k-th
    (at fps / k) are all kept, with the same duration."""
    k = gif_stride(fps, max_fps)
    return list(range(0, n, k)), max(20, int(100.0 * k / fps + 0.5 + 1e-6) * 10)  # half up, float-safe


def check_video_dependencies(path) -> None:
    """Raises ValueError (one line naming `path` and what to install) when the packages that write
    `path`'s format (`VIDEO_NEEDS`) do not import: before any simulation, as ``symrl eval`` checks."""
    import importlib

    modules, package = VIDEO_NEEDS[Path(path).suffix]
    for m in modules:
        try:
            importlib.import_module(m)
        except ImportError:
            raise ValueError(f"{path}: writing {Path(path).suffix} needs {package} (pip install {package})"
                             + ("; .gif needs nothing more" if Path(path).suffix == ".mp4" else "")) from None


def write_video(path, frames: list[np.ndarray], fps: float) -> Path:
    """Write RGB frames [H, W, 3] uint8 as an animated GIF (Pillow; at most `GIF_MAX_FPS`, in real
    time: `gif_frames`), an MP4 at `fps` (imageio with its ffmpeg plugin, ``pip install imageio
    imageio-ffmpeg``), or a PNG still: `STRIP_FRAMES` of them (`strip_indices`) side by side, for a
    page that shows a run in one image. Creates the missing folders of `path`.

    Raises:
        ValueError: another suffix, or a format whose packages are missing (one line saying what to
            install, `check_video_dependencies`).
    """
    path = Path(path)
    if path.suffix not in VIDEO_SUFFIXES:
        raise ValueError(f"{path}: the video must be .gif, .mp4 or .png")
    check_video_dependencies(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".png":
        from PIL import Image

        shown = [frames[i] for i in strip_indices(len(frames))]
        h, w = shown[0].shape[:2]
        strip = np.full((h, len(shown) * (w + STRIP_GAP) - STRIP_GAP, 3), 255, np.uint8)
        for j, f in enumerate(shown):
            strip[:, j * (w + STRIP_GAP):j * (w + STRIP_GAP) + w] = f
        Image.fromarray(strip).save(path)
        return path
    if path.suffix == ".gif":
        from PIL import Image

        keep, duration = gif_frames(len(frames), fps)
        images = [Image.fromarray(frames[i]) for i in keep]
        images[0].save(path, save_all=True, append_images=images[1:], duration=duration, loop=0)
        return path
    import imageio.v3 as iio

    iio.imwrite(path, np.stack(frames), fps=fps, codec="libx264")
    return path
