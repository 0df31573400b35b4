"""Issue 16 §4: plan states, hyperparameters, observations and env actions are checked where they enter;
copied agents on MuJoCo envs continue exactly; the rollout pool's destructor is silent at exit."""

import copy
import dataclasses
import math
import pickle
import subprocess
import sys
import textwrap
import time

import gymnasium as gym
import numpy as np
import pytest
import torch

import soppi_gym  # noqa: F401  (registers the envs)
from soppi_gym import AGENTS, make_agent
from soppi_gym.core import MPPIConfig, SOPPIConfig, SteinMPCConfig, SVGMPPIConfig
from soppi_gym.core.types import MAX_ITERATIONS
from soppi_gym.models import CartPoleParams

ENV_ID = "soppi_gym/CartPoleSwingUp-v0"
TINY = {"num_samples": 8, "horizon": 4, "seed": 0}
NAMES = sorted(AGENTS)


@pytest.fixture(scope="module")
def env():
    return gym.make(ENV_ID)


def _state_of(name, env, **overrides):
    agent = make_agent(name, env, **{**TINY, **overrides})
    obs, _ = env.reset(seed=0)
    _, state = agent.predict(obs)
    return agent, obs, state


# -- plan states ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", NAMES)
def test_nan_nominal_in_a_passed_state_is_refused(name, env):
    agent, obs, state = _state_of(name, env)
    state[0].nominal[..., 0] = math.nan  # old code: a NaN action
    with pytest.raises(ValueError, match=r"state\[0\].*NaN or inf"):
        agent.predict(obs, state=state)


@pytest.mark.parametrize("name", NAMES)
def test_state_of_another_horizon_is_refused(name, env):
    agent, obs, _ = _state_of(name, env)
    _, _, other = _state_of(name, env, horizon=6)  # old code: a shape error deep inside (Stein MPC: planned)
    with pytest.raises(ValueError, match=r"state\[0\]\.nominal has shape"):
        agent.predict(obs, state=other)


@pytest.mark.parametrize("name", NAMES)
def test_state_of_another_planner_is_refused(name, env):
    agent, obs, _ = _state_of(name, env)
    other_name = "soppi" if name == "mppi" else "mppi"
    _, _, other = _state_of(other_name, env)
    with pytest.raises(ValueError, match=r"state\[0\] was made by a"):
        agent.predict(obs, state=other)


@pytest.mark.parametrize("name", NAMES)
def test_state_of_another_dtype_is_refused(name, env):
    agent, obs, _ = _state_of(name, env)
    _, _, other = _state_of(name, env, dtype="float64")
    with pytest.raises(ValueError, match=r"state\[0\]\.nominal is torch.float64"):
        agent.predict(obs, state=other)


def test_nan_guide_and_unknown_carry_are_refused(env):
    agent, obs, state = _state_of("svg_mppi", env)
    bad = dataclasses.replace(state[0], carry={"guide": torch.full_like(state[0].carry["guide"], math.inf)})
    with pytest.raises(ValueError, match="NaN or inf"):
        agent.predict(obs, state=(bad,))
    mppi, _, mppi_state = _state_of("mppi", env)
    extra = dataclasses.replace(mppi_state[0], carry={"guide": mppi_state[0].nominal.clone()})
    with pytest.raises(ValueError, match=r"carry has entries \['guide'\]"):
        mppi.predict(obs, state=(extra,))


@pytest.mark.parametrize("state", [object(), "state", {"a": 1}, 3])
def test_state_that_is_no_sequence_of_plan_states_is_refused(state, env):
    agent, obs, _ = _state_of("mppi", env)
    with pytest.raises(ValueError, match="state"):
        agent.predict(obs, state=state)


def test_planner_plan_checks_its_state_too(env):
    agent, _, _ = _state_of("stein_mpc", env)
    _, _, other = _state_of("stein_mpc", env, num_particles=2)
    with pytest.raises(ValueError, match=r"plan_state\.nominal has shape \(2, 4, 1\)"):
        agent.planner.plan(torch.zeros(4), other[0])
    with pytest.raises(ValueError, match="seed must be an integer"):
        agent.planner.initial_state(seed=2**70)


