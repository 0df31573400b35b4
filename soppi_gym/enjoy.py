"""``python -m soppi_gym.enjoy SOURCE --out video.mp4``: a video of an agent or of a recorded run (rl-zoo's name),
an MP4 or a GIF by the suffix of ``--out``, rendered headless (MuJoCo through ``MUJOCO_GL=egl``, the cart-pole with
pygame, the point mass with numpy) and written with imageio.

``SOURCE`` is one of

- a saved planning agent: the ``.zip`` of ``agent.save`` (read by :func:`~soppi_gym.agents.mpc.load_agent`, no
  pickle); it runs on ``--env`` (default: the env it was saved for) from ``reset(seed=--seed)``;
- a Stable-Baselines3 policy: a pickle-free export folder (``policy.json`` inside, as ``train_sb3`` writes), with
  ``--env`` (default: the ``train_result.json`` beside it), or SB3's pickled ``.zip`` only with ``--trust-pickle``;
- a run record: a ``result.json`` of the experiments app (or its folder). Its recorded states are drawn (MuJoCo's
  ``[qpos, qvel]``, the cart-pole's, the point mass's: nothing is planned again), or its recorded actions are
  replayed from the run's seed where the states are not the whole simulator state (the pushing task's block pose)
  or ``--replay actions`` asks for it; the replayed states are checked against the recorded ones.

Each frame is captioned with its time (``t = 1.24 s``, from the record's times or the env's ``dt``). A record or a
saved agent from elsewhere is data: an env config or saved env that would run code (a ``_target_`` node, a
``module:Env`` id, an env ``cost``) is refused unless ``--trust``. See ``docs/videos.md``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import re
import sys
import time
import warnings
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from omegaconf import OmegaConf
from tqdm.auto import tqdm

import soppi_gym
from soppi_gym.agents.mpc import load_agent
from soppi_gym.agents.saving import DESCRIPTION_FILE, agent_path, read_agent_file
from soppi_gym.agents.sb3 import SB3Agent
from soppi_gym.agents.sb3_files import POLICY_FILE, is_safe_export
from soppi_gym.envs.wrappers import planning_state_reader
from soppi_gym.experiments.app import check_untrusted_env_config
from soppi_gym.experiments.render import (
    VIDEO_SUFFIXES,
    VideoWriter,
    draw_caption,
    gif_stride,
    make_render_env,
    state_setter,
    time_caption,
    time_decimals,
)
from soppi_gym.experiments.results import RESULT_FILE, load_result
from soppi_gym.experiments.runner import run_episode

__all__ = ["ENV_CONFIGS", "Video", "enjoy", "main", "resolve_env"]

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # the cart-pole draws with pygame (imported when it draws)

ENV_CONFIGS = Path(soppi_gym.__file__).resolve().parent / "hydra_configs" / "env"
"""The app's env configs: ``--env`` takes their names (``cartpole_swingup``, ``walker2d``, ...)."""

_REPLAY_TOLERANCE = 1e-6
_RENDER_KWARGS = ("width", "height", "camera_name")
# the warning MPCAgent.load gives when only the drawing arguments differ from the saved env's: not worth showing
_ONLY_RENDER_KWARGS_DIFFER = re.compile(
    r".*the env's constructor arguments differ \(((width|height|camera_name): saved [^,]*, now [^,]*(, )?)+\)$",
    re.DOTALL)


@dataclasses.dataclass(frozen=True)
class Video:
    """What :func:`enjoy` wrote."""

    path: Path
    """The video file."""
    frames: int
    """The number of frames."""
    size: tuple[int, int]
    """(width, height) of a frame in pixels."""
    fps: float
    """Frames per second of playback."""
    steps: int
    """The env steps the video covers (the last frame's step)."""
    source: str
    """``"agent"`` (a saved planner), ``"sb3"``, ``"record states"`` or ``"record actions"``."""
    seconds: float
    """Wall-clock seconds of the whole command after parsing (loading, planning, drawing, encoding)."""
    render_seconds: float
    """Wall-clock seconds spent drawing, captioning and encoding the frames."""
    deviation: float | None = None
    """The largest difference between replayed and recorded states (an action replay), else None."""


