"""Issue 18 §4: every run record says what its agent cost (``compute``).

Planners: no training (0 env steps, 0.0 s) and K·H model steps per control step, as the planner uses them; SB3
policies: the training env steps and seconds of their export's ``train_result.json`` (untrusted JSON: a malformed
file is ignored with a warning) and no model steps. Records of older runs, without ``compute``, still load.
"""

import json

import gymnasium as gym
import pytest
from hydra import compose, initialize_config_module
from stable_baselines3 import PPO

from soppi_gym.agents.sb3 import SB3Agent, read_training
from soppi_gym.agents.sb3_files import export_safe
from soppi_gym.experiments.app import run_experiment
from soppi_gym.experiments.results import RecordError, RunRecord


@pytest.fixture(scope="module")
def export(tmp_path_factory):
    folder = tmp_path_factory.mktemp("export")
    model = PPO("MlpPolicy", gym.make("soppi_gym/CartPoleSwingUp-v0"), n_steps=64, batch_size=32, device="cpu",
                seed=0, policy_kwargs={"net_arch": [8]})
    export_safe(model, folder, None, algo="ppo")
    return folder


def _compose(overrides):
    with initialize_config_module(config_module="soppi_gym.hydra_configs", version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


def _summary(folder, content):
    (folder / "train_result.json").write_text(content if isinstance(content, str) else json.dumps(content))
    return folder


@pytest.mark.parametrize(("content", "expected"), [
    ({"train_env_steps": 300, "train_seconds": 2, "config": {"total_timesteps": 256}},
     {"train_env_steps": 300, "train_seconds": 2.0}),
    ({"config": {"total_timesteps": 256}, "train_seconds": 1.5}, {"train_env_steps": 256, "train_seconds": 1.5}),
    ({"eval_mean_return": 1.0}, {"train_env_steps": None, "train_seconds": None}),
])
def test_training_is_read_from_the_summary(tmp_path, content, expected):
    assert read_training(_summary(tmp_path, content)) == expected


@pytest.mark.parametrize("content", [
    "{ not json", "[1, 2]", '{"train_seconds": NaN}', {"train_env_steps": True}, {"train_env_steps": 2.5},
    {"train_env_steps": -1}, {"train_seconds": "3 s"}, {"train_seconds": -1.0}, {"config": [256]},
    {"config": {"total_timesteps": "many"}},
])
def test_a_malformed_summary_is_ignored_with_a_warning(tmp_path, content):
    with pytest.warns(UserWarning, match=r"train_result\.json: .*the policy's training cost is unknown"):
        assert read_training(_summary(tmp_path, content)) is None


def test_no_summary_is_unknown_training(tmp_path):
    assert read_training(tmp_path) is None


def test_records_hold_the_compute_of_planners_and_policies(export, tmp_path):
    planner = run_experiment(_compose(["agent=mppi", "agent.horizon=3", "episode_steps=2", "progress=false"]),
                             tmp_path / "mppi")
    samples = planner["planner_config"]["num_samples"]  # the task's K, as the planner used it
    assert samples > 8 and planner["compute"] == {"train_env_steps": 0, "train_seconds": 0.0,
                                                  "model_steps_per_control_step": samples * 3}
    _summary(export, {"train_env_steps": 4096, "train_seconds": 12.5})
    assert SB3Agent.load(export).training == {"train_env_steps": 4096, "train_seconds": 12.5}
    policy = run_experiment(_compose(["agent=sb3", f"agent.path={export}", "episode_steps=2", "progress=false"]),
                            tmp_path / "sb3")
    assert policy["compute"] == {"train_env_steps": 4096, "train_seconds": 12.5, "model_steps_per_control_step": 0}
    (export / "train_result.json").unlink()
    unknown = run_experiment(_compose(["agent=sb3", f"agent.path={export}", "episode_steps=2", "progress=false"]),
                             tmp_path / "sb3_unknown")
    assert unknown["compute"] == {"train_env_steps": None, "train_seconds": None, "model_steps_per_control_step": 0}


_RECORD = {"status": "complete", "label": "MPPI", "seed": 0, "config": {"agent": {"name": "mppi"}, "env": {}},
           "metrics": {"return": 1.0}}


def test_the_schema_checks_compute_and_older_records_still_load():
    assert RunRecord.from_dict(dict(_RECORD)).compute is None  # an older run's record
    compute = {"train_env_steps": 10, "train_seconds": 0.5, "model_steps_per_control_step": None}
    assert RunRecord.from_dict({**_RECORD, "compute": compute}).compute == compute
    for bad, field in [({**compute, "train_env_steps": 1.5}, "compute.train_env_steps"),
                       ({**compute, "train_seconds": -1.0}, "compute.train_seconds"),
                       ({**compute, "model_steps_per_control_step": True}, "compute.model_steps_per_control_step"),
                       ({"train_env_steps": 1}, "compute"), ([1, 2, 3], "compute")]:
        with pytest.raises(RecordError, match=rf"field '{field}'"):
            RunRecord.from_dict({**_RECORD, "compute": bad})