# -- hyperparameters ----------------------------------------------------------------------------------------
@pytest.mark.parametrize(("field", "value"), [
    ("noise_sigma", "1"), ("noise_sigma", 1 + 1j), ("noise_sigma", ["1", 2.0]), ("noise_sigma", [True]),
    ("action_low", "-1"), ("action_high", np.complex128(1)),
    ("seed", 2**70), ("seed", -(2**63) - 1), ("seed", True), ("seed", 1.0),
    ("device", "bogus"), ("device", "meta"), ("device", 3),
])
def test_bad_field_is_refused_when_the_config_is_built(field, value):
    with pytest.raises((ValueError, TypeError), match=field) as error:
        MPPIConfig(**{field: value})
    if field == "device":
        assert "'cpu'" in str(error.value)
    if field == "seed":
        assert "2**64 - 1" in str(error.value)


@pytest.mark.skipif(torch.cuda.is_available(), reason="this check is about a CPU-only torch")
def test_cuda_device_on_a_cpu_only_torch_is_refused():
    with pytest.raises(ValueError, match=r"device='cuda'.*torch.cuda.is_available\(\) is False.*'cpu'"):
        MPPIConfig(device="cuda")


def test_numpy_integer_seed_is_accepted_as_int(env):
    config = MPPIConfig(seed=np.int64(3))
    assert config.seed == 3 and type(config.seed) is int
    assert MPPIConfig(device=torch.device("cpu")).device == "cpu"
    # env i of a batch gets (seed + i) mod 2**64: the largest seed still plans a batch
    agent = make_agent("mppi", env, **{**TINY, "seed": 2**64 - 1})
    actions, _ = agent.predict(np.zeros((2, 4)))
    assert np.all(np.isfinite(actions))


@pytest.mark.parametrize(("config_class", "field"), [
    (SOPPIConfig, "svgd_steps"), (SteinMPCConfig, "iterations"), (SVGMPPIConfig, "guide_iterations"),
])
def test_iteration_counts_have_an_upper_bound(config_class, field):
    config_class(**{field: MAX_ITERATIONS})
    with pytest.raises(ValueError, match=rf"{field} must be an integer in \[\d, {MAX_ITERATIONS}\]"):
        config_class(**{field: MAX_ITERATIONS + 1})


@pytest.mark.parametrize(("name", "sizes"), [
    ("mppi", {"num_samples": 10**9, "horizon": 10**4}),
    ("soppi", {"num_samples": 10**7, "horizon": 2}),  # the exact kernel's K×K buffer alone: ~800 TB
    ("stein_mpc", {"num_samples": 10**9, "horizon": 10**4, "num_particles": 2}),
    ("svg_mppi", {"num_samples": 8, "guide_samples": 10**9, "horizon": 10**4}),
])
def test_sizes_that_cannot_fit_fail_fast_with_the_estimate(name, sizes, env):
    start = time.perf_counter()
    with pytest.raises(ValueError, match=r"an estimated \d+ bytes .* of memory"):
        make_agent(name, env, **sizes)
    assert time.perf_counter() - start < 2.0


def test_cartpole_params_refuse_bools():
    with pytest.raises(ValueError, match="cart_mass"):
        CartPoleParams(cart_mass=True)


# -- observations, episode starts and env actions ---------------------------------------------------------
@pytest.mark.parametrize("observation", [
    np.array(["0.0", "0.0", "3.1", "0.0"]), ["0", "0", "3", "0"], np.array([0, 0, 3 + 1j, 0]),
    np.array([0, 0, 3, 0], dtype=object).astype(str),
])
def test_numeric_strings_and_complex_observations_are_refused(observation, env):
    agent = make_agent("mppi", env, **TINY)
    with pytest.raises(ValueError, match="observation must be a numeric array"):
        agent.predict(observation)


@pytest.mark.parametrize("episode_start", [np.array(["False"]), np.array([math.nan]), np.array([0.5]), [2]])
def test_bad_episode_start_is_refused(episode_start, env):
    agent = make_agent("mppi", env, **TINY)
    with pytest.raises(ValueError, match="episode_start"):
        agent.predict(np.zeros(4), episode_start=episode_start)


def test_cartpole_refuses_string_and_complex_actions(env):
    env.reset(seed=0)
    for action in (np.array(["1.0"]), np.array([1 + 1j]), ["1.0"]):
        with pytest.raises(ValueError, match="action must be a numeric array"):
            env.step(action)