# -- the env -------------------------------------------------------------------------------------------------------
def resolve_env(name: str) -> dict[str, Any]:
    """The env config ``--env`` names: an app config (``soppi_gym/hydra_configs/env/<name>.yaml``) or a registered
    Gymnasium id (``InvertedPendulum-v5``, ``soppi_gym/CartPoleSwingUp-v0``).

    Raises:
        ValueError: naming ``--env`` and the choices, for anything else.
    """
    path = ENV_CONFIGS / f"{name}.yaml"
    if re.fullmatch(r"[a-z0-9_]+", name) and path.is_file():
        config = OmegaConf.to_container(OmegaConf.load(path), resolve=True)
        return {"name": config["name"], "id": config["id"], "kwargs": config.get("kwargs")}
    if name in gym.registry:
        return {"name": name, "id": name, "kwargs": None}
    choices = sorted(p.stem for p in ENV_CONFIGS.glob("*.yaml"))
    raise ValueError(f"--env {name!r} is neither an env config of the app ({', '.join(choices)}) nor a registered "
                     "Gymnasium id (e.g. InvertedPendulum-v5)")


def _is_plain(value: Any) -> bool:
    # a saved constructor argument a file can give back: numbers, strings, lists, dicts of them; not the
    # {"object": ...} / {"dataclass": ...} / {"float": "inf"} forms saving._plain writes for other values
    if isinstance(value, dict):
        if set(value) in ({"object"}, {"dataclass", "fields"}, {"float"}):
            return False
        return all(_is_plain(v) for v in value.values())
    if isinstance(value, list):
        return all(_is_plain(v) for v in value)
    return value is None or isinstance(value, (bool, int, float, str))


def _saved_agent_env(description: dict[str, Any], where: str) -> dict[str, Any]:
    task = description["task"]
    env_id = task.get("env_id")
    if env_id is None:
        raise ValueError(f"{where} records no env (it was built from its own model and cost): pass --env")
    kwargs = {k: v for k, v in (task.get("env_kwargs") or {}).items() if k not in _RENDER_KWARGS}
    dropped = sorted(k for k, v in kwargs.items() if not _is_plain(v))
    if dropped:
        _warn(f"{where} was saved with the env argument(s) {dropped}, objects a file cannot give back: the env's "
              "defaults are used for them (pass --env to choose the env)")
    return {"name": env_id, "id": env_id, "kwargs": {k: v for k, v in kwargs.items() if k not in dropped} or None}


def _export_env(folder: Path) -> dict[str, Any]:
    summary = folder / "train_result.json"
    if not summary.is_file():
        raise ValueError(f"{folder} holds a policy without the env it was trained on: pass --env (an env config "
                         f"such as walker2d, or a registered id)")
    try:
        env = json.loads(summary.read_text(encoding="utf-8"))["config"]["env"]
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise ValueError(f"{summary} does not name the env (config.env): pass --env ({error})") from error
    if not isinstance(env, dict):
        raise ValueError(f"{summary}: config.env must be an object, got {type(env).__name__}; pass --env")
    return {"name": env.get("name", env.get("id")), "id": env.get("id"), "kwargs": env.get("kwargs")}


def _warn(message: str) -> None:
    print(f"warning: {message}", file=sys.stderr)


