"""Frames of runs, headless: ``python -m soppi_gym.experiments.render RESULT.json --out strip.png`` draws a PNG strip
of a recorded run; :mod:`soppi_gym.enjoy` writes MP4 and GIF videos with the helpers here.

A record's states (``series.state``) are set into a fresh env and drawn, without replanning: MuJoCo's
``[qpos, qvel, act]`` (then ``mj_forward``), the cart-pole's ``[x, ẋ, θ, θ̇]`` and the point mass's ``[x, y, vx, vy]``
through the env's ``set_state`` (:func:`state_setter`). Where the recorded state is not the whole simulator state
(the pushing task records only the block pose), the frames come from replaying the recorded actions on a fresh env
with the run's seed (the simulation is deterministic; the replay's states are checked against the recorded ones).

MuJoCo renders with ``MUJOCO_GL=egl`` (set when unset, so no display is needed), the cart-pole with pygame off
screen, the point mass with numpy. :func:`make_render_env` passes a frame size and a MuJoCo camera only to the envs
that take them (the point mass draws frames of its own size).
"""

from __future__ import annotations

import argparse
import contextlib
import itertools
import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import imageio.v2 as imageio_v2
import imageio.v3 as imageio_v3
import mujoco
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from soppi_gym.envs.wrappers import is_mujoco_env
from soppi_gym.experiments.app import check_untrusted_env_config, make_env
from soppi_gym.experiments.results import load_result

__all__ = [
    "GIF_MAX_FPS",
    "VIDEO_SUFFIXES",
    "VideoWriter",
    "draw_caption",
    "gif_stride",
    "main",
    "make_render_env",
    "render_states",
    "replay_pushes",
    "save_strip",
    "state_setter",
    "time_caption",
    "time_decimals",
]

VIDEO_SUFFIXES = (".mp4", ".gif")
"""The video files :class:`VideoWriter` writes, chosen by the path's suffix."""

GIF_MAX_FPS = 50.0
"""The fastest a GIF plays: its frame delays are whole hundredths of a second, and players slow down delays under
two hundredths."""


# -- envs that draw ------------------------------------------------------------------------------------------------
def _camera_names(env: gym.Env) -> list[str]:
    model = env.unwrapped.model
    return [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) or f"#{i}" for i in range(model.ncam)]


