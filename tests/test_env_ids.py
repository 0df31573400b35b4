"""Issue 18 §2: ``env=`` takes a registered Gymnasium id as well as an env config's name.

An id a shipped config names is that config (the same run: identity, folder and record), with its per-agent files
(the walker's SB3 policy); any other id gets a generic config that plans through the registered MuJoCo task
provider; an unknown id gets "did you mean".
"""

import sys

import gymnasium as gym
import pytest
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from soppi_gym import __main__ as app_main
from soppi_gym.experiments.app import execute_run
from soppi_gym.experiments.env_ids import env_config_name, generic_env_config, register_env_ids, shipped_env_ids
from soppi_gym.experiments.identity import run_identity
from soppi_gym.experiments.overrides import OverrideError, check_overrides
from soppi_gym.experiments.results import load_result

TINY = ["agent=mppi", "agent.num_samples=8", "agent.horizon=3", "agent.nthread=1", "progress=false"]


def _compose(overrides):
    with initialize_config_module(config_module="soppi_gym.hydra_configs", version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


def _plain(overrides):
    return OmegaConf.to_container(_compose(overrides), resolve=True)


@pytest.mark.parametrize(("env_id", "name"), [
    ("Reacher-v5", "reacher_v5"), ("InvertedDoublePendulum-v5", "inverted_double_pendulum_v5"),
    ("HalfCheetah-v5", "half_cheetah_v5"), ("Walker2d-v4", "walker2d_v4"),
    ("phys2d/CartPole-v1", "phys2d_cart_pole_v1"),
    ("LunarLanderContinuous-v3", "lunar_lander_continuous_v3"), ("FrozenLake8x8-v1", "frozen_lake8x8_v1"),
])
def test_generic_names_are_the_id_in_snake_case(env_id, name):
    assert env_config_name(env_id) == name
    assert generic_env_config(env_id) == {"name": name, "id": env_id, "kwargs": None, "metrics": "return",
                                          "cost": None}
    with pytest.raises(ValueError, match="env_id must be a non-empty Gymnasium id"):
        env_config_name("")


@pytest.mark.parametrize(("env_id", "choice"), sorted(shipped_env_ids().items()))
def test_an_id_with_a_config_is_that_config(env_id, choice):
    by_id, by_name = _plain([f"env={env_id}", "seed=3"]), _plain([f"env={choice}", "seed=3"])
    assert by_id["env"] == by_name["env"] and run_identity(by_id) == run_identity(by_name)


def test_ids_without_a_config_get_a_generic_one_and_the_walker_id_its_policy():
    for env_id in ("Reacher-v5", "InvertedDoublePendulum-v5"):
        assert _plain([f"env={env_id}"])["env"] == generic_env_config(env_id)
    assert _plain(["env=Hopper-v5"])["env"]["name"] == "hopper"
    by_id, by_name = _compose(["agent=sb3", "env=Walker2d-v5"]), _compose(["agent=sb3", "env=walker2d"])
    assert by_id.agent.path == by_name.agent.path and by_id.agent.label == by_name.agent.label


def test_an_id_reuses_the_record_of_its_config(tmp_path):
    """The same run spelled two ways: the record of env=cartpole_swingup is this run's."""
    first = execute_run(_compose([*TINY, "env=cartpole_swingup", "episode_steps=2"]), tmp_path)
    again = execute_run(_compose([*TINY, "env=soppi_gym/CartPoleSwingUp-v0", "episode_steps=2"]), tmp_path)
    assert not first.skipped and again.skipped and again.run_dir == tmp_path


def test_a_sweep_names_an_id_by_its_config(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", ["soppi_gym", "-m", "env=cartpole_swingup,soppi_gym/CartPoleSwingUp-v0",
                                      *TINY, "episode_steps=2", "name=ids"])
    app_main.main()
    records = list((tmp_path / "multirun" / "ids").rglob("result.json"))
    assert [p.parent.name for p in records] == [
        "agent.horizon=3,agent.nthread=1,agent.num_samples=8,agent=mppi,env=cartpole_swingup,episode_steps=2"]


def test_a_mujoco_id_without_a_config_is_plannable(tmp_path):
    """InvertedPendulum-v4 has no config file: the generic one plans it through the MuJoCo task provider."""
    with pytest.warns(DeprecationWarning):  # Gymnasium's note that v4 is out of date
        record = execute_run(_compose([*TINY, "env=InvertedPendulum-v4", "episode_steps=2"]), tmp_path).record
    assert record["env"] == "inverted_pendulum_v4" and record["metrics"]["length"] == 2
    assert load_result(tmp_path / "result.json")["config"]["env"]["id"] == "InvertedPendulum-v4"


def test_an_unknown_id_gets_did_you_mean():
    with pytest.raises(OverrideError, match=r"unknown env 'Reacher-v9': did you mean Reacher-v5, Reacher-v4 or "
                                            r"Reacher-v2\?"):
        check_overrides(["env=Reacher-v9"])
    with pytest.raises(OverrideError, match=r"unknown env 'soppi_gym/CartPoleSwingUp-v1': did you mean "
                                            r"soppi_gym/CartPoleSwingUp-v0\?"):
        check_overrides(["env=soppi_gym/CartPoleSwingUp-v1"])
    check_overrides(["env=soppi_gym/CartPoleSwingUp-v0", "env.kwargs.episode_seconds=1"])


def test_ids_registered_later_are_picked_up_by_registering_again():
    gym.register(id="soppi_test/Late-v0", entry_point="gymnasium.envs.classic_control:PendulumEnv")
    try:
        assert register_env_ids(["soppi_test/Late-v0"]) == {"soppi_test/Late-v0": "soppi_test_late_v0"}
        assert _plain(["env=soppi_test/Late-v0"])["env"]["name"] == "soppi_test_late_v0"
    finally:
        del gym.registry["soppi_test/Late-v0"]