# -- the source ----------------------------------------------------------------------------------------------------
def _source(path: Path) -> tuple[str, Path]:
    # what SOURCE is: ("record" | "agent" | "sb3" | "sb3_zip", its file or folder)
    expected = (f"a run record ({RESULT_FILE} or its folder), a saved agent (the .zip of agent.save) or a pickle-free "
                f"SB3 export (a folder with {POLICY_FILE})")
    if not path.exists():
        saved = agent_path(path, reading=True)
        if saved != path and saved.is_file():
            path = saved
        else:
            raise ValueError(f"SOURCE {str(path)!r} does not exist; expected {expected}")
    if path.is_dir():
        if (path / RESULT_FILE).is_file():
            return "record", path / RESULT_FILE
        if is_safe_export(path):
            return "sb3", path
        raise ValueError(f"SOURCE {str(path)!r} is a folder without {RESULT_FILE} or {POLICY_FILE}; expected "
                         f"{expected}")
    if path.name == POLICY_FILE:
        return "sb3", path.parent
    if path.suffix.lower() == ".json":
        return "record", path
    if path.suffix.lower() == ".zip":
        try:
            with zipfile.ZipFile(path) as archive:
                names = set(archive.namelist())
        except (OSError, zipfile.BadZipFile) as error:
            raise ValueError(f"SOURCE {str(path)!r} is not a readable zip archive ({error}); expected "
                             f"{expected}") from error
        if DESCRIPTION_FILE in names:
            return "agent", path
        if "data" in names:
            return "sb3_zip", path
        raise ValueError(f"SOURCE {str(path)!r} is a zip of neither agent.save ({DESCRIPTION_FILE}) nor "
                         "Stable-Baselines3 (data)")
    raise ValueError(f"SOURCE {str(path)!r} has the suffix {path.suffix or '(none)'!r}; expected {expected}")


# -- drawing ---------------------------------------------------------------------------------------------------------
class _Film:
    """Draws, captions and writes frames, keeping the time it takes; as a context, closes the video (or removes it
    when the block raised)."""

    def __init__(self, env: gym.Env, writer: VideoWriter, dt: float | None, every: int, caption: bool) -> None:
        self.env, self.writer, self.dt, self.caption = env, writer, dt, caption
        self.decimals = time_decimals(dt * every) if dt is not None else 0
        self.seconds = 0.0
        self.last_step = 0

    def __enter__(self) -> _Film:
        return self

    def __exit__(self, kind: Any, error: Any, traceback: Any) -> None:
        if kind is not None:
            self.writer.abort()
            return
        tic = time.perf_counter()
        self.writer.close()  # a GIF is encoded here
        self.seconds += time.perf_counter() - tic

    def shoot(self, step: int, seconds: float | None = None) -> None:
        tic = time.perf_counter()
        frame = np.asarray(self.env.render())
        if self.caption:
            if self.dt is not None:
                text = time_caption(step * self.dt if seconds is None else seconds, self.decimals)
            else:
                text = f"step {step}"
            frame = draw_caption(frame, text)
        self.writer.append(frame)
        self.last_step = step
        self.seconds += time.perf_counter() - tic


class _Filming(gym.Wrapper):
    """An env that films itself: a frame after ``reset`` and after every ``every``-th step."""

    def __init__(self, env: gym.Env, film: _Film, every: int) -> None:
        super().__init__(env)
        self.film, self.every, self.steps = film, every, 0

    def reset(self, **kwargs: Any) -> Any:
        """``reset``, then the first frame."""
        result = self.env.reset(**kwargs)
        self.steps = 0
        self.film.shoot(0)
        return result

    def step(self, action: Any) -> Any:
        """``step``, then a frame at every ``every``-th step."""
        result = self.env.step(action)
        self.steps += 1
        if self.steps % self.every == 0:
            self.film.shoot(self.steps)
        return result


def _current_state(env: gym.Env) -> np.ndarray | None:
    read = planning_state_reader(env)
    if read is not None:
        return np.asarray(read(), dtype=np.float64)
    get = getattr(env.unwrapped, "get_state", None)
    return np.asarray(get(), dtype=np.float64).reshape(-1) if callable(get) else None


def _dt(env: gym.Env) -> float | None:
    dt = getattr(env.unwrapped, "dt", None)
    return float(dt) if isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0 else None


def _step_limit(args: argparse.Namespace, dt: float | None) -> int | None:
    if args.steps is not None:
        return args.steps
    if args.seconds is not None:
        if dt is None:
            raise ValueError("--seconds: this env has no dt (seconds per step); give --steps")
        return max(1, round(args.seconds / dt))
    return None