@pytest.mark.parametrize("action", [np.full(6, np.nan), np.r_[np.inf, np.zeros(5)], np.array(["0.1"] * 6),
                                    np.zeros(6) + 1j])
def test_walker_stairs_refuses_non_finite_and_non_numeric_actions(action):
    walker = gym.make("soppi_gym/Walker2dStairs-v0")
    walker.reset(seed=0)
    with pytest.raises(ValueError, match="action"):  # old code: a NaN reward (or a coerced action)
        walker.unwrapped.step(action)
    _, reward, *_ = walker.unwrapped.step(np.zeros(6))
    assert math.isfinite(reward)


def test_panda_push_refuses_string_and_complex_actions():
    push = gym.make("soppi_gym/PandaPush-v0")
    push.reset(seed=0)
    for action in (np.array(["0.1", "0", "0.5"]), np.array([0.1, 0, 0.5]) + 1j):
        with pytest.raises(ValueError, match="action must be a numeric array"):
            push.unwrapped.step(action)


# -- copies of agents on MuJoCo envs ------------------------------------------------------------------------
def _step_side_by_side(agent, env, other_agent, other_env, obs, steps=4):
    other_obs = obs.copy()
    for _ in range(steps):
        action, _ = agent.predict(obs)
        other_action, _ = other_agent.predict(other_obs)
        np.testing.assert_array_equal(action, other_action)
        obs, reward, *_ = env.step(action)
        other_obs, other_reward, *_ = other_env.step(other_action)
        data, other_data = env.unwrapped.data, other_env.unwrapped.data
        assert np.abs(data.qpos - other_data.qpos).max() <= 1e-12
        assert np.abs(data.qvel - other_data.qvel).max() <= 1e-12
        assert abs(reward - other_reward) <= 1e-12
    return obs


@pytest.mark.parametrize(("env_id", "name"), [("InvertedPendulum-v5", "soppi"),
                                              ("soppi_gym/Walker2dStairs-v0", "mppi")])
@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_copied_agent_on_a_mujoco_env_continues_exactly(env_id, name, how):
    mujoco_env = gym.make(env_id)
    obs, _ = mujoco_env.reset(seed=1)
    keywords = {"reference": False, "gradient_model": "finite_difference"} if "Walker" in env_id else {}
    agent = make_agent(name, mujoco_env, num_samples=8, horizon=3, nthread=1, **keywords)
    for _ in range(3):
        action, _ = agent.predict(obs)
        obs, *_ = mujoco_env.step(action)
    pair = (agent, mujoco_env)
    other_agent, other_env = copy.deepcopy(pair) if how == "deepcopy" else pickle.loads(pickle.dumps(pair))
    # old code: the copy's env restarted from the model's initial state (Walker2dStairs: qpos off by ~0.1 here)
    _step_side_by_side(agent, mujoco_env, other_agent, other_env, obs)
    # a copy of the agent alone holds a copy of the simulator, in the same state
    lone = copy.deepcopy(agent)
    lone_env = lone.state_from_env.simulators[0].env
    assert lone_env is not mujoco_env.unwrapped
    np.testing.assert_array_equal(lone_env.data.qpos, mujoco_env.unwrapped.data.qpos)
    np.testing.assert_array_equal(lone_env.data.qacc_warmstart, mujoco_env.unwrapped.data.qacc_warmstart)


def test_rollout_pool_destructor_is_silent_at_interpreter_exit():
    script = textwrap.dedent("""
        import gymnasium as gym, numpy as np
        import soppi_gym.models.mujoco_rollout as mr
        from soppi_gym.models.mujoco_rollout import MujocoRollout
        model = gym.make("InvertedPendulum-v5").unwrapped.model
        kept = MujocoRollout(model, 2, 2)
        state = np.zeros((1, kept.nstate))
        kept.rollout(state, np.zeros((4, 3, 1)))
        mr.zz_kept = MujocoRollout(model, 2, 2)  # a module global, cleared late at exit
        mr.zz_kept.rollout(state, np.zeros((4, 3, 1)))
        class Cycle: pass
        cycle = Cycle(); cycle.self = cycle; cycle.rollout = MujocoRollout(model, 1, 2)
        cycle.rollout.rollout(state, np.zeros((2, 2, 1)))
        try:
            MujocoRollout(model, frame_skip=0)  # half-built: __del__ finds no pool
        except ValueError:
            pass
    """)
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""