def make_render_env(env_config: dict[str, Any], *, width: int | None = None, height: int | None = None,
                    camera: str | None = None, require_size: bool = False, require_camera: bool = False) -> gym.Env:
    """The env of ``env_config`` (:func:`~soppi_gym.experiments.app.make_env`) with ``render_mode="rgb_array"``.

    Args:
        env_config: the env config (``id``, ``kwargs``), checked by the caller when it comes from a file.
        width, height: the frame size in pixels, passed to envs that take one (MuJoCo's, the cart-pole, the pushing
            task); None: the env's default.
        camera: a MuJoCo camera of the model (Walker2d's ``"track"`` follows the torso), used where the model has
            it; None: the env's default view.
        require_size: raise when the env takes no ``width``/``height`` (else its own size is used).
        require_camera: raise when the env has no camera ``camera`` (else its default view is used).

    Raises:
        ValueError: naming ``width/height`` or ``camera`` when required and not supported.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")  # read when the env's renderer starts
    kwargs = {**(env_config.get("kwargs") or {}), "render_mode": "rgb_array"}
    size = {key: value for key, value in (("width", width), ("height", height)) if value is not None}
    try:
        env = make_env({**env_config, "kwargs": {**kwargs, **size}})
    except TypeError as error:  # an env without a frame size (the point mass): its own size
        if not any(f"argument '{key}'" in str(error) for key in size):
            raise
        if require_size:
            raise ValueError(f"width/height: the env {env_config.get('id')!r} takes no frame size (it draws frames of "
                             "its own size); leave them out") from error
        env = make_env({**env_config, "kwargs": kwargs})
        size = {}
    if camera is None:
        return env
    if not is_mujoco_env(env):
        if require_camera:
            env.close()
            raise ValueError(f"camera {camera!r}: the env {env_config.get('id')!r} is not a MuJoCo env and has no "
                             "cameras; leave it out")
        return env
    if mujoco.mj_name2id(env.unwrapped.model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
        if require_camera:
            names = _camera_names(env)
            env.close()
            raise ValueError(f"camera {camera!r}: the model of {env_config.get('id')!r} has no such camera (it has "
                             f"{names or 'none'}); leave it out for the env's default view")
        return env
    env.close()
    return make_env({**env_config, "kwargs": {**kwargs, **size, "camera_name": camera}})


def state_setter(env: gym.Env, size: int) -> Callable[[np.ndarray], None] | None:
    """A function that puts a recorded state of ``size`` numbers into ``env`` so that ``env.render()`` draws it, or
    None where such a state is not the whole simulator state (an env with its own ``planning_state``, such as the
    pushing task's block pose, or another length).

    MuJoCo envs take ``[qpos, qvel, act]`` (or ``[qpos, qvel]``) and run ``mj_forward``; other envs their
    ``set_state`` when it takes states of ``get_state``'s length (the cart-pole, the point mass).
    """
    base = env.unwrapped
    if callable(getattr(base, "planning_state", None)):
        return None
    if is_mujoco_env(env):
        model = base.model
        nq, nv, na = model.nq, model.nv, model.na
        if size not in (nq + nv + na, nq + nv):
            return None

        def set_mujoco(state: np.ndarray) -> None:
            state = np.asarray(state, dtype=np.float64).reshape(-1)
            data = base.data
            data.qpos[:] = state[:nq]
            data.qvel[:] = state[nq : nq + nv]
            if na and state.size == nq + nv + na:
                data.act[:] = state[nq + nv :]
            mujoco.mj_forward(model, data)

        return set_mujoco
    set_state, get_state = getattr(base, "set_state", None), getattr(base, "get_state", None)
    if callable(set_state) and callable(get_state) and np.asarray(get_state()).size == size:
        return set_state
    return None


def render_states(env_config: dict[str, Any], states: np.ndarray, indices: list[int], width: int = 320,
                  height: int = 240, camera: str | None = "track") -> list[np.ndarray]:
    """RGB frames [height, width, 3] of ``states[i]`` for each ``i`` in ``indices`` (see :func:`state_setter`; an env
    without a frame size, the point mass, draws its own size).

    ``camera`` names a camera of the model (Walker2d's ``"track"`` follows the torso; Gymnasium's default
    free camera stays put when the state is set directly); a model without it uses the env's default.

    Raises:
        ValueError: when the env cannot take the recorded states (replay the actions instead).
    """
    env = make_render_env(env_config, width=width, height=height, camera=camera)
    try:
        env.reset(seed=0)
        states = np.asarray(states, dtype=np.float64)
        put = state_setter(env, states.shape[-1])
        if put is None:
            raise ValueError(f"states of {states.shape[-1]} numbers are not the whole simulator state of "
                             f"{env_config.get('id')!r}: replay the run's actions instead")
        frames = []
        for i in indices:
            put(states[i])
            frames.append(np.asarray(env.render()).copy())
    finally:
        env.close()
    return frames


def replay_pushes(env_config: dict[str, Any], seed: int, actions: np.ndarray, indices: list[int],
                  width: int = 320, height: int = 240) -> tuple[list[np.ndarray], np.ndarray]:
    """Frames after push ``i`` for each ``i`` in ``indices`` (0: the start) of the pushing env replaying
    ``actions`` [N, 3] from ``reset(seed=seed)``, and the replayed block poses [N + 1, 3]."""
    env = make_render_env(env_config, width=width, height=height)
    env.reset(seed=seed)
    poses, frames = [env.unwrapped.block_pose()], {}
    if 0 in indices:
        frames[0] = np.asarray(env.render()).copy()
    for i, action in enumerate(actions, start=1):
        env.step(np.asarray(action, dtype=np.float32))
        poses.append(env.unwrapped.block_pose())
        if i in indices:
            frames[i] = np.asarray(env.render()).copy()
    env.close()
    return [frames[i] for i in indices], np.array(poses)


# -- captions --------------------------------------------------------------------------------------------------------
def time_decimals(spacing: float) -> int:
    """The decimals of time captions ``spacing`` seconds apart: the fewest (1 to 6) that keep consecutive captions
    apart and show the spacing within a tenth of itself (0.02 s: 2; Walker2d's 0.008 s: 3; 0.1 s: 1)."""
    if not (math.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing must be a finite number of seconds > 0, got {spacing!r}")
    for decimals in range(1, 7):
        if 10.0**-decimals <= spacing * (1 + 1e-9) and abs(round(spacing, decimals) - spacing) <= spacing / 10 + 1e-12:
            return decimals
    return 6


def time_caption(seconds: float, decimals: int) -> str:
    """``"t = 1.24 s"``: a frame's time with ``decimals`` decimals (see :func:`time_decimals`)."""
    return f"t = {seconds:.{decimals}f} s"


def _font(size: int) -> Any:
    try:
        return ImageFont.load_default(size=size)  # a scalable font (Pillow >= 10.1 with FreeType)
    except (TypeError, AttributeError, OSError):
        return ImageFont.load_default()


def draw_caption(frame: np.ndarray, text: str) -> np.ndarray:
    """A copy of the RGB ``frame`` [H, W, 3] with ``text`` in its top-left corner (dark on a light box, its size
    from the frame's height)."""
    image = Image.fromarray(np.ascontiguousarray(frame[..., :3], dtype=np.uint8))
    draw = ImageDraw.Draw(image, "RGBA")
    size = max(9, round(image.height / 18))
    font = _font(size)
    margin = max(2, size // 4)
    left, top, right, bottom = draw.textbbox((margin, margin), text, font=font)
    draw.rectangle((left - margin, top - margin, right + margin, bottom + margin), fill=(255, 255, 255, 190))
    draw.text((margin, margin), text, fill=(0, 0, 0, 255), font=font)
    return np.asarray(image)


# -- videos ----------------------------------------------------------------------------------------------------------
def gif_stride(fps: float) -> int:
    """The number of env steps per frame of a real-time GIF of an env drawn at ``fps`` frames per second: the fewest
    whose delay is a whole number of hundredths of a second, at least two (:data:`GIF_MAX_FPS`); e.g. 1 for the
    cart-pole's 50 fps, 5 for Walker2d's 125 fps (4/100 s per frame)."""
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a finite number > 0, got {fps!r}")
    first = max(1, math.ceil(fps / GIF_MAX_FPS - 1e-9))
    for stride in range(first, first + 100):
        centiseconds = stride * 100.0 / fps
        if abs(centiseconds - round(centiseconds)) < 1e-6:
            return stride
    return first


class VideoWriter:
    """Frames into a video file: an MP4 (H.264 through imageio-ffmpeg) or a GIF (through Pillow; it loops), by the
    path's suffix. Frames go to a temporary name in the same folder, renamed to ``path`` by :meth:`close`, so a
    failed run leaves no half video under the name (:meth:`abort`, or leaving the ``with`` block by an exception,
    removes it). An MP4 pads frames of odd width or height by one pixel (H.264's 4:2:0 colour needs even sizes).

    Args:
        path: the ``.mp4`` or ``.gif`` to write (its folder is created).
        fps: frames per second of playback (a GIF's delay is rounded to hundredths of a second, at most
            :data:`GIF_MAX_FPS` frames per second).

    Raises:
        ValueError: naming ``path`` for another suffix, ``fps`` for a value out of range.
    """

    def __init__(self, path: str | os.PathLike[str], fps: float) -> None:
        self.path = Path(path)
        self.suffix = self.path.suffix.lower()
        if self.suffix not in VIDEO_SUFFIXES:
            raise ValueError(f"path {str(self.path)!r} must end in {' or '.join(VIDEO_SUFFIXES)} (the video format), "
                             f"got {self.path.suffix or 'no suffix'!r}")
        if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be a finite number > 0, got {fps!r}")
        if self.suffix == ".gif" and fps > GIF_MAX_FPS + 1e-9:
            raise ValueError(f"fps={fps:g}: a GIF plays at most {GIF_MAX_FPS:g} frames per second (its delays are "
                             "whole hundredths of a second); draw fewer frames, or write an MP4")
        self.fps = float(fps)
        self.frames = 0
        self.size: tuple[int, int] | None = None
        """(width, height) of the frames, set by the first."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._temporary = self.path.with_name(f".{self.path.stem}.partial{self.suffix}")
        if self.suffix == ".mp4":
            self._writer: Any = imageio_v2.get_writer(
                self._temporary, format="FFMPEG", mode="I", fps=self.fps, codec="libx264", pixelformat="yuv420p",
                macro_block_size=1, ffmpeg_log_level="error")
        else:
            self._writer = imageio_v3.imopen(self._temporary, "w", plugin="pillow", extension=".gif")
        self._closed = False

    def append(self, frame: np.ndarray) -> None:
        """Add one RGB frame [H, W, 3] (uint8); every frame must have the first one's size."""
        frame = np.asarray(frame)
        if frame.ndim != 3 or frame.shape[2] < 3 or frame.dtype != np.uint8:
            raise ValueError(f"frame must be an RGB image [H, W, 3] of uint8, got shape {frame.shape} {frame.dtype}")
        frame = np.ascontiguousarray(frame[..., :3])
        size = (frame.shape[1], frame.shape[0])
        if self.size is None:
            self.size = size
        elif size != self.size:
            raise ValueError(f"frame {self.frames} is {size[0]}×{size[1]}, the video's frames are "
                             f"{self.size[0]}×{self.size[1]}")
        if self.suffix == ".mp4":
            pad = ((0, frame.shape[0] % 2), (0, frame.shape[1] % 2), (0, 0))
            self._writer.append_data(np.pad(frame, pad, mode="edge") if any(p[1] for p in pad) else frame)
        else:
            self._writer.write(frame, duration=round(1000.0 / self.fps), loop=0)
        self.frames += 1

    def close(self) -> Path:
        """Finish the file and give it its name; returns ``path``.

        Raises:
            ValueError: when no frame was added (nothing is written).
        """
        if self._closed:
            return self.path
        if self.frames == 0:
            self.abort()
            raise ValueError(f"no frames for {str(self.path)!r}: nothing was written")
        self._writer.close()
        self._closed = True
        os.replace(self._temporary, self.path)
        return self.path

    def abort(self) -> None:
        """Stop and remove the temporary file; ``path`` is left as it was."""
        if not self._closed:
            self._closed = True
            with contextlib.suppress(Exception):  # a writer that failed mid-frame may fail again: the file goes
                self._writer.close()
        self._temporary.unlink(missing_ok=True)

    def __enter__(self) -> VideoWriter:
        """The writer itself."""
        return self

    def __exit__(self, kind: Any, error: Any, traceback: Any) -> None:
        """:meth:`close`, or :meth:`abort` when the block raised."""
        if kind is None:
            self.close()
        else:
            self.abort()


# -- strips ----------------------------------------------------------------------------------------------------------
def save_strip(frames: list[np.ndarray], captions: list[str], path: str | Path, title: str = "") -> Path:
    """The frames side by side, each with its caption (matplotlib PNG)."""
    import matplotlib  # deferred: slow to import, and only the figures need it

    matplotlib.use("Agg")  # headless; the backend must be chosen before pyplot is imported
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(frames), figsize=(2.2 * len(frames), 2.2), squeeze=False)
    for ax, frame, caption in zip(axes[0], frames, captions, strict=True):
        ax.imshow(frame)
        ax.set_title(caption, fontsize=8)
        ax.axis("off")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _strip_times(record: dict[str, Any], indices: Sequence[int]) -> list[float]:
    # the time of states[i]: the recorded "t" (the time after step i + 1), else (i + 1) dt
    recorded = record["series"].get("t")
    dt = float(record["dt"])
    return [float(recorded[i]) if recorded is not None else (i + 1) * dt for i in indices]


def main(argv: list[str] | None = None) -> Path:
    """CLI: ``RESULT.json [--out PATH] [--frames N] [--until SECONDS] [--trust]``."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("result", help="a run's result.json")
    parser.add_argument("--out", default=None, help="the PNG (default: strip.png next to the result)")
    parser.add_argument("--frames", type=int, default=6, help="number of frames (default 6)")
    parser.add_argument("--until", type=float, default=None, help="last frame time in seconds (default: the end)")
    parser.add_argument("--trust", action="store_true",
                        help="build the record's env even if its config would run code (_target_ nodes, module ids)")
    args = parser.parse_args(argv)
    if args.frames < 1:
        parser.error("--frames must be >= 1")
    record = load_result(args.result)
    if not args.trust:  # a result.json may come from elsewhere: building its env must not run its code
        check_untrusted_env_config(record["config"]["env"])
    if (record["config"]["env"].get("metrics")) == "push":
        return _push_strip(record, args)
    if record.get("dt") is None or not record["series"].get("state"):
        raise ValueError(f"{args.result}: the record has no dt or no series.state to draw")
    states = np.asarray(record["series"]["state"], dtype=np.float64)
    dt = float(record["dt"])
    last = len(states) - 1 if args.until is None else min(len(states) - 1, int(args.until / dt))
    indices = sorted({round(v) for v in np.linspace(0, last, args.frames)})
    frames = render_states(record["config"]["env"], states, indices)
    out = Path(args.out) if args.out else Path(args.result).with_name("strip.png")
    title = f"{record['label']}, {record['config']['env']['name']}, seed {record['seed']}"
    times = _strip_times(record, indices)
    gaps = [b - a for a, b in itertools.pairwise(times) if b > a]
    decimals = time_decimals(min(gaps) if gaps else dt)
    captions = [f"{time_caption(t, decimals)}, x = {states[i][0]:.1f} m" for t, i in zip(times, indices, strict=True)]
    path = save_strip(frames, captions, out, title)
    print(f"wrote {path}")
    return path


def _push_strip(record: dict[str, Any], args: Any) -> Path:
    actions = np.asarray(record["series"]["action"], dtype=np.float64)
    recorded = np.concatenate([np.asarray(record["initial_state"], dtype=np.float64)[None, :3],
                               np.asarray(record["series"]["state"], dtype=np.float64)[:, :3]])
    indices = sorted({round(v) for v in np.linspace(0, len(actions), args.frames)})
    frames, replayed = replay_pushes(record["config"]["env"], int(record["seed"]), actions, indices)
    deviation = float(np.abs(replayed - recorded).max())
    if deviation > 1e-6:
        print(f"warning: the replay's block poses differ from the recorded ones by up to {deviation:.3g}")
    errors = record["series"].get("distance_error_mm")
    captions = [f"push {i}" + (f", {errors[i]:.0f} mm" if errors is not None else "") for i in indices]
    out = Path(args.out) if args.out else Path(args.result).with_name("strip.png")
    title = f"{record['label']}, {record['config']['env']['name']}, seed {record['seed']} (green: target)"
    path = save_strip(frames, captions, out, title)
    print(f"wrote {path}")
    return path


if __name__ == "__main__":
    main()
