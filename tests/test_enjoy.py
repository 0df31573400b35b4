"""Videos of agents and of recorded runs (``python -m soppi_gym.enjoy``) and the strips of
``python -m soppi_gym.experiments.render``: real agents, records made by the app, tiny sizes."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import gymnasium as gym
import imageio.v2 as imageio_v2
import imageio.v3 as imageio_v3
import numpy as np
import pytest
from hydra import compose, initialize_config_module

import soppi_gym
from soppi_gym.agents import MPPIAgent
from soppi_gym.enjoy import enjoy, main, resolve_env
from soppi_gym.envs import CartPoleSwingUpEnv
from soppi_gym.experiments import render
from soppi_gym.experiments.app import run_experiment
from soppi_gym.experiments.render import (
    VideoWriter,
    draw_caption,
    gif_stride,
    make_render_env,
    time_caption,
    time_decimals,
)
from soppi_gym.experiments.results import write_json_atomic

WALKER_EXPORT = Path(soppi_gym.__file__).parent / "assets" / "reference" / "walker2d"
TINY = ["agent=mppi", "agent.num_samples=16", "agent.horizon=5", "episode_steps=3", "progress=false"]


def _compose(overrides):
    with initialize_config_module(config_module="soppi_gym.hydra_configs", version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


def _decode(path: Path) -> np.ndarray:
    """All frames [N, H, W, 3] of an MP4 or GIF."""
    if path.suffix == ".gif":
        return imageio_v3.imread(path, index=None)[..., :3]
    with imageio_v2.get_reader(path, format="FFMPEG") as reader:
        return np.stack([frame for frame in reader])


def _mujoco_renders() -> str | None:
    """None when MuJoCo renders offscreen here, else why not."""
    try:
        env = make_render_env({"id": "InvertedPendulum-v5"}, width=32, height=32)
        env.reset(seed=0)
        frame = env.render()
        env.close()
    except Exception as error:  # no EGL/OSMesa: any failure of the GL stack
        return f"MuJoCo cannot render offscreen here (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): {error}"
    return None if frame is not None and frame.shape == (32, 32, 3) else "MuJoCo rendered no frame"


NO_GL = _mujoco_renders()
needs_gl = pytest.mark.skipif(NO_GL is not None, reason=str(NO_GL))


@pytest.fixture(scope="module")
def cartpole_record(tmp_path_factory) -> Path:
    """The folder of a real 3-step cart-pole MPPI run of the app."""
    folder = tmp_path_factory.mktemp("cartpole_run")
    run_experiment(_compose(TINY), folder)
    return folder


@pytest.fixture(scope="module")
def cartpole_agent(tmp_path_factory) -> Path:
    """A saved MPPI agent of the cart-pole (``agent.save``)."""
    env = gym.make("soppi_gym/CartPoleSwingUp-v0")
    return MPPIAgent(env, num_samples=16, horizon=5, seed=3).save(tmp_path_factory.mktemp("agent") / "mppi")


# -- the cart-pole: agents and records --------------------------------------------------------------------------
@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_video_of_a_saved_mppi_agent_on_the_cartpole(cartpole_agent, tmp_path, suffix):
    out = tmp_path / f"clip{suffix}"
    video = enjoy([str(cartpole_agent), "--steps", "3", "--width", "64", "--height", "48", "--out", str(out),
                   "--no-progress"])
    frames = _decode(out)
    assert video.path == out and video.source == "agent" and video.frames == 4 and video.steps == 3
    assert frames.shape == (4, 48, 64, 3) and video.size == (64, 48)
    assert video.fps == 50.0  # real time: the env's 1 / dt
    assert not list(tmp_path.glob(".*partial*"))  # the temporary file was renamed
    if suffix == ".gif":
        assert imageio_v3.immeta(out, index=1)["duration"] == 20  # ms: 1 / 50 s


def test_a_saved_agent_runs_on_the_env_it_names_or_on_env(cartpole_agent, tmp_path):
    # no --env: the saved env id; --env: an app env config or a registered id
    default = enjoy([str(cartpole_agent), "--steps", "2", "--out", str(tmp_path / "a.gif"), "--no-progress"])
    with pytest.warns(UserWarning, match=r"constructor arguments differ \(episode_seconds: saved None, now 10.0\)"):
        named = enjoy([str(cartpole_agent), "--env", "cartpole_swingup", "--steps", "2",
                       "--out", str(tmp_path / "b.gif"), "--no-progress"])
    assert default.size == named.size == (600, 400)  # the cart-pole's default frame
    assert np.array_equal(_decode(tmp_path / "a.gif"), _decode(tmp_path / "b.gif"))  # same seed, same frames
    with pytest.raises(ValueError, match="saved for the env 'soppi_gym/CartPoleSwingUp-v0'"):
        enjoy([str(cartpole_agent), "--env", "soppi_gym/PointMassObstacle-v0", "--steps", "1",
               "--out", str(tmp_path / "c.gif"), "--no-progress"])


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_video_of_a_cartpole_record(cartpole_record, tmp_path, suffix):
    out = tmp_path / f"run{suffix}"
    video = enjoy([str(cartpole_record / "result.json"), "--out", str(out), "--width", "64", "--height", "48",
                   "--no-progress"])
    assert video.source == "record states" and video.frames == 4  # the initial state and the 3 recorded ones
    assert _decode(out).shape == (4, 48, 64, 3)


def test_replaying_a_records_actions_draws_its_states(cartpole_record, tmp_path):
    states = enjoy([str(cartpole_record), "--out", str(tmp_path / "s.gif"), "--no-progress"])
    actions = enjoy([str(cartpole_record), "--replay", "actions", "--out", str(tmp_path / "a.gif"), "--no-progress"])
    assert states.path == tmp_path / "s.gif" and actions.source == "record actions" and actions.deviation == 0.0
    assert np.array_equal(_decode(tmp_path / "s.gif"), _decode(tmp_path / "a.gif"))


def test_a_record_video_goes_beside_the_record_by_default(cartpole_record):
    video = enjoy([str(cartpole_record), "--steps", "1", "--no-progress"])
    assert video.path == cartpole_record / "video.mp4" and video.frames == 2
    video.path.unlink()


def test_frames_are_captioned_with_their_time(cartpole_record, tmp_path):
    enjoy([str(cartpole_record), "--out", str(tmp_path / "c.mp4"), "--no-progress"])
    enjoy([str(cartpole_record), "--out", str(tmp_path / "n.mp4"), "--no-caption", "--no-progress"])
    captioned, plain = (_decode(tmp_path / name).astype(float) for name in ("c.mp4", "n.mp4"))
    corner = (slice(0, 30), slice(0, 120))
    assert all(np.abs(c[corner] - p[corner]).mean() > 10 for c, p in zip(captioned, plain, strict=True))
    assert np.abs(captioned[1][corner] - captioned[2][corner]).mean() > 1  # t = 0.02 s, t = 0.04 s
    assert np.abs(captioned[:, 100:] - plain[:, 100:]).mean() < 1  # the caption stays in its corner
    frame = np.full((48, 64, 3), 255, np.uint8)
    assert draw_caption(frame, "t = 0.02 s").shape == frame.shape and draw_caption(frame, "t").min() < 100


def test_steps_seconds_and_every_choose_the_frames(cartpole_agent, tmp_path):
    by_seconds = enjoy([str(cartpole_agent), "--seconds", "0.1", "--every", "2", "--width", "32", "--height", "32",
                        "--out", str(tmp_path / "s.mp4"), "--no-progress"])
    assert by_seconds.steps == 4 and by_seconds.frames == 3 and by_seconds.fps == 25.0  # steps 0, 2, 4 in real time
    fast = enjoy([str(cartpole_agent), "--steps", "2", "--fps", "10", "--out", str(tmp_path / "f.gif"),
                  "--no-progress"])
    assert fast.fps == 10.0 and imageio_v3.immeta(tmp_path / "f.gif", index=1)["duration"] == 100


# -- the point mass: its own frame size ----------------------------------------------------------------------------
def test_point_mass_videos_keep_its_own_size_and_refuse_a_size(tmp_path):
    env = gym.make("soppi_gym/PointMassGap-v0")
    path = MPPIAgent(env, num_samples=16, horizon=5).save(tmp_path / "gap")
    video = enjoy([str(path), "--steps", "2", "--out", str(tmp_path / "g.gif"), "--no-progress"])
    assert video.size == (360, 240) and video.fps == 10.0 and video.frames == 3  # saved course="gap" given back
    with pytest.raises(ValueError, match=r"width/height: the env 'soppi_gym/PointMassGap-v0' takes no frame size"):
        enjoy([str(path), "--steps", "1", "--width", "64", "--out", str(tmp_path / "h.gif"), "--no-progress"])


# -- errors ----------------------------------------------------------------------------------------------------------
def test_clear_errors_for_missing_or_unknown_sources_and_options(tmp_path, cartpole_record, capsys):
    with pytest.raises(ValueError, match=r"SOURCE '.*nothere' does not exist; expected a run record"):
        enjoy([str(tmp_path / "nothere")])
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(ValueError, match=r"has the suffix '\.txt'"):
        enjoy([str(tmp_path / "notes.txt")])
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match=r"is a folder without result\.json or policy\.json"):
        enjoy([str(tmp_path / "empty")])
    (tmp_path / "bad.zip").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="is not a readable zip archive"):
        enjoy([str(tmp_path / "bad.zip")])
    with pytest.raises(SystemExit):
        enjoy([str(cartpole_record), "--out", str(tmp_path / "clip.avi")])
    assert "must end in .mp4 or .gif" in capsys.readouterr().err
    with pytest.raises(ValueError, match="--seed: a record replays its own run"):
        enjoy([str(cartpole_record), "--seed", "1", "--out", str(tmp_path / "x.gif")])
    with pytest.raises(ValueError, match=r"--env 'nope' is neither an env config of the app \(cartpole_swingup"):
        resolve_env("nope")
    assert main([str(tmp_path / "nothere")]) == 2
    assert "error: SOURCE" in capsys.readouterr().err
    assert not list(tmp_path.glob("*.gif")) and not list(tmp_path.glob(".*partial*"))
    with pytest.raises(ValueError, match=r"path 'v\.avi' must end in \.mp4 or \.gif"):
        VideoWriter("v.avi", 10)
    with pytest.raises(ValueError, match="a GIF plays at most 50 frames per second"):
        VideoWriter(tmp_path / "v.gif", 125)


def test_an_sb3_export_without_its_env_asks_for_env(tmp_path):
    folder = tmp_path / "policy"
    shutil.copytree(WALKER_EXPORT, folder, ignore=shutil.ignore_patterns("train_result.json"))
    with pytest.raises(ValueError, match="without the env it was trained on: pass --env"):
        enjoy([str(folder), "--out", str(tmp_path / "w.mp4")])


def test_a_record_from_elsewhere_does_not_run_its_code(tmp_path, cartpole_record, capsys):
    record = json.loads((cartpole_record / "result.json").read_text())
    for name, env in (("target", {**record["config"]["env"],
                                  "kwargs": {"x": {"_target_": "builtins.print", "_args_": ["PWNED"]}}}),
                      ("cost", {**record["config"]["env"], "cost": "builtins:print"}),
                      ("module", {**record["config"]["env"], "id": "os:system"})):
        evil = {**record, "config": {**record["config"], "env": env}}
        write_json_atomic(tmp_path / name / "result.json", evil)
        with pytest.raises(ValueError, match="pass --trust if you trust the file"):
            enjoy([str(tmp_path / name), "--no-progress"])
    assert "PWNED" not in capsys.readouterr().out and not list(tmp_path.rglob("*.mp4"))


def test_video_writer_leaves_no_file_when_a_run_fails(tmp_path):
    out = tmp_path / "v.mp4"
    with pytest.raises(RuntimeError), VideoWriter(out, 10) as writer:
        writer.append(np.zeros((16, 16, 3), np.uint8))
        raise RuntimeError("planner failed")
    assert not out.exists() and not list(tmp_path.iterdir())
    with VideoWriter(out, 10) as writer:  # odd sizes are padded by a pixel for H.264
        for value in (0, 128, 255):
            writer.append(np.full((47, 63, 3), value, np.uint8))
    assert _decode(out).shape == (3, 48, 64, 3)
    with (pytest.raises(ValueError, match="frame 1 is 8×8, the video's frames are 16×16"),
          VideoWriter(tmp_path / "w.gif", 10) as writer):
        writer.append(np.zeros((16, 16, 3), np.uint8))
        writer.append(np.zeros((8, 8, 3), np.uint8))
    assert not (tmp_path / "w.gif").exists()


# -- captions and GIF timing -------------------------------------------------------------------------------------
def test_time_captions_keep_frames_apart():
    assert [time_decimals(s) for s in (0.02, 0.008, 0.1, 0.04, 0.5, 0.016, 1.0, 2.5)] == [2, 3, 1, 2, 1, 3, 1, 1]
    assert time_caption(0.008, time_decimals(0.008)) == "t = 0.008 s"
    for spacing in (0.008, 0.02, 0.024, 0.1, 0.3):
        captions = [time_caption(k * spacing, time_decimals(spacing)) for k in range(200)]
        assert len(set(captions)) == len(captions), spacing
    with pytest.raises(ValueError, match="spacing must be"):
        time_decimals(0.0)


def test_gif_stride_plays_in_real_time():
    # 1/fps · stride must be a whole number of hundredths of a second, at least two
    assert [gif_stride(f) for f in (50, 25, 10, 4, 125, 60, 100)] == [1, 1, 1, 1, 5, 3, 2]


# -- the cart-pole's frame size and the strips (old code: render passed width/height to every env) --------------
def test_cartpole_renders_at_the_size_asked_for():
    env = gym.make("soppi_gym/CartPoleSwingUp-v0", render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (48, 64, 3) and frame.min() < 100 < frame.max()
    env.close()
    with pytest.raises(ValueError, match=r"width must be an integer number of pixels in \[16, 8192\]"):
        CartPoleSwingUpEnv(width=0)
    with pytest.raises(ValueError, match="height must be"):
        CartPoleSwingUpEnv(height=2.5)


def test_render_strip_of_a_cartpole_record(cartpole_record, tmp_path):
    """Old code: TypeError "CartPoleSwingUpEnv.__init__() got an unexpected keyword argument 'width'"."""
    path = render.main([str(cartpole_record / "result.json"), "--frames", "3", "--out", str(tmp_path / "s.png")])
    assert path.stat().st_size > 1000


def _walker_record(tmp_path: Path) -> Path:
    env = gym.make("soppi_gym/Walker2dStairs-v0")
    env.reset(seed=0)
    base = env.unwrapped
    states, times = [], []
    for i in range(5):
        env.step(np.zeros(6))
        states.append(np.concatenate([base.data.qpos, base.data.qvel, base.data.act]))
        times.append((i + 1) * base.dt)
    record = {"status": "complete", "label": "zeros", "seed": 0, "dt": base.dt, "metrics": {},
              "config": {"agent": {"name": "mppi"},
                         "env": {"name": "walker2d_stairs", "id": "soppi_gym/Walker2dStairs-v0", "kwargs": None}},
              "series": {"state": np.array(states).tolist(), "t": times}}
    return write_json_atomic(tmp_path / "result.json", record)


@needs_gl
def test_walker_strip_captions_tell_the_frames_apart(tmp_path, monkeypatch):
    """Old code: every caption of a short walker strip read "t = 0.0 s" (0.008 s steps at one decimal)."""
    captured = {}
    monkeypatch.setattr(render, "save_strip", lambda frames, captions, path, title="": captured.update(
        frames=frames, captions=captions) or Path(path))
    render.main([str(_walker_record(tmp_path)), "--frames", "3"])
    times = [caption.split(",")[0] for caption in captured["captions"]]
    assert times == ["t = 0.008 s", "t = 0.024 s", "t = 0.040 s"]
    assert captured["frames"][0].shape == (240, 320, 3)


# -- MuJoCo ----------------------------------------------------------------------------------------------------------
@needs_gl
def test_video_of_an_inverted_pendulum_record_and_agent(tmp_path):
    run_experiment(_compose([*TINY, "env=inverted_pendulum"]), tmp_path / "run")
    video = enjoy([str(tmp_path / "run"), "--width", "64", "--height", "48", "--out", str(tmp_path / "r.mp4"),
                   "--no-progress"])
    assert video.source == "record states" and video.fps == pytest.approx(25.0)
    assert _decode(tmp_path / "r.mp4").shape == (4, 48, 64, 3)
    replay = enjoy([str(tmp_path / "run"), "--replay", "actions", "--width", "64", "--height", "48",
                    "--out", str(tmp_path / "a.gif"), "--no-progress"])
    assert replay.deviation is not None and replay.deviation < 1e-9
    env = gym.make("InvertedPendulum-v5")
    agent = MPPIAgent(env, num_samples=16, horizon=5, seed=0).save(tmp_path / "pendulum")
    video = enjoy([str(agent), "--steps", "2", "--width", "64", "--height", "48", "--out", str(tmp_path / "p.gif"),
                   "--no-progress"])
    assert _decode(tmp_path / "p.gif").shape == (3, 48, 64, 3)
    with pytest.raises(ValueError, match=r"camera 'nope': the model of 'InvertedPendulum-v5' has no such camera"):
        enjoy([str(agent), "--steps", "1", "--camera", "nope", "--out", str(tmp_path / "n.gif"), "--no-progress"])


@needs_gl
def test_video_of_the_shipped_walker_gait_on_the_env_it_was_trained_on(tmp_path):
    # the export's train_result.json names Walker2d-v5; the tracking camera follows the torso
    video = enjoy([str(WALKER_EXPORT), "--steps", "10", "--every", "5", "--width", "64", "--height", "48",
                   "--out", str(tmp_path / "w.gif"), "--no-progress"])
    assert video.source == "sb3" and video.frames == 3 and video.fps == pytest.approx(25.0)  # 125 steps/s, every 5th
    assert _decode(tmp_path / "w.gif").shape == (3, 48, 64, 3)
    assert not list(WALKER_EXPORT.glob("*.gif")) and not list(WALKER_EXPORT.glob("*.mp4"))
