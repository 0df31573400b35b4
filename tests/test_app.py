"""The experiments app: config composition, runs and sweeps through the CLI, records and reports."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from hydra import compose, initialize_config_module
from scipy import stats

import soppi_gym
from soppi_gym.experiments.app import build_agent, run_experiment
from soppi_gym.experiments.report import Row, group_runs, write_report
from soppi_gym.experiments.results import load_result, write_json_atomic
from soppi_gym.experiments.significance import paired_less, welch_less

CONFIGS = Path(soppi_gym.__file__).parent / "hydra_configs"
AGENT_CHOICES = sorted(p.stem for p in (CONFIGS / "agent").glob("*.yaml"))
ENV_CHOICES = sorted(p.stem for p in (CONFIGS / "env").glob("*.yaml"))
EXPERIMENTS = sorted(p.stem for p in (CONFIGS / "experiment").glob("*.yaml"))
REPO = Path(__file__).resolve().parents[1]
CARTPOLE_METRICS = ("mse_x", "mse_theta", "ts_x_0.25", "ts_x_0.5", "ts_theta_2", "ts_theta_5", "ts_theta_10",
                    "ms_per_step")


def _compose(overrides, return_hydra_config=False):
    with initialize_config_module(config_module="soppi_gym.hydra_configs", version_base="1.3"):
        return compose(config_name="config", overrides=overrides, return_hydra_config=return_hydra_config)


def _cli(args, cwd, timeout=600):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-m", "soppi_gym", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)


# -- composition -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("agent", AGENT_CHOICES)
@pytest.mark.parametrize("env", ENV_CHOICES)
def test_every_agent_and_env_composes(agent, env):
    overrides = [f"agent={agent}", f"env={env}"] + (["agent.path=model.zip"] if agent == "sb3" else [])
    cfg = _compose(overrides)
    assert cfg.env.name == env and cfg.agent.seed == cfg.seed


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_every_experiment_composes_as_a_sweep(experiment):
    cfg = _compose([f"+experiment={experiment}"], return_hydra_config=True)
    assert str(cfg.hydra.mode) == "RunMode.MULTIRUN"
    assert cfg.name == experiment
    assert "seed" in cfg.hydra.sweeper.params or "optuna" in cfg.hydra.sweeper._target_


@pytest.mark.parametrize("launcher", ["joblib", "submitit_local", "submitit_slurm"])
def test_launchers_compose(launcher):
    cfg = _compose([f"hydra/launcher={launcher}"], return_hydra_config=True)
    assert launcher.split("_")[0] in cfg.hydra.launcher._target_.lower()


def test_ray_launcher_composes_when_its_extra_is_installed():
    pytest.importorskip("hydra_plugins.hydra_ray_launcher", reason="the 'ray' extra is not installed")
    cfg = _compose(["hydra/launcher=ray"], return_hydra_config=True)
    assert cfg.hydra.launcher._target_.endswith("RayLauncher")


def test_unknown_names_and_keys_give_clear_errors():
    with pytest.raises(Exception, match="Available options in 'agent'"):
        _compose(["agent=nope"])
    with pytest.raises(Exception, match=r"Could not override 'agent\.nope'"):
        _compose(["agent.nope=1"])
    env = gym.make("soppi_gym/CartPoleSwingUp-v0")
    with pytest.raises(ValueError, match=r"unknown agent 'nope'; expected one of \['mppi', 'posterior_soppi', 'sb3'"):
        build_agent({"name": "nope"}, env)
    with pytest.raises(ValueError, match=r"unknown hyperparameter\(s\) \['svgd_steps'\] for agent mppi"):
        build_agent({"name": "mppi", "svgd_steps": 3}, env)
    with pytest.raises(ValueError, match=r"does not exist \(agent\.path must name a pickle-free export folder"):
        build_agent({"name": "sb3", "path": "missing.zip"}, env)


# -- runs ------------------------------------------------------------------------------------------------
def test_run_experiment_writes_a_complete_record_and_skips_a_rerun(tmp_path):
    cfg = _compose(["agent=mppi", "agent.num_samples=32", "agent.horizon=10", "episode_steps=5", "progress=false"])
    record = run_experiment(cfg, tmp_path)
    saved = load_result(tmp_path / "result.json")
    assert saved["label"] == record["label"] == "MPPI H=10, K=32, update=noise"
    assert set(CARTPOLE_METRICS) <= set(saved["metrics"])
    series = saved["series"]
    assert len(series["t"]) == len(series["action"]) == len(series["cost"]) == len(series["planner_ms"]) == 5
    assert np.array(series["state"]).shape == (5, 4) and saved["config"]["agent"]["num_samples"] == 32
    assert saved["first_actions"]["0"]["weights"] and not list(tmp_path.glob(".*tmp"))
    mtime = (tmp_path / "result.json").stat().st_mtime_ns
    run_experiment(cfg, tmp_path)  # a rerun skips the finished run
    assert (tmp_path / "result.json").stat().st_mtime_ns == mtime
    (tmp_path / "result.json").write_text('{"status": "comp')  # a run killed mid-write is redone
    run_experiment(cfg, tmp_path)
    assert load_result(tmp_path / "result.json")["seed"] == 0


def test_cli_sweep_report_rerun_and_corrupt_record(tmp_path):
    args = ["-m", "agent=mppi,soppi", "agent.num_samples=32", "agent.horizon=10", "seed=0,1", "episode_steps=20",
            "name=tiny", "progress=false"]
    first = _cli(args, tmp_path)
    assert first.returncode == 0, first.stderr[-3000:]
    records = sorted((tmp_path / "multirun" / "tiny").rglob("result.json"))
    assert len(records) == 4
    mtimes = [p.stat().st_mtime_ns for p in records]
    again = _cli(args, tmp_path)
    assert again.returncode == 0 and again.stderr.count("skipping") + again.stdout.count("skipping") == 4
    assert [p.stat().st_mtime_ns for p in records] == mtimes
    records[0].write_text("{ not json")
    report = subprocess.run([sys.executable, "-m", "soppi_gym.report", str(tmp_path / "multirun" / "tiny")],
                            capture_output=True, text=True, timeout=300)
    assert report.returncode == 0, report.stderr[-3000:]
    text = (tmp_path / "multirun" / "tiny" / "report.md").read_text()
    assert "Skipped 1 unusable record" in text and "3 complete runs in 2 rows" in text
    assert "| SOPPI H=10, K=32, update=noise vs MPPI H=10, K=32, update=noise | Welch p |" in text
    assert (tmp_path / "multirun" / "tiny" / "response.png").stat().st_size > 0
    assert (tmp_path / "multirun" / "tiny" / "first_actions.png").stat().st_size > 0


def test_cli_single_run_lands_in_the_rl_zoo_layout_and_console_script(tmp_path):
    result = _cli(["agent=mppi", "agent.num_samples=16", "agent.horizon=5", "episode_steps=3", "seed=7",
                   "progress=false"], tmp_path)
    assert result.returncode == 0, result.stderr[-3000:]
    assert load_result(tmp_path / "logs" / "mppi" / "cartpole_swingup_7" / "result.json")["seed"] == 7
    script = Path(sys.executable).with_name("soppi-gym")
    if script.exists():
        help_text = subprocess.run([str(script), "--help"], capture_output=True, text=True, timeout=120)
        assert help_text.returncode == 0 and "agent: mppi, posterior_soppi, sb3, soppi" in help_text.stdout


def test_optuna_sweeper_tunes_on_the_objective(tmp_path):
    result = _cli(["+experiment=tune_soppi", "hydra.sweeper.n_trials=2", "agent.num_samples=16", "agent.horizon=5",
                   "episode_steps=3"], tmp_path)
    assert result.returncode == 0, result.stderr[-3000:]
    best = yaml.safe_load((tmp_path / "multirun" / "tune_soppi" / "optimization_results.yaml").read_text())
    records = [load_result(p) for p in (tmp_path / "multirun" / "tune_soppi").rglob("result.json")]
    assert len(records) == 2
    assert best["best_value"] == pytest.approx(min(r["metrics"]["mse_theta"] for r in records))


def test_sb3_model_trains_and_runs_through_the_same_runner(tmp_path):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    train = subprocess.run([sys.executable, "-m", "soppi_gym.train_sb3", "algo=ppo", "n_envs=1",
                            "total_timesteps=256", "algo_kwargs={n_steps: 128, batch_size: 64, n_epochs: 1}",
                            "eval_freq=128", "final_eval_episodes=1",
                            "env.kwargs.episode_seconds=0.5", "progress=false"],
                           cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert train.returncode == 0, train.stderr[-3000:]
    model_dir = tmp_path / "logs" / "train_sb3" / "ppo" / "cartpole_swingup_0"
    summary = json.loads((model_dir / "train_result.json").read_text())
    assert summary["eval_mean_length"] == 25 and (model_dir / "model_vecnormalize.pkl").exists()
    run = _cli(["agent=sb3", f"agent.path={model_dir}", "episode_steps=10", "progress=false"], tmp_path)
    assert run.returncode == 0, run.stderr[-3000:]  # the run folder's pickle-free export
    record = load_result(tmp_path / "logs" / "sb3" / "cartpole_swingup_0" / "result.json")
    assert record["label"] == "SB3 PPO (sampled actions)" and len(record["series"]["action"]) == 10  # the task samples

    from soppi_gym.agents.sb3 import SB3Agent
    from soppi_gym.agents.sb3_files import load_pickled_statistics
    from soppi_gym.envs.observation_features import angle_features

    zipped = SB3Agent.load(model_dir / "model.zip", trust_pickle=True)  # SB3's own files: θ as (cos, sin) inside
    agent = SB3Agent(zipped.model, *load_pickled_statistics(model_dir / "model_vecnormalize.pkl"), angle_dims=[2])
    exported = SB3Agent.load(model_dir)
    observation = np.array([0.1, -0.2, 3.0, 0.5])
    expected, _ = agent.model.predict(agent.normalize(observation), deterministic=True)
    np.testing.assert_array_equal(agent.predict(observation)[0], expected)
    np.testing.assert_array_equal(exported.predict(observation)[0], expected)
    assert not np.allclose(agent.normalize(observation), angle_features(observation, [2]))  # statistics applied


def test_learned_dynamics_train_and_plan_through_the_app(tmp_path):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    train = subprocess.run([sys.executable, "-m", "soppi_gym.train_dynamics", "env=inverted_pendulum",
                            "num_steps=600", "workers=2", "epochs=3", "hidden_size=16", "progress=false"],
                           cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert train.returncode == 0, train.stderr[-3000:]
    run_dir = tmp_path / "logs" / "train_dynamics" / "inverted_pendulum_0"
    summary = json.loads((run_dir / "train_result.json").read_text())
    assert summary["num_transitions"] == 600 and summary["held_out"]["model_mse"] > 0
    assert "held-out one-step MSE" in train.stdout
    run = _cli(["agent=soppi", "env=inverted_pendulum", "agent.gradient_model=learned",
                f"agent.gradient_weights={run_dir / 'dynamics.pt'}", "agent.num_samples=16", "agent.horizon=5",
                "agent.nthread=1", "episode_steps=5", "progress=false"], tmp_path)
    assert run.returncode == 0, run.stderr[-3000:]
    record = load_result(tmp_path / "logs" / "soppi" / "inverted_pendulum_0" / "result.json")
    assert record["metrics"]["length"] == 5 and record["metrics"]["return"] == 5
    from soppi_gym.experiments.report import write_report

    write_report(tmp_path / "logs", out_dir=tmp_path / "report")
    assert (tmp_path / "report" / "pendulum.png").exists()  # the pendulum's own figure,
    assert not (tmp_path / "report" / "response.png").exists()  # not the cart-pole's (other state layout)
    bad = _cli(["agent=soppi", "env=hopper", "agent.gradient_model=learned",
                f"agent.gradient_weights={run_dir / 'dynamics.pt'}", "episode_steps=2", "progress=false"], tmp_path)
    assert bad.returncode != 0 and "dynamics.pt was trained for nx=4" in bad.stderr


# -- records and statistics --------------------------------------------------------------------------------
def test_write_json_atomic_turns_arrays_and_non_finite_values_into_json(tmp_path):
    path = write_json_atomic(tmp_path / "r.json", {"a": np.arange(3), "b": math.inf, "c": (np.float32(1.5),)})
    assert json.loads(path.read_text()) == {"a": [0, 1, 2], "b": None, "c": [1.5]}
    with pytest.raises(ValueError, match=r"field .status.: expected .complete."):
        load_result(path)


def test_welch_and_paired_p_values_match_scipy():
    rng = np.random.default_rng(0)
    a, b = rng.normal(0.0, 1.0, 12), rng.normal(0.5, 2.0, 9)
    assert welch_less(a, b) == pytest.approx(stats.ttest_ind(a, b, equal_var=False, alternative="less").pvalue)
    x, y = dict(enumerate(a[:9])), dict(enumerate(b))
    diff, p, n = paired_less(x, y)
    assert n == 9 and diff == pytest.approx(np.mean(a[:9] - b))
    assert p == pytest.approx(stats.ttest_rel(a[:9], b, alternative="less").pvalue)
    assert math.isnan(welch_less([1.0], [2.0, 3.0]))


def _run(label, seed, value, metric="mse_theta", **agent):
    return {"label": label, "seed": seed, "agent": agent.get("name", "mppi"),
            "config": {"agent": {"name": "mppi", "num_samples": 500, **agent}, "env": {"name": "cartpole_swingup"}},
            "metrics": {metric: value}}


def test_rows_split_when_settings_differ_and_report_handles_not_settled(tmp_path):
    runs = [_run("A", 0, 1.0, svgd_step_size=0.5), _run("A", 1, 1.1, svgd_step_size=0.5),
            _run("A", 0, 2.0, svgd_step_size=1.0)]
    rows = group_runs(runs)
    assert [r.label for r in rows] == ["A, svgd_step_size=0.5", "A, svgd_step_size=1.0"]
    assert Row("B", [_run("B", 0, None)]).values("mse_theta") == {}
    runs = [_run("A", 0, 1.0, "ts_theta_5"), _run("A", 1, None, "ts_theta_5"), _run("B", 0, 2.0, "ts_theta_5"),
            _run("B", 1, 3.0, "ts_theta_5")]
    for i, run in enumerate(runs):
        write_json_atomic(tmp_path / f"r{i}" / "result.json", {**run, "status": "complete"})
    text = write_report(tmp_path, comparisons=[["A", "B"]], figures=False).read_text()
    assert "| A | 2 | 1.000 | ts_theta_5: 1 |" in text and "| A vs B | Welch p |" in text
