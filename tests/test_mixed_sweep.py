"""Issue 18 §2: planners and SB3 policies in one sweep, and "did you mean" for unknown names on the command line.

Per-agent settings (``agents.<agent name>.<key>=value``) reach only their agent: not the other agents' configs,
identities or folder names; an SB3 run's folder is named by its policy, not by the policy's path. Unknown keys,
config-group choices and agent names get one line naming the closest valid names, also inside ``-m`` sweeps.
Everything runs through the real entry point (``soppi_gym.__main__.main`` with ``sys.argv`` set, and once
``python -m soppi_gym`` itself) with a tiny policy made here (not the shipped one).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf
from stable_baselines3 import PPO

from soppi_gym import __main__ as app_main
from soppi_gym import tune
from soppi_gym.agents.sb3_files import export_safe
from soppi_gym.experiments.app import execute_run
from soppi_gym.experiments.identity import run_identity
from soppi_gym.experiments.overrides import merge_agent_options, policy_name
from soppi_gym.experiments.results import load_result

TINY = ["agents.mppi.num_samples=8", "agents.mppi.horizon=3", "agents.soppi.num_samples=8", "agents.soppi.horizon=3"]


@pytest.fixture(scope="module")
def policy(tmp_path_factory) -> Path:
    """An untrained PPO policy's pickle-free export, in train_sb3's layout, with a training summary."""
    folder = tmp_path_factory.mktemp("policies") / "ppo" / "cartpole_swingup_3"
    model = PPO("MlpPolicy", gym.make("soppi_gym/CartPoleSwingUp-v0"), n_steps=64, batch_size=32, device="cpu",
                seed=0, policy_kwargs={"net_arch": [8]})
    export_safe(model, folder, None, algo="ppo")
    (folder / "train_result.json").write_text(json.dumps({"train_env_steps": 256, "train_seconds": 1.5}))
    return folder


def _compose(overrides):
    with initialize_config_module(config_module="soppi_gym.hydra_configs", version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


def _identity(overrides):
    return run_identity(OmegaConf.to_container(merge_agent_options(_compose(overrides)), resolve=True))


def _main(monkeypatch, *args):
    monkeypatch.setattr(sys, "argv", ["soppi_gym", *args])
    return app_main.main()


def test_planners_and_sb3_share_one_sweep(policy, tmp_path, monkeypatch):
    """The old code: agent.path= reached MPPI and SOPPI, whose configs refuse it, and the sb3 agent had no path."""
    monkeypatch.chdir(tmp_path)
    _main(monkeypatch, "-m", "agent=mppi,soppi,sb3", "seed=range(2)", "episode_steps=3", f"agents.sb3.path={policy}",
          *TINY, "name=mixed", "progress=false")
    sweep = tmp_path / "multirun" / "mixed"
    folders = sorted(p.parent.name for p in sweep.rglob("result.json"))
    assert folders == sorted([
        *(f"agent.horizon=3,agent.num_samples=8,agent={a},episode_steps=3,seed={s}" for a in ("mppi", "soppi")
          for s in (0, 1)),
        *(f"agent=sb3,episode_steps=3,policy=ppo_cartpole_swingup_3,seed={s}" for s in (0, 1))])
    assert all(p.parent.parent == sweep for p in sweep.rglob("result.json"))  # no path in a folder name: no nesting
    for record in (load_result(p) for p in sweep.rglob("result.json")):
        assert "agents" not in record["config"]
        if record["agent"] == "sb3":
            assert record["config"]["agent"]["path"] == str(policy) and record["identity"]["files"]["path"]
            # the cart-pole's sb3 settings sample the actions (hyperparams/sb3/cartpole_swingup.yaml)
            assert record["label"] == "SB3 PPO (sampled actions)" and len(record["series"]["action"]) == 3
        else:
            assert "path" not in record["config"]["agent"] and "files" not in record["identity"]
            assert record["planner_config"]["num_samples"] == 8 and record["planner_config"]["horizon"] == 3


def test_a_setting_of_one_agent_is_no_part_of_another_agents_identity(policy):
    plain = _identity(["agent=mppi", "agent.num_samples=8"])
    assert _identity(["agent=mppi", "agent.num_samples=8", f"agents.sb3.path={policy}",
                      "agents.soppi.svgd_steps=3"]) == plain
    assert _identity(["agent=mppi", "agents.mppi.num_samples=8"]) == plain  # the same run, however it is spelled
    assert _identity(["agent=sb3", f"agents.sb3.path={policy}"]) == _identity(["agent=sb3", f"agent.path={policy}"])
    # settings are keyed by agent.name: the noisy variant is SOPPI's
    assert _compose_merged(["agent=soppi_noisy", "agents.soppi.svgd_steps=3"]).agent.svgd_steps == 3
    assert _compose_merged(["agent=sb3", "agent.path=a", "agents.sb3.path=b"]).agent.path == "b"  # the setting wins


def _compose_merged(overrides):
    return merge_agent_options(_compose(overrides))


def test_an_unknown_setting_of_the_chosen_agent_is_refused_by_name(tmp_path):
    with pytest.raises(ValueError, match=r"agents\.mppi\.horizn: agent mppi has no key 'horizn'; did you mean "
                                         r"horizon\?"):
        execute_run(_compose(["agent=mppi", "agents.mppi.horizn=3", "episode_steps=1"]), tmp_path)
    with pytest.raises(ValueError, match=r"agents\.sb33: not an agent name; did you mean sb3\?"):
        merge_agent_options({"agent": {"name": "mppi"}, "agents": {"sb33": {"path": "x"}}})
    with pytest.raises(ValueError, match=r"agents\.mppi\.name: the agent is chosen with agent="):
        merge_agent_options({"agent": {"name": "mppi"}, "agents": {"mppi": {"name": "soppi"}}})
    assert not list(tmp_path.iterdir())
    with pytest.raises(ValueError, match=r"agent sb3 needs its policy: agents\.sb3\.path="):
        execute_run(_compose(["agent=sb3", "env=hopper", "episode_steps=1"]), tmp_path)


def test_policy_names(policy, tmp_path):
    assert policy_name({"path": str(policy)}) == "ppo_cartpole_swingup_3"
    assert policy_name({"path": str(policy / "policy.json")}) == "ppo_cartpole_swingup_3"
    assert policy_name({"path": "runs/sb3 ppo/model.zip", "algo": "ppo"}) == "ppo_sb3_ppo"  # model.zip: by its folder
    assert policy_name({"path": "runs/best.zip"}) == "best"
    (tmp_path / "policy.json").write_text('{"algorithm": "../x"}')  # an untrusted file names no algorithm
    assert policy_name({"path": str(tmp_path)}) == tmp_path.name


@pytest.mark.parametrize(("args", "message"), [
    (["agent.horizn=30"], "unknown key 'agent.horizn': did you mean agent.horizon?"),
    (["seeed=1"], "unknown key 'seeed': did you mean seed?"),
    (["env.kwarg.x=1"], "unknown key 'env.kwarg.x': did you mean env.kwargs?"),
    (["env.kwargs.episode_second=1"], "did you mean env.kwargs.episode_seconds?"),
    (["env.kwargs.x=1"], "add a gym.make keyword the env config does not list with +env.kwargs.x=1"),
    (["agent=mpi"], "unknown agent 'mpi': did you mean mppi?"),
    (["-m", "agent=mppi,mpi", "seed=range(2)"], "unknown agent 'mpi': did you mean mppi?"),
    (["-m", "agent=mppi,soppi", "agent.horizn=3"], "unknown key 'agent.horizn' (agent=mppi): did you mean "
                                                   "agent.horizon?"),
    (["-m", "agent=mppi,soppi", "agent.svgd_steps=3"], "agent.svgd_steps is not a key of the agent (agent=mppi): set "
                                                       "it for the agents that have it with agents.soppi.svgd_steps=3"),
    (["-m", "agent=mppi,sb3", "agent.horizon=3"], "with agents.mppi.horizon=3"),
    (["-m", "agent=mppi,sb3", "agents.mppi.horizn=3"], "agent mppi has no key 'horizn'; did you mean "
                                                       "agents.mppi.horizon?"),
    (["agents.mpi.horizon=3"], "agents.mpi names no agent: did you mean mppi?"),
    (["agents.stein_mpc_autograd.iterations=3"], "agent=stein_mpc_autograd is 'stein_mpc': use "
                                                 "agents.stein_mpc.iterations=..."),
    (["-m", "agent=mppi,sb3", "env=hopper"], "agent.path (agent=sb3 env=hopper) has no value: give it with "
                                             "agents.sb3.path=..."),
    (["hydra/launcher=jobli"], "unknown hydra/launcher 'jobli': did you mean joblib?"),
    (["+experiment=paper_cartpol"], "did you mean paper_cartpole"),
])
def test_unknown_names_get_one_line_that_names_the_closest(args, message, monkeypatch, capsys, tmp_path):
    """The old code: Hydra's "Could not override ... To append to your config use +agent.horizn=30"."""
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        _main(monkeypatch, *args)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("soppi-gym: error: ") and err.count("\n") == 1 and message in err, err
    assert not list(tmp_path.iterdir())  # nothing ran, nothing was written


