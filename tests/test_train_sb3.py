"""python -m soppi_gym.train_sb3 with rl-zoo's conventions: per-(algo, env) hyperparameter files, EvalCallback on
a separate env, checkpoints, Monitor CSVs, TensorBoard, VecNormalize, angle features; and the SB3 agent's
seeded stochastic actions. Tiny sizes: a few hundred env steps."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_module

import soppi_gym  # noqa: F401
from soppi_gym.agents.sb3 import SB3Agent
from soppi_gym.envs.observation_features import AngleFeatures, angle_features
from soppi_gym.experiments.learning_curves import learning_curve_figure, read_evaluations, read_training_episodes
from soppi_gym.train_sb3 import HYPERPARAMS_DIR, hyperparameters, train


def _config(*overrides: str):
    with initialize_config_module("soppi_gym.hydra_configs", version_base="1.3"):
        return compose("train_sb3", overrides=list(overrides))


_TINY = ("total_timesteps=400", "algo_kwargs={learning_starts: 100, batch_size: 32}", "eval_freq=200",
         "checkpoint_freq=200", "env.kwargs.episode_seconds=1.0", "final_eval_episodes=1", "progress=false")


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("sac")
    return train(_config(*_TINY), out), out


def test_training_writes_rl_zoo_style_outputs(trained):
    summary, out = trained
    assert summary["train_env_steps"] == 400 and summary["train_seconds"] > 0 and summary["train_cpu_seconds"] > 0
    assert "rl-zoo3" in summary["source"]  # the entry's stated source
    for name in ("policy.json", "policy.pt", "vecnormalize.npz", "model.zip", "model_vecnormalize.pkl",
                 "best/policy.json", "eval/evaluations.npz", "learning_curve.csv", "train_result.json"):
        assert (out / name).is_file(), name
    assert len(list((out / "monitor").glob("*.monitor.csv"))) == 2  # the entry's 2 envs
    assert list((out / "checkpoints").glob("model_*_steps.zip"))
    assert list((out / "checkpoints").glob("model_vecnormalize_*_steps.pkl"))
    assert list((out / "tensorboard").rglob("events.out.tfevents.*"))
    evaluations = read_evaluations(out)
    np.testing.assert_array_equal(evaluations["env_steps"], [200, 400])
    assert np.all(np.diff(evaluations["wall_seconds"]) > 0)
    assert np.all(evaluations["mean_length"] == 50)  # 1 s episodes of 0.02 s
    assert json.loads((out / "train_result.json").read_text())["evaluations"][1]["env_steps"] == 400
    training = read_training_episodes(out)
    assert len(training["episode_return"]) == 8 and training["env_steps"][-1] == 400


def test_the_export_applies_the_angle_features_to_raw_observations(trained):
    _, out = trained
    data = json.loads((out / "policy.json").read_text())
    assert data["observation_features"] == {"angle_dims": [2]}
    agent = SB3Agent.load(out)
    model = SB3Agent.load(out / "model.zip", trust_pickle=True)  # SB3's own file: the features space
    assert agent.observation_space.shape == (4,) and model.observation_space.shape == (5,)
    raw = np.array([0.3, -0.1, 2.0 * math.pi + 0.4, 0.7])
    expected, _ = model.predict(angle_features(raw, [2]), deterministic=True)
    np.testing.assert_allclose(agent.predict(raw)[0], expected, rtol=1e-6)
    # θ and θ + 2π are one state for the policy
    np.testing.assert_allclose(agent.predict(raw - [0, 0, 2 * math.pi, 0])[0], expected, rtol=1e-5)
    env = gym.make("soppi_gym/CartPoleSwingUp-v0")
    obs, _ = env.reset(seed=0)
    action, _ = agent.predict(obs)
    assert env.action_space.contains(action.astype(np.float32))


def test_seeded_stochastic_actions_repeat_and_leave_torch_alone(trained):
    _, out = trained
    raw = np.array([0.0, 0.0, math.pi, 0.0])
    first = [SB3Agent.load(out, deterministic=False, seed=3).predict(raw)[0] for _ in range(2)]
    np.testing.assert_array_equal(first[0], first[1])
    agent = SB3Agent.load(out, deterministic=False, seed=3)
    sequence = [agent.predict(raw)[0] for _ in range(3)]
    assert not np.array_equal(sequence[0], sequence[1])  # the generator advances
    other = SB3Agent.load(out, deterministic=False, seed=4).predict(raw)[0]
    assert not np.array_equal(other, first[0])
    torch.manual_seed(0)
    before = torch.get_rng_state()
    agent.predict(raw)
    assert torch.equal(torch.get_rng_state(), before)
    with pytest.raises(ValueError, match="seed must be"):
        SB3Agent.load(out, seed=-1)


def test_a_crafted_observation_features_entry_is_refused(trained, tmp_path):
    _, out = trained
    for name in ("policy.json", "policy.pt", "vecnormalize.npz"):
        (tmp_path / name).write_bytes((out / name).read_bytes())
    for bad in ({"angle_dims": [9]}, {"angle_dims": "2"}, {"angle_dims": [2], "code": "x"}, [2]):
        data = json.loads((out / "policy.json").read_text())
        data["observation_features"] = bad
        (tmp_path / "policy.json").write_text(json.dumps(data))
        with pytest.raises(ValueError, match="observation_features"):
            SB3Agent.load(tmp_path)


def test_learning_curve_figure(trained, tmp_path):
    _, out = trained
    figure = learning_curve_figure([out], tmp_path / "curves.png", title="tiny")
    assert figure.stat().st_size > 10_000


def test_hyperparameter_files_state_their_source():
    for path in HYPERPARAMS_DIR.glob("*.yaml"):
        for env_name in ("cartpole_swingup", "inverted_pendulum"):
            entry = hyperparameters(path.stem, env_name)
            assert entry["source"] and entry["n_timesteps"] > 0, (path, env_name)


@pytest.mark.parametrize(("overrides", "match"), [
    (("algo=td3",), "no hyperparameter file"),
    (("env=hopper",), "no entry for env 'hopper'"),
    (("total_timesteps=0",), "total_timesteps"),
    (("n_envs=0",), "n_envs"),
    (("eval_freq=-1",), "eval_freq"),
    (("vec_env=threads",), "vec_env"),
    (("+hyperparams.env_wrapper={run: os}", "+hyperparams.n_timesteps=10"), "env_wrapper"),
    (("env.cost=numpy:sum",), "env.cost"),
])
def test_bad_settings_are_refused_by_name(overrides, match, tmp_path):
    with pytest.raises(ValueError, match=match):
        train(_config(*overrides), tmp_path)


def test_angle_features_wrapper():
    env = AngleFeatures(gym.make("soppi_gym/CartPoleSwingUp-v0"), [2])
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(obs, [0, 0, -1, 0, 0], atol=1e-12)
    assert env.observation_space.shape == (5,) and env.observation_space.contains(obs)
    with pytest.raises(ValueError, match="angle_dims"):
        AngleFeatures(gym.make("soppi_gym/CartPoleSwingUp-v0"), [4])


def test_the_app_runs_the_sb3_agent_as_configured(tmp_path):
    """The old app passed deterministic=False to every predict, so agent.deterministic=true still sampled."""
    from soppi_gym.experiments.app import run_experiment

    def actions(*overrides):
        with initialize_config_module("soppi_gym.hydra_configs", version_base="1.3"):
            cfg = compose("config", overrides=["agent=sb3", "episode_steps=20", "progress=false", *overrides])
        return np.array(run_experiment(cfg, tmp_path / "_".join(overrides))["series"]["action"])

    deterministic = [actions("agent.deterministic=true", f"seed={s}") for s in (0, 1)]
    np.testing.assert_array_equal(deterministic[0], deterministic[1])  # one start, one policy: one episode
    sampled = [actions("agent.deterministic=false", f"seed={s}") for s in (0, 1, 0)]
    assert not np.array_equal(sampled[0], sampled[1]) and not np.array_equal(sampled[0], deterministic[0])
    np.testing.assert_array_equal(sampled[0], sampled[2])  # seeded


def test_the_reward_clip_applies_to_training_envs_only():
    from soppi_gym.train_sb3 import _wrapper

    entry = {"env_wrapper": {"angle_features": [2], "clip_reward": {"min_reward": -50.0}}}
    training, dims = _wrapper(entry, training=True)
    evaluation, _ = _wrapper(entry, training=False)
    assert dims == [2]
    rewards = []
    for wrap in (training, evaluation):
        env = wrap(gym.make("soppi_gym/CartPoleSwingUp-v0"))
        env.reset(seed=0)
        rewards.append(env.step(np.array([10.0], dtype=np.float32))[1])
    assert rewards[0] == -50.0 and rewards[1] < -90.0  # hanging costs ~99 per step
    with pytest.raises(ValueError, match="clip_reward"):
        _wrapper({"env_wrapper": {"clip_reward": {"low": -1}}}, training=True)
