"""Issue 19's tuning helper (``python -m soppi_gym.tune``) and the env configs' own costs (``env.cost``).

Real components at tiny sizes (the cart-pole, K = 16, H = 5, 5-step episodes): the trial records and
``tuned.json``; resuming (counting the episodes that actually run, and proposing what an uninterrupted
tuning would); the tuning seeds held apart from the evaluation seeds; ``write=true`` rewriting only the
generated block of a *copy* of a defaults module (never the package's); refusing to write for an env
without a defaults module or with the user's cost; ``env.cost`` from a string, a ``_target_`` node and a
factory, in the run's identity, and refused in records from elsewhere.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium as gym
import pytest
from hydra import compose, initialize_config_module

import soppi_gym
from soppi_gym.agents import reference
from soppi_gym.core import MPPIConfig, SOPPIConfig
from soppi_gym.envs.cartpole_swingup import CartPoleSwingUpEnv
from soppi_gym.envs.defaults import TASK_DEFAULTS, cartpole_swingup
from soppi_gym.envs.defaults.block import BEGIN, END, BlockError, read_block, render_block
from soppi_gym.envs.defaults.common import task_values, tuned_keys
from soppi_gym.experiments import app
from soppi_gym.experiments.identity import run_identity
from soppi_gym.tune import TUNED_FILE, TuneError, parse_search_space, tune

DEFAULTS = Path(soppi_gym.__file__).parent / "envs" / "defaults"
SMALL = ["budget=2", "episode_steps=5", "agent.num_samples=16", "agent.horizon=5", "progress=false"]


def _cfg(out: Path, *overrides: str, config: str = "tune", small: bool = True):
    with initialize_config_module(config_module="soppi_gym.hydra_configs", version_base="1.3"):
        return compose(config_name=config, overrides=[f"out={out}", *(SMALL if small else []), *overrides]
                       if config == "tune" else list(overrides))


@pytest.fixture
def episodes(monkeypatch):
    """Counts the episodes the app actually runs (``app.run_episode``); ``episodes.fail_at = n`` interrupts the
    n-th one (KeyboardInterrupt, as a killed tuning)."""

    class Counter:
        count = 0
        fail_at: int | None = None

    real = app.run_episode

    def counting(*args, **kwargs):
        Counter.count += 1
        if Counter.fail_at is not None and Counter.count >= Counter.fail_at:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(app, "run_episode", counting)
    return Counter


@pytest.fixture
def cost_module(tmp_path, monkeypatch):
    """A user's cost module outside the package, importable as ``tune_test_costs``."""
    folder = tmp_path / "user"
    folder.mkdir()
    (folder / "tune_test_costs.py").write_text(textwrap.dedent('''
        import torch

        CALLS = {"cost": 0, "factory": 0}


        def cost(x_next, u):
            CALLS["cost"] += 1
            return (x_next[:, 2] - 0.0) ** 2 + 0.01 * (u ** 2).sum(-1)


        def make(env):
            CALLS["factory"] += 1
            assert env.action_space.shape == (1,)
            return cost


        class Weighted:
            def __init__(self, weight):
                self.weight = weight

            def __call__(self, x_next, u):
                CALLS["cost"] += 1
                return self.weight * x_next[:, 2] ** 2
    '''))
    monkeypatch.syspath_prepend(str(folder))
    sys.modules.pop("tune_test_costs", None)
    module = importlib.import_module("tune_test_costs")
    yield module
    sys.modules.pop("tune_test_costs", None)


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _import_copy(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# -- tuning, records, resume ------------------------------------------------------------------------------
def test_trials_and_tuned_json_are_written(tmp_path, episodes):
    out = tmp_path / "tune"
    summary = tune(_cfg(out), agent_choice="mppi")
    assert episodes.count == 4  # 2 trials x 2 tuning seeds
    trials = [json.loads((out / "trials" / f"trial_{n:04d}.json").read_text()) for n in range(2)]
    assert [t["state"] for t in trials] == ["complete", "complete"]
    assert all(set(t["per_seed"]) == {"100", "101"} for t in trials)
    saved = json.loads((out / TUNED_FILE).read_text())
    assert saved == json.loads(json.dumps(summary))
    assert saved["complete"] and saved["agent"] == "mppi" and saved["env_id"] == "soppi_gym/CartPoleSwingUp-v0"
    assert saved["objective"] == "mse_theta" and saved["direction"] == "minimize"
    assert (saved["budget"]["trials"], saved["budget"]["seeds"], saved["budget"]["episode_steps"]) == (2, [100, 101], 5)
    assert saved["space"] == {"agent.sigma_fraction": "tag(log, interval(0.03, 1.0))",
                              "agent.temperature": "tag(log, interval(0.001, 1000.0))"}
    best = min(trials, key=lambda t: t["value"])
    assert saved["best"]["trial"] == best["number"] and saved["best"]["value"] == best["value"]
    assert set(saved["values"]) == {"sigma_fraction", "temperature"}
    assert saved["values"]["temperature"] == pytest.approx(best["params"]["agent.temperature"], rel=1e-3)
    assert saved["code"]["soppi_gym"] and len(saved["trials"]) == 2
    assert "agent.temperature=" in saved["overrides"] and saved["keywords"].startswith("MPPIAgent(env, ")
    # the tuned fraction is what the planner used: it displaced the task's fixed σ (3 N)
    run = json.loads((out / trials[0]["runs"]["100"] / "result.json").read_text())
    assert run["planner_config"]["sigma_fraction"] == trials[0]["params"]["agent.sigma_fraction"]
    high = float(gym.make("soppi_gym/CartPoleSwingUp-v0").action_space.high[0])  # σ resolved from the box
    fraction = trials[0]["params"]["agent.sigma_fraction"]
    assert run["planner_config"]["noise_sigma"] == pytest.approx([fraction * high]) and run["seed"] == 100
    assert run["planner_config"]["temperature"] == trials[0]["params"]["agent.temperature"]


def test_resume_skips_finished_trials_and_proposes_the_same_values(tmp_path, episodes):
    out = tmp_path / "resumed"
    tune(_cfg(out), agent_choice="mppi")
    assert episodes.count == 4
    tune(_cfg(out), agent_choice="mppi")
    assert episodes.count == 4  # nothing left to run
    tune(_cfg(out, "budget=3"), agent_choice="mppi")
    assert episodes.count == 6  # one more trial, two seeds
    episodes.fail_at = episodes.count + 2  # killed in trial 3's second episode
    with pytest.raises(KeyboardInterrupt):
        tune(_cfg(out, "budget=4"), agent_choice="mppi")
    interrupted = json.loads((out / "trials" / "trial_0003.json").read_text())
    assert interrupted["state"] == "running"
    episodes.fail_at, before = None, episodes.count
    summary = tune(_cfg(out, "budget=4"), agent_choice="mppi")
    assert episodes.count == before + 1  # only the interrupted trial's missing seed
    assert summary["trials"][3]["params"] == interrupted["params"] and summary["complete"]
    fresh = tune(_cfg(tmp_path / "fresh", "budget=4"), agent_choice="mppi")
    assert [t["params"] for t in fresh["trials"]] == [t["params"] for t in summary["trials"]]
    assert fresh["best"] == summary["best"]
    with pytest.raises(TuneError, match="another tuning"):  # other settings never mix with these trials
        tune(_cfg(out, "budget=4", "episode_steps=6"), agent_choice="mppi")


def test_seeds_below_100_are_refused_unless_allowed(tmp_path, episodes):
    for seeds in ("seeds=[5,100]", "seeds=[0]", "seeds=7"):
        with pytest.raises(TuneError, match="evaluation seeds"):
            tune(_cfg(tmp_path / "a", seeds), agent_choice="mppi")
    with pytest.raises(TuneError, match="distinct"):
        tune(_cfg(tmp_path / "a", "seeds=[100,100]"), agent_choice="mppi")
    assert episodes.count == 0
    summary = tune(_cfg(tmp_path / "b", "seeds=[3]", "allow_eval_seeds=true", "budget=1"), agent_choice="mppi")
    assert summary["budget"]["seeds"] == [3] and episodes.count == 1


def test_search_space_forms_and_errors(tmp_path, episodes):
    space = parse_search_space({"agent": {"svgd_steps": "range(1, 4)", "update": "choice(noise, samples)",
                                          "svgd_step_size": "tag(log, interval(0.01, 5))", "bandwidth": 2.0}},
                               SOPPIConfig)
    assert list(space) == sorted(space) and space["agent.bandwidth"].fixed
    assert space["agent.svgd_steps"].grid == (1, 2, 3) and space["agent.update"].grid == ("noise", "samples")
    assert type(space["agent.svgd_step_size"].distribution).__name__ == "LogUniformDistribution"
    listed = parse_search_space(["agent.temperature=tag(int, interval(1, 9))"], MPPIConfig)
    assert type(listed["agent.temperature"].distribution).__name__ == "IntUniformDistribution"
    with pytest.raises(TuneError, match="svgd_steps"):  # not an MPPI field
        parse_search_space({"agent": {"svgd_steps": "range(1, 3)"}}, MPPIConfig)
    with pytest.raises(TuneError, match="log interval"):
        parse_search_space({"agent": {"temperature": "tag(log, interval(0, 1))"}}, MPPIConfig)
    with pytest.raises(TuneError, match="nothing to tune"):
        parse_search_space({"agent": {"temperature": 1.0}}, MPPIConfig)
    with pytest.raises(TuneError, match="no planner"):
        tune(_cfg(tmp_path / "sb3", "agent=sb3", "agent.path=x.zip", small=False))
    # a grid visits its points in order and caps the budget at its size
    summary = tune(_cfg(tmp_path / "grid", "sampler=grid", "budget=5", "~params.agent",
                        "+params.agent={temperature: 'choice(1.0, 10.0)', sigma_fraction: 0.2}"), agent_choice="mppi")
    assert [t["params"] for t in summary["trials"]] == [{"agent.temperature": 1.0}, {"agent.temperature": 10.0}]
    assert summary["budget"]["trials"] == 2 and summary["budget"]["requested_trials"] == 5 and episodes.count == 4
    assert summary["values"] == {"sigma_fraction": 0.2, "temperature": summary["best"]["params"]["agent.temperature"]}
    with pytest.raises(TuneError, match="intervals"):
        tune(_cfg(tmp_path / "grid2", "sampler=grid"), agent_choice="mppi")


# -- write=true: the generated block ---------------------------------------------------------------------
def test_every_shipped_task_module_has_an_empty_generated_block():
    for path in sorted(DEFAULTS.glob("*.py")):
        if path.stem in ("__init__", "common", "block"):
            continue
        assert read_block(path.read_text(), path) == ({}, {}), path
    modules = {sys.modules[f.__module__].__file__ for f in TASK_DEFAULTS.values()}
    assert all(BEGIN in Path(m).read_text() for m in modules)


def test_write_rewrites_only_the_block_of_a_copy(tmp_path, episodes):
    package_file = Path(cartpole_swingup.__file__)
    package_digest = _digest(package_file)
    copy = tmp_path / "cartpole_copy.py"
    copy.write_text(package_file.read_text())
    before = copy.read_text()
    summary = tune(_cfg(tmp_path / "out", "write=true", f"write_to={copy}"), agent_choice="mppi")
    assert summary["written"] == {"path": str(copy), "key": "mppi", "unequal_budgets": []}
    after = copy.read_text()
    head, tail = before.split(BEGIN)[0], before.split(END)[1]
    assert after.startswith(head + BEGIN) and after.endswith(END + tail)  # outside the block: byte for byte
    module = _import_copy(copy, "cartpole_copy")
    assert {"mppi": summary["values"]} == module.TUNED
    assert module.TUNING["mppi"]["trials"] == 2 and module.TUNING["mppi"]["seeds"] == [100, 101]
    assert module.TUNING["mppi"]["episode_steps"] == 5 and module.TUNING["mppi"]["objective"] == "mse_theta"
    values = module.hyperparameters(MPPIConfig, {})
    assert values["sigma_fraction"] == summary["values"]["sigma_fraction"] and "noise_sigma" not in values
    assert values["temperature"] == summary["values"]["temperature"] and values["num_samples"] == 500
    MPPIConfig(**values)  # the tuned values build the config (no σ given twice)
    assert module.hyperparameters(MPPIConfig, {"noise_sigma": 1.0}).get("sigma_fraction") is None  # yours win
    assert "sigma_fraction" not in module.hyperparameters(SOPPIConfig, {})  # SOPPI was not tuned: the table's
    assert module.hyperparameters(SOPPIConfig, {})["noise_sigma"] == 3.0
    # a second planner on another budget: both entries kept, the unequal budget named
    second = tune(_cfg(tmp_path / "out2", "agent=soppi", "budget=1", "write=true", f"write_to={copy}"),
                  agent_choice="soppi")
    assert second["written"]["unequal_budgets"] == ["mppi"]
    module = _import_copy(copy, "cartpole_copy2")
    assert set(module.TUNED) == {"mppi", "soppi"} and module.TUNED["mppi"] == summary["values"]
    assert _digest(package_file) == package_digest  # the package's module was never touched


def test_write_is_refused_for_an_env_without_a_defaults_module(tmp_path, episodes, cost_module):
    with pytest.raises(TuneError, match="your own cost"):
        tune(_cfg(tmp_path / "a", "write=true", "env.cost=tune_test_costs:cost"), agent_choice="mppi")
    gym.register("tune_test/MyCartPole-v0", entry_point=CartPoleSwingUpEnv, max_episode_steps=500)
    try:
        with pytest.raises(TuneError, match="no defaults module"):
            tune(_cfg(tmp_path / "b", "write=true", "env.id=tune_test/MyCartPole-v0"), agent_choice="mppi")
    finally:
        gym.registry.pop("tune_test/MyCartPole-v0")
    assert episodes.count == 0  # refused before anything ran
    summary = tune(_cfg(tmp_path / "c", "env.cost=tune_test_costs:cost", "budget=1"), agent_choice="mppi")
    assert summary["written"] is None and cost_module.CALLS["cost"] > 0  # without write: tuned.json is the result


def test_block_reading_refuses_code_and_round_trips():
    good = f"x = 1\n{BEGIN}\n{render_block({'mppi': {'temperature': 2.0}}, {'mppi': {'seeds': [100]}})}{END}\n"
    assert read_block(good) == ({"mppi": {"temperature": 2.0}}, {"mppi": {"seeds": [100]}})
    with pytest.raises(BlockError, match="only TUNED and TUNING"):
        read_block(f"{BEGIN}\nimport os\n{END}\n")
    with pytest.raises(BlockError, match="not a literal"):
        read_block(f"{BEGIN}\nTUNED: dict = {{'mppi': __import__('os')}}\n{END}\n")
    with pytest.raises(BlockError, match="one generated block"):
        read_block("x = 1\n")
    long = render_block({}, {"mppi": {"command": "python -m soppi_gym.tune " + "agent.x=1 " * 40}})
    assert max(len(line) for line in long.splitlines()) <= 120
    # escapes lengthen a literal: quotes, backslashes and newlines in a long string still fit and read back
    tricky = "python -m soppi_gym.tune 'params.agent.x=\"tag(log, interval(0.01, 100))\"' \\ \n" * 6
    block = render_block({}, {"mppi": {"command": tricky}})
    assert max(len(line) for line in block.splitlines()) <= 120
    assert read_block(f"{BEGIN}\n{block}{END}\n")[1]["mppi"]["command"] == tricky


def test_the_obstacle_task_is_tuned_for_success():
    from soppi_gym.tune import DEFAULT_OBJECTIVES

    assert DEFAULT_OBJECTIVES["obstacle"] == "success"


def test_tuned_keys_name_the_gradient_variants():
    from soppi_gym.core import SteinMPCConfig, SVGMPPIConfig

    assert tuned_keys(MPPIConfig, {}) == ["mppi"] and tuned_keys(SOPPIConfig, {}) == ["soppi"]
    assert tuned_keys(SVGMPPIConfig, {"grad_mode": "autograd"}) == ["svg_mppi_autograd"]
    assert tuned_keys(SteinMPCConfig, {"grad_mode": "autograd", "gradient_noise_std": 1.0}) == [
        "stein_mpc_autograd_noisy", "stein_mpc_autograd"]
    tuned = {"svg_mppi_autograd": {"temperature": 0.5}, "soppi": {"target_ess": 0.2}}
    noisy = task_values(SVGMPPIConfig, {"grad_mode": "autograd", "gradient_noise_std": 1.0}, {"temperature": 1.0},
                        tuned)
    assert noisy == {"temperature": 0.5}  # the noisy variant falls back on the noiseless values
    assert task_values(SVGMPPIConfig, {}, {"temperature": 1.0}, tuned) == {"temperature": 1.0}  # score mode
    assert task_values(SOPPIConfig, {}, {"temperature": 1.0}, tuned) == {"target_ess": 0.2}  # λ displaced
    assert task_values(SOPPIConfig, {"temperature": 3.0}, {"temperature": 1.0}, tuned) == {}  # yours, not the ESS


# -- env.cost: the user's cost from Hydra ----------------------------------------------------------------
def _run_config(cost):
    return {"agent": {"name": "mppi", "num_samples": 16, "horizon": 5, "seed": 0},
            "env": {"name": "cartpole_swingup", "id": "soppi_gym/CartPoleSwingUp-v0", "kwargs": None,
                    "metrics": "cartpole", "cost": cost},
            "seed": 0, "episode_steps": 3, "progress": False}


def test_env_cost_from_a_string_a_target_and_a_factory(tmp_path, cost_module):
    record = app.run_experiment(_run_config("tune_test_costs:cost"), tmp_path / "string")
    assert cost_module.CALLS["cost"] > 0 and record["config"]["env"]["cost"] == "tune_test_costs:cost"
    calls = cost_module.CALLS["cost"]
    app.run_experiment(_run_config({"_target_": "tune_test_costs.Weighted", "weight": 2.0}), tmp_path / "target")
    assert cost_module.CALLS["cost"] > calls
    app.run_experiment(_run_config("tune_test_costs:make"), tmp_path / "factory")
    assert cost_module.CALLS["factory"] == 1
    env = app.make_env(_run_config(None)["env"])
    agent = app.build_agent({"name": "mppi", "num_samples": 16, "horizon": 5}, env,
                            cost=app.build_cost("tune_test_costs:cost", env))
    assert agent.cost.running_function is cost_module.cost
    assert app.build_cost(None, env) is None
    for bad, match in (("tune_test_costs", "package.module:attribute"), ("no_such_module_x:f", "cannot import"),
                       ("tune_test_costs:nope", "no attribute"), (3, "must be null")):
        with pytest.raises(ValueError, match=match):
            app.build_cost(bad, env)
    with pytest.raises(ValueError, match="sb3 plans nothing"):
        app.build_agent({"name": "sb3", "path": "x.zip"}, env, cost=cost_module.cost)
    env.close()


def test_env_cost_is_in_the_identity_and_refused_from_elsewhere(cost_module):
    identities = {json.dumps(run_identity(_run_config(c)), sort_keys=True)
                  for c in (None, "tune_test_costs:cost", "tune_test_costs:make",
                            {"_target_": "tune_test_costs.Weighted", "weight": 2.0})}
    assert len(identities) == 4
    app.check_untrusted_env_config(_run_config(None)["env"])
    for cost in ("tune_test_costs:cost", {"_target_": "tune_test_costs.Weighted", "weight": 2.0}):
        with pytest.raises(ValueError, match=r"env\.cost"):
            app.check_untrusted_env_config(_run_config(cost)["env"])


def test_every_env_config_has_a_null_cost_and_a_user_env_config_composes(tmp_path):
    for path in sorted((Path(soppi_gym.__file__).parent / "hydra_configs" / "env").glob("*.yaml")):
        cfg = _cfg(tmp_path, f"env={path.stem}", config="config")
        assert "cost" in cfg.env and cfg.env.cost is None, path
    conf = tmp_path / "conf" / "env"
    conf.mkdir(parents=True)
    (conf / "my_pendulum.yaml").write_text("name: my_pendulum\nid: InvertedPendulum-v5\nkwargs: null\n"
                                           "metrics: pendulum\ncost: tune_test_costs:cost\n")
    cfg = _cfg(tmp_path, f"hydra.searchpath=[file://{tmp_path / 'conf'}]", "env=my_pendulum", config="config")
    assert cfg.env.cost == "tune_test_costs:cost" and cfg.env.id == "InvertedPendulum-v5"


def test_the_cli_tunes_and_prints_the_values(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "soppi_gym.tune", "budget=1", "episode_steps=3", "agent.num_samples=16",
         "agent.horizon=5", "progress=false", f"out={tmp_path / 'cli'}"],
        cwd=tmp_path, capture_output=True, text=True, timeout=300, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert result.returncode == 0, result.stderr[-2000:]
    assert "Hydra overrides: agent.sigma_fraction=" in result.stdout and "budget: 1 trials" in result.stdout
    saved = json.loads((tmp_path / "cli" / TUNED_FILE).read_text())
    assert saved["command"].startswith("python -m soppi_gym.tune budget=1") and saved["agent"] == "mppi"


def test_a_retrained_shipped_reference_is_another_tuning(tmp_path, monkeypatch, episodes):
    """Old code: the study identity held no file contents, so tuning again after the walker's shipped gait was
    retrained replayed the old gait's trials (and write=true would have written values tuned for it)."""
    shipped = tmp_path / "assets" / "walker2d"
    shutil.copytree(reference.REFERENCE_DIR / "walker2d", shipped)
    monkeypatch.setattr(reference, "REFERENCE_DIR", shipped.parent)
    overrides = ["env=walker2d", "budget=1", "seeds=[100]", "episode_steps=1", "agent.num_samples=4",
                 "agent.horizon=2", "progress=false"]
    tune(_cfg(tmp_path / "tune", *overrides, small=False), agent_choice="mppi")
    assert episodes.count == 1
    # every file the task offers is in the study, the learned model MPPI does not load included (a searched value,
    # grad_mode or svgd_steps, may load it in some trials)
    study = json.loads((tmp_path / "tune" / "trials" / "trial_0000.json").read_text())["study"]
    assert set(study["task_files"]) == {"reference", "gradient_weights"}
    weights = shipped / "policy.pt"
    weights.write_bytes(weights.read_bytes() + b"\0")  # another export at the same path
    with pytest.raises(TuneError, match="task_files"):
        tune(_cfg(tmp_path / "tune", *overrides, small=False), agent_choice="mppi")
    assert episodes.count == 1