def _timing(args: argparse.Namespace, env: gym.Env, dt: float | None) -> tuple[int, float]:
    # (env steps per frame, frames per second): real time unless --fps says otherwise
    rate = 1.0 / dt if dt is not None else float(env.metadata.get("render_fps") or 1.0)  # env steps per second
    gif = Path(args.out).suffix.lower() == ".gif"
    every = args.every if args.every is not None else (gif_stride(rate) if gif else 1)
    fps = args.fps if args.fps is not None else rate / every
    return every, fps


# -- the two ways ---------------------------------------------------------------------------------------------------
def _run_agent(kind: str, path: Path, args: argparse.Namespace, started: float) -> Video:
    seed = args.seed
    if kind == "agent":
        saved = read_agent_file(path)
        where = f"saved agent {str(saved.path)!r}"
        env_config = resolve_env(args.env) if args.env else _saved_agent_env(saved.description, where)
        if seed is None:
            config_seed = saved.description["config"].get("seed")
            seed = saved.description.get("random_seed")
            seed = seed if seed is not None else config_seed if isinstance(config_seed, int) else 0
    else:
        where = f"policy {str(path)!r}"
        if args.env:
            env_config = resolve_env(args.env)
        elif kind == "sb3":
            env_config = _export_env(path)
        else:
            raise ValueError(f"{where} is an SB3 model zip, which does not name its env: pass --env")
        seed = 0 if seed is None else seed
    if not args.env and not args.trust:  # the env a file names: only registered ids and plain values
        check_untrusted_env_config(env_config)
    env = make_render_env(env_config, width=args.width, height=args.height, camera=args.camera or "track",
                          require_size=args.width is not None or args.height is not None,
                          require_camera=args.camera is not None)
    try:
        if kind == "agent":
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message=_ONLY_RENDER_KWARGS_DIFFER.pattern)
                agent: Any = load_agent(path, env=env, device=args.device)
            if args.seed is not None:
                agent.set_random_seed(args.seed)
        else:
            agent = SB3Agent.load(path, device=args.device or "cpu", trust_pickle=args.trust_pickle, seed=seed)
            expected = getattr(agent.observation_space, "shape", None)
            if expected is not None and expected != env.observation_space.shape:
                raise ValueError(f"{where} takes observations of shape {expected}, the env {env_config['id']!r} gives "
                                 f"{env.observation_space.shape}: pass the --env it was trained on")
        dt = _dt(env)
        limit = _step_limit(args, dt)
        if limit is None and not (getattr(env.spec, "max_episode_steps", None)
                                  or getattr(env.unwrapped, "max_episode_steps", None)):
            raise ValueError(f"the env {env_config['id']!r} has no episode length: give --steps or --seconds")
        every, fps = _timing(args, env, dt)
        with _Film(env, VideoWriter(args.out, fps), dt, every, not args.no_caption) as film:
            label = False if args.no_progress else f"{Path(path).name} on {env_config['id']}"
            run_episode(agent, _Filming(env, film, every), max_steps=limit, seed=seed, progress=label)
    finally:
        env.close()
    writer = film.writer
    return Video(writer.path, writer.frames, writer.size, fps, film.last_step, "agent" if kind == "agent" else "sb3",
                 time.perf_counter() - started, film.seconds)


