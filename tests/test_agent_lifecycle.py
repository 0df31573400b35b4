"""The agent lifecycle SB3 users expect (issue 18, section 3): ``save`` / ``load`` (a pickle-free ``.zip`` that
continues action for action), ``set_random_seed``, ``get_env``, Gymnasium's own vector envs as ``env``; and the
cart-pole's registered episode length and the LICENSE (section 4)."""

from __future__ import annotations

import json
import pickle
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import soppi_gym  # noqa: F401  (registers the envs)
from soppi_gym.agents.base import MPCAgent
from soppi_gym.agents.mpc import MPPIAgent, SOPPIAgent, SteinMPCAgent, SVGMPPIAgent, load_agent
from soppi_gym.agents.saving import DESCRIPTION_FILE, PLAN_STATES_FILE, SavedAgentError
from soppi_gym.core.task import get_planning_task
from soppi_gym.models.cartpole import CartPoleDynamics

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    tomllib = pytest.importorskip("tomli")

ROOT = Path(__file__).resolve().parent.parent
CARTPOLE = "soppi_gym/CartPoleSwingUp-v0"
PENDULUM = "InvertedPendulum-v5"
SMALL = {"num_samples": 8, "horizon": 4}
AGENT_CLASSES = [MPPIAgent, SOPPIAgent, SteinMPCAgent, SVGMPPIAgent]


def _run(agent: MPCAgent, env: gym.Env, observation: np.ndarray, steps: int) -> tuple[list[np.ndarray], np.ndarray]:
    actions = []
    for _ in range(steps):
        action, _ = agent.predict(observation)
        actions.append(action)
        observation, *_ = env.step(action)
    return actions, observation


def _cartpole_agent(cls: type[MPCAgent] = MPPIAgent, **kwargs) -> tuple[MPCAgent, gym.Env, np.ndarray]:
    env = gym.make(CARTPOLE)
    observation, _ = env.reset(seed=0)
    return cls(env, **{**SMALL, "seed": 3, **kwargs}), env, observation