def test_the_tuning_helper_checks_its_command_line_too(monkeypatch, capsys, tmp_path):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", ["soppi_gym.tune", "agent=mppi", "env=Reacher-v5", "agent.horizn=3"])
    with pytest.raises(SystemExit) as exit_info:
        tune.main()
    assert exit_info.value.code == 2 and capsys.readouterr().err == (
        "soppi-gym-tune: error: unknown key 'agent.horizn' (agent=mppi env=Reacher-v5): did you mean agent.horizon?\n")


def test_a_shipped_file_that_is_not_there_is_one_line_too(monkeypatch, capsys, tmp_path):
    """The old code: OmegaConf's traceback from resolving the run folder (a policy this install does not ship)."""
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit):
        _main(monkeypatch, "agent=sb3", "agents.sb3.path=${soppi_asset:sb3/no_such_policy}")
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert "soppi-gym: error: agent.path (agent=sb3): ${soppi_asset:sb3/no_such_policy}: " in err
    assert "is not in the package" in err and "agents.sb3.path=<export folder>" in err


def test_the_console_entry_point_exits_with_one_line(tmp_path):
    result = subprocess.run([sys.executable, "-m", "soppi_gym", "-m", "agent=mppi,soppi,sb3", "agent.horizn=30"],
                            cwd=tmp_path, env={**os.environ, "OMP_NUM_THREADS": "1"}, capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 2 and "Traceback" not in result.stderr and "+agent" not in result.stderr
    assert result.stderr.strip() == ("soppi-gym: error: unknown key 'agent.horizn' (agent=mppi): did you mean "
                                     "agent.horizon?")