def _replay(path: Path, args: argparse.Namespace, started: float) -> Video:
    for option in ("env", "seed", "device"):
        if getattr(args, option) is not None:
            raise ValueError(f"--{option}: a record replays its own run (its env config and seed); leave it out")
    record = load_result(path)
    env_config = record["config"]["env"]
    if not args.trust:  # a result.json may come from elsewhere: building its env must not run its code
        check_untrusted_env_config(env_config)
    series = record["series"]
    states = np.asarray(series.get("state") or [], dtype=np.float64)
    actions = np.asarray(series.get("action") or [], dtype=np.float64)
    env = make_render_env(env_config, width=args.width, height=args.height, camera=args.camera or "track",
                          require_size=args.width is not None or args.height is not None,
                          require_camera=args.camera is not None)
    try:
        env.reset(seed=int(record["seed"]))
        put = state_setter(env, states.shape[1]) if states.ndim == 2 and len(states) else None
        mode = args.replay
        if mode == "auto":
            mode = "states" if put is not None else "actions"
        if mode == "states" and put is None:
            what = "no states" if not len(states) else "states that are not the whole simulator state"
            raise ValueError(f"--replay states: {path} records {what} of {env_config['id']!r}; use --replay actions")
        if mode == "actions" and not len(actions):
            raise ValueError(f"{path} records no actions (series.action) to replay")
        dt = float(record["dt"]) if record.get("dt") is not None and _dt(env) is not None else _dt(env)
        limit = _step_limit(args, dt)
        every, fps = _timing(args, env, dt)
        with _Film(env, VideoWriter(args.out, fps), dt, every, not args.no_caption) as film:
            if mode == "states":
                _replay_states(record, states, put, film, every, limit, args.no_progress)
                deviation = None
            else:
                deviation = _replay_actions(env, states, actions, film, every, limit, args.no_progress)
    finally:
        env.close()
    if deviation is not None and deviation > _REPLAY_TOLERANCE:
        _warn(f"the replayed states differ from the recorded ones by up to {deviation:.3g}")
    writer = film.writer
    return Video(writer.path, writer.frames, writer.size, fps, film.last_step, f"record {mode}",
                 time.perf_counter() - started, film.seconds, deviation)


def _replay_states(record: dict[str, Any], states: np.ndarray, put: Callable[[np.ndarray], None], film: _Film,
                   every: int, limit: int | None, quiet: bool) -> None:
    times = record["series"].get("t")
    initial = record.get("initial_state")
    frames: list[tuple[int, float | None, np.ndarray]] = []  # (step, time, state)
    if initial is not None and len(initial) == states.shape[1]:
        frames.append((0, 0.0, np.asarray(initial, dtype=np.float64)))
    frames += [(i + 1, None if times is None else float(times[i]), state) for i, state in enumerate(states)]
    first = frames[0][0]
    frames = [f for f in frames if (f[0] - first) % every == 0 and (limit is None or f[0] <= limit)]
    for step, seconds, state in tqdm(frames, desc="frames", disable=quiet, leave=False):
        put(state)
        film.shoot(step, seconds)


def _replay_actions(env: gym.Env, states: np.ndarray, actions: np.ndarray, film: _Film, every: int,
                    limit: int | None, quiet: bool) -> float | None:
    # the env was reset with the run's seed; returns the largest deviation from the recorded states
    deviation = None
    film.shoot(0)
    count = len(actions) if limit is None else min(limit, len(actions))
    for i in tqdm(range(count), desc="steps", disable=quiet, leave=False):
        _, _, terminated, truncated, _ = env.step(actions[i].astype(np.float32))
        state = _current_state(env)
        if state is not None and states.ndim == 2 and i < len(states) and state.shape == states[i].shape:
            difference = float(np.max(np.abs(state - states[i]))) if state.size else 0.0
            deviation = difference if deviation is None else max(deviation, difference)
        if (i + 1) % every == 0:
            film.shoot(i + 1)
        if terminated or truncated:
            break
    return deviation


