"""``python -m soppi_gym.experiments.render RESULT.json --out strip.png``: a PNG strip of frames of a
recorded MuJoCo run, rendered headless (``MUJOCO_GL=egl``) from the simulator states in its
``result.json`` (no replanning: the recorded ``[qpos, qvel]`` are set and drawn).

Pushing runs record only the block pose, so their frames come from replaying the recorded pushes on a
fresh env with the run's seed (the simulation is deterministic; the replay's block poses are checked
against the recorded ones).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from soppi_gym.experiments.app import check_untrusted_env_config, make_env
from soppi_gym.experiments.results import load_result

__all__ = ["main", "render_states", "replay_pushes", "save_strip"]


def render_states(env_config: dict[str, Any], states: np.ndarray, indices: list[int], width: int = 320,
                  height: int = 240, camera: str | None = "track") -> list[np.ndarray]:
    """RGB frames [height, width, 3] of ``states[i]`` ([qpos, qvel] rows) for each ``i`` in ``indices``.

    ``camera`` names a camera of the model (Walker2d's ``"track"`` follows the torso; Gymnasium's default
    free camera stays put when the state is set directly); a model without it uses the env's default.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")  # read when the env's renderer starts
    kwargs = {**(env_config.get("kwargs") or {}), "render_mode": "rgb_array", "width": width, "height": height}
    try:
        env = make_env({**env_config, "kwargs": {"camera_name": camera, **kwargs} if camera else kwargs})
    except (ValueError, TypeError):  # no such camera (or an env without camera_name)
        env = make_env({**env_config, "kwargs": kwargs})
    env.reset(seed=0)
    base = env.unwrapped
    nq, nv = base.model.nq, base.model.nv
    frames = []
    for i in indices:
        base.data.qpos[:] = states[i][:nq]
        base.data.qvel[:] = states[i][nq : nq + nv]
        mujoco.mj_forward(base.model, base.data)
        frames.append(np.asarray(env.render()).copy())
    env.close()
    return frames


def replay_pushes(env_config: dict[str, Any], seed: int, actions: np.ndarray, indices: list[int],
                  width: int = 320, height: int = 240) -> tuple[list[np.ndarray], np.ndarray]:
    """Frames after push ``i`` for each ``i`` in ``indices`` (0: the start) of the pushing env replaying
    ``actions`` [N, 3] from ``reset(seed=seed)``, and the replayed block poses [N + 1, 3]."""
    os.environ.setdefault("MUJOCO_GL", "egl")  # read when the env's renderer starts
    kwargs = {**(env_config.get("kwargs") or {}), "render_mode": "rgb_array", "width": width, "height": height}
    env = make_env({**env_config, "kwargs": kwargs})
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


def main(argv: list[str] | None = None) -> Path:
    """CLI: ``RESULT.json [--out PATH] [--frames N] [--until SECONDS]``."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("result", help="a run's result.json (a MuJoCo env)")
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
    states = np.asarray(record["series"]["state"], dtype=np.float64)
    dt = float(record["dt"])
    last = len(states) - 1 if args.until is None else min(len(states) - 1, int(args.until / dt))
    indices = sorted({round(v) for v in np.linspace(0, last, args.frames)})
    frames = render_states(record["config"]["env"], states, indices)
    out = Path(args.out) if args.out else Path(args.result).with_name("strip.png")
    title = f"{record['label']}, {record['config']['env']['name']}, seed {record['seed']}"
    captions = [f"t = {(i + 1) * dt:.1f} s, x = {states[i][0]:.1f} m" for i in indices]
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