def _cost(x_next: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    return (x_next**2).sum(-1) + 0.01 * (u**2).sum(-1)


def _other_cost(x_next: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    return (x_next**2).sum(-1) + 0.01 * (u**2).sum(-1)


# -- save / load ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("cls", AGENT_CLASSES, ids=lambda c: c.__name__)
def test_save_mid_episode_and_load_continue_bit_identically(cls, tmp_path):
    agent, env, observation = _cartpole_agent(cls)
    _, observation = _run(agent, env, observation, 3)
    path = agent.save(tmp_path / "agent", include_plan_states=True)
    assert path == tmp_path / "agent.zip"  # SB3's naming: .zip appended to a path without a suffix
    state = env.unwrapped.get_state()
    loaded = cls.load(tmp_path / "agent", env=gym.make(CARTPOLE))
    assert loaded.config == agent.config  # every field as resolved (the task's tuned σ, λ, the bounds)
    assert loaded._plan_states[0].step == 3
    expected, _ = _run(agent, env, observation, 4)
    env.unwrapped.set_state(state)
    actual, _ = _run(loaded, env, observation, 4)
    assert all(np.array_equal(a, b) for a, b in zip(expected, actual, strict=True))


def test_mujoco_agent_continues_bit_identically_on_a_replayed_env(tmp_path):
    env = gym.make(PENDULUM)
    observation, _ = env.reset(seed=4)
    agent = MPPIAgent(env, **SMALL, nthread=1, seed=1)
    before, observation = _run(agent, env, observation, 2)
    agent.save(tmp_path / "pendulum.zip", include_plan_states=True)
    expected, _ = _run(agent, env, observation, 3)
    replay = gym.make(PENDULUM)  # another env instance, brought to the same simulator state
    replayed, _ = replay.reset(seed=4)
    for action in before:
        replayed, *_ = replay.step(action)
    loaded = MPPIAgent.load(tmp_path / "pendulum.zip", env=replay)
    actual, _ = _run(loaded, replay, replayed, 3)
    assert all(np.array_equal(a, b) for a, b in zip(expected, actual, strict=True))


def test_save_without_plan_states_loads_fresh_plans_and_keeps_the_seed(tmp_path):
    agent, env, observation = _cartpole_agent(SOPPIAgent)
    agent.set_random_seed(11)
    _run(agent, env, observation, 2)
    agent.save(tmp_path / "agent.zip")
    with zipfile.ZipFile(tmp_path / "agent.zip") as archive:
        assert archive.namelist() == [DESCRIPTION_FILE]
    loaded = SOPPIAgent.load(tmp_path / "agent.zip", env=env)
    fresh = SOPPIAgent(env, **SMALL, seed=11)
    assert loaded._plan_states == []
    assert np.array_equal(loaded.predict(observation)[0], fresh.predict(observation)[0])


def test_saved_file_is_json_and_weights_only_tensors(tmp_path):
    agent, env, observation = _cartpole_agent(SVGMPPIAgent)
    _run(agent, env, observation, 1)
    path = agent.save(tmp_path / "agent.zip", include_plan_states=True)
    with zipfile.ZipFile(path) as archive:
        assert sorted(archive.namelist()) == [DESCRIPTION_FILE, PLAN_STATES_FILE]
        description = json.loads(archive.read(DESCRIPTION_FILE))
        tensors = torch.load(archive.open(PLAN_STATES_FILE), weights_only=True)
    assert description["config"]["num_samples"] == 8 and description["config"]["action_high"] == [10.0]
    assert description["task"]["env_id"] == CARTPOLE
    assert description["task"]["cost"] == {"name": "soppi_gym.costs.quadratic.QuadraticCost", "given": False}
    assert set(tensors) == {"0/nominal", "0/generator", "0/carry/guide"}
    assert all(isinstance(t, torch.Tensor) for t in tensors.values())


def test_save_is_atomic(tmp_path, monkeypatch):
    agent, env, observation = _cartpole_agent()
    _run(agent, env, observation, 1)
    path = agent.save(tmp_path / "agent.zip", include_plan_states=True)
    good = path.read_bytes()

    def crash(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(torch, "save", crash)
    with pytest.raises(RuntimeError, match="disk full"):
        agent.save(path, include_plan_states=True)
    assert path.read_bytes() == good  # the old file is untouched, and no temporary file is left behind
    assert sorted(p.name for p in tmp_path.iterdir()) == ["agent.zip"]


class _Payload:
    """A pickle that would create a file when unpickled."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def test_a_pickle_payload_is_refused_without_running_code(tmp_path):
    agent, env, observation = _cartpole_agent()
    _run(agent, env, observation, 1)
    path = agent.save(tmp_path / "agent.zip", include_plan_states=True)
    marker = tmp_path / "code_ran"
    crafted = tmp_path / "crafted.zip"
    with zipfile.ZipFile(path) as source, zipfile.ZipFile(crafted, "w") as target:
        target.writestr(DESCRIPTION_FILE, source.read(DESCRIPTION_FILE))
        with target.open(PLAN_STATES_FILE, "w") as handle:
            torch.save({"0/nominal": _Payload(marker)}, handle)
    with pytest.raises(ValueError, match=r"crafted\.zip.*weights_only"):
        MPPIAgent.load(crafted, env=env)
    plain = tmp_path / "plain.pkl"
    plain.write_bytes(pickle.dumps(_Payload(marker)))
    with pytest.raises(ValueError, match=r"plain\.pkl.*not a zip"):
        MPPIAgent.load(plain, env=env)
    assert not marker.exists()


def test_a_reference_path_the_file_names_is_never_trusted(tmp_path):
    agent, env, _ = _cartpole_agent()
    path = agent.save(tmp_path / "agent.zip")
    pickled = tmp_path / "model.zip"  # stands for an SB3 model.zip, which SB3 would unpickle
    with zipfile.ZipFile(pickled, "w") as archive:
        archive.writestr("data", "{}")
    with zipfile.ZipFile(path) as archive:
        description = json.loads(archive.read(DESCRIPTION_FILE))
    description["task"]["reference"] = {"path": str(pickled)}
    crafted = tmp_path / "crafted.zip"
    with zipfile.ZipFile(crafted, "w") as archive:
        archive.writestr(DESCRIPTION_FILE, json.dumps(description))
    with pytest.raises(ValueError, match=r"model\.zip.*pickled"):
        MPPIAgent.load(crafted, env=env, trust_pickle=True)  # trust goes to a reference= passed, not the file's


def test_bad_files_raise_value_errors_naming_the_file(tmp_path):
    agent, env, _ = _cartpole_agent(SOPPIAgent)
    path = agent.save(tmp_path / "soppi.zip")
    with pytest.raises(ValueError, match=r"missing\.zip.*does not exist"):
        MPPIAgent.load(tmp_path / "missing.zip", env=env)
    damaged = tmp_path / "damaged.zip"
    damaged.write_bytes(path.read_bytes()[:-40])
    with pytest.raises(ValueError, match=r"damaged\.zip"):
        SOPPIAgent.load(damaged, env=env)
    with pytest.raises(ValueError, match=r"soppi\.zip.* is a SOPPIAgent.*SOPPIAgent\.load"):
        MPPIAgent.load(path, env=env)
    assert type(load_agent(path, env=env)) is SOPPIAgent  # the class the file names
    with zipfile.ZipFile(path) as archive:
        description = json.loads(archive.read(DESCRIPTION_FILE))
    for name, change, message in [
        ("newer", {"format_version": 99}, r"format version 99.*newer soppi_gym"),
        ("other", {"format": "something.else/1"}, r"format must be 'soppi_gym.agent'"),
        ("field", {"config": {**description["config"], "warp_factor": 9}}, r"warp_factor"),
        ("value", {"config": {**description["config"], "num_samples": -1}}, r"num_samples"),
        ("task", {"task": {**description["task"], "nthread": "many"}}, r"task\.nthread must be int or null"),
    ]:
        broken = tmp_path / f"{name}.zip"
        with zipfile.ZipFile(broken, "w") as archive:
            archive.writestr(DESCRIPTION_FILE, json.dumps({**description, **change}))
        with pytest.raises(SavedAgentError, match=rf"{name}\.zip.*{message}"):
            SOPPIAgent.load(broken, env=env)
    not_json = tmp_path / "not_json.zip"
    with zipfile.ZipFile(not_json, "w") as archive:
        archive.writestr(DESCRIPTION_FILE, "{not json")
    with pytest.raises(ValueError, match=r"not_json\.zip.*not valid JSON"):
        SOPPIAgent.load(not_json, env=env)


def test_load_checks_the_env(tmp_path):
    agent, _, _ = _cartpole_agent()
    path = agent.save(tmp_path / "agent.zip")
    with pytest.raises(ValueError, match=r"agent\.zip.*'soppi_gym/CartPoleSwingUp-v0'.*'InvertedPendulum-v5'"):
        MPPIAgent.load(path, env=gym.make(PENDULUM), nthread=1)
    with pytest.raises(ValueError, match=r"agent\.zip.*saved for the env 'soppi_gym/CartPoleSwingUp-v0'.*env="):
        MPPIAgent.load(path)
    with pytest.warns(UserWarning, match=r"constructor arguments differ.*episode_seconds"):
        MPPIAgent.load(path, env=gym.make(CARTPOLE, episode_seconds=5.0))


def test_own_model_and_cost_are_passed_again_and_their_names_checked(tmp_path):
    agent = MPPIAgent(model=CartPoleDynamics(), cost=_cost, action_space=gym.spaces.Box(-10, 10, (1,)), **SMALL)
    x0 = np.array([0.0, 0.0, 3.0, 0.0])
    agent.predict(x0)
    path = agent.save(tmp_path / "own.zip", include_plan_states=True)
    with pytest.raises(ValueError, match=r"own\.zip.*own cost '.*test_agent_lifecycle\._cost'.*pass cost="):
        MPPIAgent.load(path, model=CartPoleDynamics())
    with pytest.raises(ValueError, match=r"own\.zip.*own model '.*CartPoleDynamics'.*pass model="):
        MPPIAgent.load(path, cost=_cost)
    with pytest.warns(UserWarning, match=r"own\.zip.*cost was '.*\._cost', the cost now is '.*\._other_cost'"):
        MPPIAgent.load(path, model=CartPoleDynamics(), cost=_other_cost)
    loaded = MPPIAgent.load(path, model=CartPoleDynamics(), cost=_cost)
    assert loaded.get_env() is None and loaded.action_space == agent.action_space  # the spaces come from the file
    assert np.array_equal(loaded.predict(x0)[0], agent.predict(x0)[0])


# -- set_random_seed and get_env ------------------------------------------------------------------------------------
def test_set_random_seed_reseeds_fresh_plans_and_reset_returns_to_the_config_seed():
    agent, env, observation = _cartpole_agent(seed=0)
    first = agent.predict(observation)[0]
    seven = MPPIAgent(env, **SMALL, seed=7).predict(observation)[0]
    assert not np.array_equal(first, seven)
    agent.set_random_seed(7)
    assert np.array_equal(agent.predict(observation)[0], seven)  # the warm start is forgotten too
    agent.set_random_seed(None)  # as SB3: nothing happens
    assert agent._plan_states[0].step == 1
    agent.reset()
    assert np.array_equal(agent.predict(observation)[0], first)
    with pytest.raises(ValueError, match="seed must be an integer"):
        agent.set_random_seed(1.5)


def test_get_env_returns_the_env_the_agent_was_built_with():
    agent, env, _ = _cartpole_agent()
    assert agent.get_env() is env
    assert MPPIAgent(model=CartPoleDynamics(), cost=_cost, noise_sigma=1.0, **SMALL).get_env() is None


# -- Gymnasium's vector envs ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", [CARTPOLE, PENDULUM])
def test_gymnasium_sync_vector_env_plans_each_sub_env_from_its_own_state(env_id):
    options = {"nthread": 1} if env_id == PENDULUM else {}
    vector = gym.make_vec(env_id, num_envs=2)
    observations, _ = vector.reset(seed=[0, 5])
    if env_id == CARTPOLE:  # its reset is deterministic: take the sub-envs apart
        observations, *_ = vector.step(np.array([[10.0], [-10.0]], dtype=np.float32))
    agent = MPPIAgent(vector, **SMALL, seed=2, **options)
    assert agent.get_env() is vector and agent.observation_space == vector.single_observation_space
    actions, _ = agent.predict(observations)
    assert actions.shape == (2, 1)
    for i, sub_env in enumerate(vector.envs):
        alone = MPPIAgent(sub_env, **SMALL, seed=2 + i, **options)  # env i of a batch is seeded seed + i
        assert np.array_equal(alone.predict(observations[i])[0], actions[i])
    assert not np.array_equal(actions[0], actions[1])
    vector.close()


def test_gymnasium_async_vector_env_is_refused_naming_sync_mode():
    vector = gym.make_vec(CARTPOLE, num_envs=1, vectorization_mode="async")
    try:
        with pytest.raises(TypeError, match=r"AsyncVectorEnv.*other processes.*vectorization_mode=\"sync\""):
            get_planning_task(vector)
        with pytest.raises(TypeError, match=r"vectorization_mode=\"sync\""):
            MPPIAgent(vector, **SMALL)
    finally:
        vector.close()


def test_vector_env_agent_saves_and_loads(tmp_path):
    vector = gym.make_vec(CARTPOLE, num_envs=2)
    observations, _ = vector.reset(seed=0)
    agent = MPPIAgent(vector, **SMALL)
    agent.predict(observations)
    agent.save(tmp_path / "vector.zip", include_plan_states=True)
    loaded = MPPIAgent.load(tmp_path / "vector.zip", env=vector)
    assert np.array_equal(loaded.predict(observations)[0], agent.predict(observations)[0])
    vector.close()


# -- section 4: the cart-pole's registered episode length, the LICENSE ----------------------------------------------
def test_cartpole_registers_its_episode_length_and_keeps_it():
    assert gym.spec(CARTPOLE).max_episode_steps == 500
    env = gym.make(CARTPOLE)
    assert env.spec.max_episode_steps == 500
    env.reset(seed=0)
    steps, truncated = 0, False
    while not truncated:
        *_, terminated, truncated, _ = env.step(np.zeros(1, dtype=np.float32))
        steps += 1
        assert not terminated
    assert steps == 500  # 10 s at dt 0.02 s, as the env's own episode_seconds says


def test_license_is_mit_as_the_package_metadata_says():
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("MIT License") and "Copyright (c) 2026 soppi_gym contributors" in text
    assert tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["license"] == "MIT"


# -- the logger (SB3's configure logger) ----------------------------------------------------------------------
def test_the_agent_logs_each_step_to_an_sb3_logger(tmp_path):
    from stable_baselines3.common.logger import configure

    env = gym.make(CARTPOLE)
    agent = SOPPIAgent(env, seed=0, **SMALL)
    agent.set_logger(configure(str(tmp_path), ["csv", "tensorboard"]))
    assert agent.logger is not None
    observation, _ = env.reset(seed=0)
    _run(agent, env, observation, 4)
    agent.logger.close()
    import csv

    with open(tmp_path / "progress.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 4
    for key in ("plan/ms", "plan/temperature", "plan/ess", "plan/driving_step", "plan/repulsive_step"):
        values = [float(row[key]) for row in rows]
        assert all(np.isfinite(values)), key
    assert float(rows[0]["plan/ess"]) >= 1.0  # an ESS, not a fraction
    assert list(tmp_path.glob("events.out.tfevents.*"))


def test_without_dump_every_step_the_caller_adds_values_and_dumps(tmp_path):
    from stable_baselines3.common.logger import configure

    env = gym.make(CARTPOLE)
    agent = MPPIAgent(env, seed=0, **SMALL)
    logger = configure(str(tmp_path), ["csv"])
    agent.set_logger(logger, dump_every_step=False)
    observation, _ = env.reset(seed=0)
    agent.predict(observation)
    assert (tmp_path / "progress.csv").read_text() == ""  # nothing dumped by the agent
    logger.record("env/cost", 1.5)
    logger.dump(0)
    logger.close()
    text = (tmp_path / "progress.csv").read_text()
    assert "env/cost" in text and "plan/ess" in text
    agent.set_logger(None)
    agent.predict(observation)  # no logger: nothing is recorded
    with pytest.raises(ValueError, match="logger must be an SB3 logger"):
        agent.set_logger("tensorboard")


# -- evaluate_agent: evaluate_policy with progress bars and seeded resets --------------------------------------
def test_evaluate_agent_matches_the_episodes_and_shows_progress(capsys):
    from soppi_gym import evaluate_agent

    env = gym.make(CARTPOLE, episode_seconds=0.1)
    agent = MPPIAgent(env, seed=0, **SMALL)
    returns, lengths = evaluate_agent(agent, env, n_eval_episodes=2, return_episode_rewards=True)
    assert lengths == [5, 5] and len(returns) == 2
    agent.reset()  # the same plans' seeds again
    mean, std = evaluate_agent(agent, env, n_eval_episodes=2, progress=False)
    assert mean == pytest.approx(np.mean(returns)) and std == pytest.approx(np.std(returns))
    assert "episodes" in capsys.readouterr().err  # the progress bar of the first call
    with pytest.raises(ValueError, match="n_eval_episodes"):
        evaluate_agent(agent, env, n_eval_episodes=0)
