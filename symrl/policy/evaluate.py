"""Deterministic episodes of a `Policy` on its task, their returns with a confidence interval, and
a video of the first one.

`episodes` runs N episodes from fresh resets in one jitted, vmapped scan: the trainer's own
evaluation (`symrl.train.rollout.eval_episodes`), with every episode's return and length kept and
the states of episode 0 recorded for the video. A non-finite state ends its episode, as in training.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import jax
import numpy as np

VIDEO_SUFFIXES = (".gif", ".mp4", ".png")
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


def write_video(path, frames: list[np.ndarray], fps: float) -> Path:
    """Write RGB frames [H, W, 3] uint8 as an animated GIF (Pillow), an MP4 (imageio with its
    ffmpeg plugin, ``pip install imageio imageio-ffmpeg``), or a PNG still: `STRIP_FRAMES` of them
    (`strip_indices`) side by side, for a page that shows a run in one image.

    Raises:
        ValueError: another suffix, or .mp4 without imageio-ffmpeg (one line saying what to install).
    """
    path = Path(path)
    if path.suffix not in VIDEO_SUFFIXES:
        raise ValueError(f"{path}: the video must be .gif, .mp4 or .png")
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

        images = [Image.fromarray(f) for f in frames]
        images[0].save(path, save_all=True, append_images=images[1:], duration=max(int(round(1000 / fps)), 20),
                       loop=0)
        return path
    try:
        import imageio.v3 as iio
        import imageio_ffmpeg  # noqa: F401 - the plugin iio needs for .mp4
    except ModuleNotFoundError:
        raise ValueError(f"{path}: writing .mp4 needs imageio and imageio-ffmpeg (pip install imageio "
                         f"imageio-ffmpeg); .gif needs nothing more") from None
    iio.imwrite(path, np.stack(frames), fps=fps, codec="libx264")
    return path