# -- the command line ----------------------------------------------------------------------------------------------
def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m soppi_gym.enjoy",
        description="A video (MP4 or GIF) of a saved agent running on its env, or of a recorded run (result.json).")
    parser.add_argument("source", help=f"a saved agent (.zip of agent.save), a pickle-free SB3 export (a folder with "
                                       f"{POLICY_FILE}) or a run record ({RESULT_FILE} or its folder)")
    parser.add_argument("--out", default=None,
                        help="the video, .mp4 or .gif (default: video.mp4 beside a record; <name>.mp4 here for agents)")
    parser.add_argument("--env", default=None,
                        help="an env config (cartpole_swingup, walker2d, ...) or a registered id, for an agent "
                             "(default: the env the agent was saved for)")
    parser.add_argument("--seed", type=int, default=None,
                        help="the env's reset seed and the planner's seed (default: the saved agent's; SB3: 0)")
    length = parser.add_mutually_exclusive_group()
    length.add_argument("--steps", type=int, default=None, help="env steps to show (default: the whole episode)")
    length.add_argument("--seconds", type=float, default=None, help="simulated seconds to show (default: all)")
    parser.add_argument("--every", type=int, default=None,
                        help="env steps per frame (default 1; a GIF: the fewest that play in real time)")
    parser.add_argument("--fps", type=float, default=None,
                        help="frames per second of playback (default: real time, the env's steps per second / every)")
    parser.add_argument("--width", type=int, default=None, help="frame width in pixels (envs that take one)")
    parser.add_argument("--height", type=int, default=None, help="frame height in pixels (envs that take one)")
    parser.add_argument("--camera", default=None,
                        help="a MuJoCo camera of the model (default: 'track' where the model has it, as Walker2d)")
    parser.add_argument("--replay", choices=("auto", "states", "actions"), default="auto",
                        help="a record: draw its states, or replay its actions from its seed (default auto: the "
                             "states where they are the whole simulator state)")
    parser.add_argument("--device", default=None, help="torch device of the agent (default: the saved one; SB3: cpu)")
    parser.add_argument("--no-caption", action="store_true", help="no time caption on the frames")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--trust", action="store_true",
                        help="build the env a file names even if its config would run code (_target_ nodes, module "
                             "ids, an env cost)")
    parser.add_argument("--trust-pickle", action="store_true",
                        help="allow an SB3 model .zip, a pickle that runs code if crafted: only files you trust")
    return parser


def _check(args: argparse.Namespace, parser: argparse.ArgumentParser) -> None:
    for name in ("steps", "every", "width", "height"):
        value = getattr(args, name)
        if value is not None and value < 1:
            parser.error(f"--{name} must be a positive integer, got {value}")
    for name in ("seconds", "fps"):
        value = getattr(args, name)
        if value is not None and not (math.isfinite(value) and value > 0):
            parser.error(f"--{name} must be a finite number > 0, got {value}")
    if args.out is not None and Path(args.out).suffix.lower() not in VIDEO_SUFFIXES:
        parser.error(f"--out {args.out!r} must end in {' or '.join(VIDEO_SUFFIXES)} (the video format)")


def enjoy(argv: Sequence[str] | None = None) -> Video:
    """Parse ``argv`` (None: the command line) and write the video; returns what was written.

    Raises:
        SystemExit: for bad options (argparse's message).
        ValueError: naming the file or option, for a missing or unreadable source, an env that cannot be built from
            it (or would run code without ``--trust``), an agent that does not fit the env, a record without states
            or actions to draw.
    """
    parser = _parser()
    args = parser.parse_args(argv)
    _check(args, parser)
    started = time.perf_counter()
    kind, path = _source(Path(args.source))
    if args.out is None:
        name = "video.mp4" if kind == "record" else f"{path.stem if path.is_file() else path.name}.mp4"
        args.out = str(path.parent / name) if kind == "record" else name
    if kind == "record":
        video = _replay(path, args, started)
    else:
        if args.replay != "auto":
            raise ValueError(f"--replay: only a record is replayed; {path} is an agent")
        video = _run_agent(kind, path, args, started)
    per_frame = video.render_seconds / max(1, video.frames)
    print(f"wrote {video.path}: {video.frames} frames of {video.size[0]}×{video.size[1]} at {video.fps:g} fps "
          f"({video.frames / video.fps:.3g} s), {video.steps} env steps; {video.seconds:.1f} s in all, "
          f"{per_frame * 1e3:.1f} ms per frame drawn and encoded"
          + ("" if video.deviation is None else f"; replayed states within {video.deviation:.2g} of the recorded"))
    return video


def main(argv: Sequence[str] | None = None) -> int:
    """The command line (``soppi-gym-enjoy``): :func:`enjoy`; prints an error (exit status 2) instead of a
    traceback for a bad source or option."""
    try:
        enjoy(argv)
    except ValueError as error:
        print(f"python -m soppi_gym.enjoy: error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
