"""Issue 19: defaults for an env nobody tuned. σ from the action box (``noise_sigma=None``: ``sigma_fraction`` ×
the half-range), an adaptive temperature by default (``temperature=None``: λ from each step's costs, the ESS at
``target_ess`` of the samples), for all four planners; a task's tuned fixed values stay as they were."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces

import soppi_gym  # noqa: F401
from soppi_gym import MPPIAgent, SOPPIAgent, SteinMPCAgent, SVGMPPIAgent
from soppi_gym.core import (
    DEFAULT_SIGMA_FRACTION,
    DEFAULT_TARGET_ESS,
    MPPIConfig,
    MPPIPlanner,
    SOPPIConfig,
    SteinMPCConfig,
    SteinMPCPlanner,
    SVGMPPIConfig,
    SVGMPPIPlanner,
)
from soppi_gym.core.weighting import MIN_TARGET_ESS
from soppi_gym.envs.cartpole_swingup import cartpole_swingup_cost
from soppi_gym.models.cartpole import CartPoleDynamics

CONFIGS = [MPPIConfig, SOPPIConfig, SteinMPCConfig, SVGMPPIConfig]


def _expected_ess(k):
    # the default target: 0.02 K, never fewer than 5 samples (or K)
    return min(max(DEFAULT_TARGET_ESS * k, min(MIN_TARGET_ESS, k)), k)
AGENTS = [MPPIAgent, SOPPIAgent, SteinMPCAgent, SVGMPPIAgent]


def _reacher_cost(x, u):
    # Reacher-v5: x = [qpos (2 joints, 2 target), qvel]; a cost nobody tuned (a joint-space stand-in)
    return (x[:, 0] - 1.0) ** 2 + (x[:, 1] + 0.5) ** 2 + 0.01 * (u**2).sum(-1)


# -- σ from the action space -------------------------------------------------------------------------
def test_the_library_defaults_are_documented_constants():
    assert DEFAULT_SIGMA_FRACTION == 0.5 and DEFAULT_TARGET_ESS == 0.02
    for config_class in CONFIGS:
        config = config_class()
        assert config.noise_sigma is None and config.sigma_fraction is None
        assert config.temperature is None and config.target_ess is None and config.adaptive
        assert config.ess_fraction == DEFAULT_TARGET_ESS


@pytest.mark.parametrize("config_class", CONFIGS)
def test_sigma_is_a_fraction_of_each_dimensions_half_range(config_class):
    config = config_class(action_low=(-1.0, 0.0, -4.0), action_high=(1.0, 1.0, 2.0))
    assert config.resolved_noise_sigma() == pytest.approx((0.5, 0.25, 1.5))
    assert config_class(action_low=-2.0, action_high=2.0, sigma_fraction=0.5).resolved_noise_sigma() == (1.0,)
    assert config_class(noise_sigma=0.7).resolved_noise_sigma() == (0.7,)  # explicit σ, no bounds needed


def test_an_agent_takes_sigma_from_the_envs_box():
    env = gym.make("Reacher-v5")  # actions in [-1, 1]², no shipped cost or tuned values
    agent = MPPIAgent(env, cost=_reacher_cost, nthread=1, num_samples=8, horizon=3)
    torch.testing.assert_close(agent.planner.sigma, torch.full((2,), 0.5))
    agent = MPPIAgent(env, cost=_reacher_cost, nthread=1, num_samples=8, horizon=3, sigma_fraction=0.1)
    torch.testing.assert_close(agent.planner.sigma, torch.full((2,), 0.1))


@pytest.mark.parametrize("config_class", CONFIGS)
@pytest.mark.parametrize(("low", "high"), [(None, None), (-1.0, None), (-np.inf, 1.0), ((-1.0, -np.inf), (1.0, 1.0))])
def test_unbounded_actions_need_an_explicit_sigma(config_class, low, high):
    config = config_class(action_low=low, action_high=high)
    with pytest.raises(ValueError, match=r"noise_sigma=None takes σ.*unbounded.*pass noise_sigma="):
        config.resolved_noise_sigma()


@pytest.mark.parametrize("planner_class", [MPPIPlanner, SteinMPCPlanner, SVGMPPIPlanner])
def test_a_planner_without_bounds_or_sigma_says_so(planner_class):
    config = planner_class.config_class(num_samples=8, horizon=3)
    with pytest.raises(ValueError, match=r"unbounded.*pass noise_sigma="):
        planner_class(config, CartPoleDynamics(), cartpole_swingup_cost())


def test_an_unbounded_box_needs_an_explicit_sigma():
    def cost(x, u):
        return (x**2).sum(-1)

    box = spaces.Box(-np.inf, np.inf, shape=(1,), dtype=np.float32)
    with pytest.raises(ValueError, match=r"unbounded.*pass noise_sigma="):
        MPPIAgent(model=CartPoleDynamics(), cost=cost, action_space=box, num_samples=8, horizon=3)
    agent = MPPIAgent(model=CartPoleDynamics(), cost=cost, action_space=box, num_samples=8, horizon=3, noise_sigma=2.0)
    assert agent.planner.sigma.tolist() == [2.0]


@pytest.mark.parametrize("config_class", CONFIGS)
def test_bad_sigma_settings_name_the_field(config_class):
    with pytest.raises(ValueError, match=r"noise_sigma.*sigma_fraction.*not both"):
        config_class(noise_sigma=1.0, sigma_fraction=0.3)
    for value in (0.0, -0.1, float("nan"), float("inf"), "x", True):
        with pytest.raises(ValueError, match="sigma_fraction"):
            config_class(sigma_fraction=value)
    with pytest.raises(ValueError, match="no range"):
        config_class(action_low=(0.0, -1.0), action_high=(0.0, 1.0)).resolved_noise_sigma()


# -- the adaptive temperature, the default -------------------------------------------------------------
@pytest.mark.parametrize("config_class", CONFIGS)
def test_a_fixed_temperature_and_a_target_ess_are_exclusive(config_class):
    with pytest.raises(ValueError, match=r"temperature=2\.0.*target_ess=0\.2.*not both"):
        config_class(temperature=2.0, target_ess=0.2)
    assert not config_class(temperature=2.0).adaptive
    assert config_class(target_ess=0.2).ess_fraction == 0.2


@pytest.mark.parametrize("agent_class", AGENTS)
def test_every_planner_runs_out_of_the_box_on_a_stock_env_and_records_lambda_and_ess(agent_class):
    env = gym.make("Reacher-v5")
    kwargs = {"num_samples": 16, "horizon": 4, "nthread": 1}
    if agent_class is SOPPIAgent:
        kwargs["gradient_model"] = "finite_difference"
    agent = agent_class(env, cost=_reacher_cost, **kwargs)
    assert agent.config.temperature is None and agent.config.noise_sigma is None
    observation, _ = env.reset(seed=0)
    for _ in range(2):
        action, _ = agent.predict(observation)
        assert np.isfinite(action).all()
        observation, *_ = env.step(action)
    extras = agent.last_diagnostics.extras
    if agent_class is not SteinMPCAgent:  # Stein MPC ranks particles; its λ is inside its score
        assert torch.isfinite(extras["temperature"]) and extras["temperature"].item() > 0
        if agent_class is SVGMPPIAgent:  # λ from the task costs; the prior's pull is added after
            assert 1.0 <= extras["ess"].item() <= 16.0
        else:
            assert extras["ess"].item() == pytest.approx(_expected_ess(16), rel=0.05)


def test_the_adaptive_default_weights_reach_the_target_for_any_cost_scale():
    """The same plan for a cost × 1000: λ scales with the costs, so nothing is to be retuned."""
    env = gym.make("soppi_gym/CartPoleSwingUp-v0")
    base = cartpole_swingup_cost()

    class Scaled:
        def running(self, x, u, t=0):
            return 1000.0 * base.running(x, u, t)

        def terminal(self, x):
            return 1000.0 * base.terminal(x)

    plans = []
    for cost in (base, Scaled()):
        agent = MPPIAgent(env, model=CartPoleDynamics(), cost=cost, num_samples=64, horizon=10, temperature=None,
                          seed=1)
        observation, _ = env.reset(seed=0)
        agent.predict(observation)
        plans.append(agent.last_diagnostics.plan)
        assert agent.last_diagnostics.extras["ess"].item() == pytest.approx(_expected_ess(64), rel=0.02)
    torch.testing.assert_close(plans[0], plans[1], rtol=1e-3, atol=1e-3)


@pytest.mark.parametrize(("agent_class", "extra"), [(SteinMPCAgent, {"num_particles": 2}), (SVGMPPIAgent, {})])
def test_the_gradient_baselines_autograd_mode_is_finite_out_of_the_box(agent_class, extra):
    env = gym.make("soppi_gym/CartPoleSwingUp-v0")
    agent = agent_class(env, num_samples=16, horizon=5, grad_mode="autograd", iterations=2, temperature=None,
                        **extra) if agent_class is SteinMPCAgent else agent_class(
        env, num_samples=16, horizon=5, grad_mode="autograd", guide_iterations=2, temperature=None)
    observation, _ = env.reset(seed=0)
    action, _ = agent.predict(observation)
    assert np.isfinite(action).all() and agent.config.temperature is None


def test_gradient_temperature_is_the_costs_scale_for_one_sequence():
    planner = SVGMPPIPlanner(SVGMPPIConfig(noise_sigma=1.0, num_samples=8, horizon=3), CartPoleDynamics(),
                             cartpole_swingup_cost())
    assert planner.gradient_temperature(torch.tensor([-250.0])).item() == 250.0
    assert planner.gradient_temperature(torch.tensor([0.0])).item() == 1.0  # no scale: 1
    assert planner.gradient_temperature(torch.tensor([float("nan"), 1.0, 3.0])).item() == pytest.approx(1.0)
    fixed = SVGMPPIPlanner(SVGMPPIConfig(noise_sigma=1.0, temperature=3.0, num_samples=8, horizon=3),
                           CartPoleDynamics(), cartpole_swingup_cost())
    assert fixed.gradient_temperature(torch.tensor([-250.0])) == 3.0


# -- a task's tuned values stay; asking for the adaptive λ or a σ fraction displaces them ------------------
def test_the_cartpole_keeps_its_tuned_fixed_values():
    agent = MPPIAgent(gym.make("soppi_gym/CartPoleSwingUp-v0"))
    assert agent.config.temperature == 10.0 and agent.config.noise_sigma == 3.0 and not agent.config.adaptive


def test_target_ess_and_sigma_fraction_displace_the_tasks_fixed_values():
    env = gym.make("soppi_gym/CartPoleSwingUp-v0")
    agent = MPPIAgent(env, target_ess=0.2, sigma_fraction=0.1, num_samples=8, horizon=3)
    assert agent.config.temperature is None and agent.config.target_ess == 0.2
    assert agent.config.noise_sigma is None
    high = float(env.action_space.high[0])
    assert agent.planner.sigma.tolist() == pytest.approx([0.1 * high])
    with pytest.raises(ValueError, match="not both"):  # both given explicitly: the config's error
        MPPIAgent(env, target_ess=0.2, temperature=5.0)
    assert MPPIAgent(env, temperature=None, num_samples=8, horizon=3).config.adaptive  # Python: None = adaptive


def test_hydra_target_ess_gives_the_adaptive_temperature_on_the_cartpole():
    from hydra import compose, initialize_config_module

    from soppi_gym.experiments.app import build_agent, make_env

    with initialize_config_module(config_module="soppi_gym.hydra_configs", version_base=None):
        cfg = compose(config_name="config", overrides=["agent=mppi", "agent.target_ess=0.2", "agent.num_samples=8",
                                                       "agent.horizon=3"])
    agent = build_agent(cfg.agent, make_env(cfg.env))
    assert agent.config.temperature is None and agent.config.target_ess == 0.2 and agent.config.noise_sigma == 3.0


# -- the record and the report show λ and the ESS of each step --------------------------------------------
def test_the_app_records_lambda_and_ess_per_step_and_the_report_shows_them(tmp_path):
    from hydra import compose, initialize_config_module

    from soppi_gym.experiments.app import execute_run
    from soppi_gym.experiments.report import write_report

    for overrides, folder in ((["agent.target_ess=0.5"], "adaptive"), ([], "fixed")):
        with initialize_config_module(config_module="soppi_gym.hydra_configs", version_base=None):
            cfg = compose(config_name="config", overrides=["agent=mppi", "agent.num_samples=16", "agent.horizon=4",
                                                           "episode_steps=3", "progress=false", *overrides])
        record = execute_run(cfg, tmp_path / folder).record
        lam, ess = record["series"]["temperature"], record["series"]["ess"]
        assert len(lam) == len(ess) == 3
        if folder == "adaptive":
            assert ess == pytest.approx([8.0] * 3, rel=0.02)
        else:
            assert lam == [10.0] * 3  # the cart-pole's tuned fixed λ
    text = write_report(tmp_path, figures=False).read_text()
    assert "## Temperature and effective sample size" in text
    lines = [line for line in text.splitlines() if line.startswith("| MPPI")]
    assert any("| adaptive |" in line and "| 0.500 |" in line for line in lines), lines
    assert any("| fixed | 10.00 |" in line for line in lines), lines


def test_the_report_states_each_rows_tuning_budget(tmp_path, monkeypatch):
    from hydra import compose, initialize_config_module

    from soppi_gym.envs.defaults import cartpole_swingup
    from soppi_gym.experiments.app import execute_run
    from soppi_gym.experiments.report import write_report

    with initialize_config_module(config_module="soppi_gym.hydra_configs", version_base=None):
        cfg = compose(config_name="config", overrides=["agent=mppi", "agent.num_samples=8", "agent.horizon=3",
                                                       "episode_steps=2", "progress=false"])
    execute_run(cfg, tmp_path / "run")
    text = write_report(tmp_path, figures=False).read_text()
    assert "## Tuning budget per row" in text
    assert "`soppi_gym/envs/defaults/cartpole_swingup.py` (no helper budget recorded" in text
    assert "fixed λ = 10.0" in text and "set by the run: num_samples=8, horizon=3" in text
    monkeypatch.setattr(cartpole_swingup, "TUNING", {"mppi": {"trials": 30, "seeds": [100, 101], "episode_steps": 300,
                                                              "objective": "mse_theta", "direction": "minimize"}})
    text = write_report(tmp_path, figures=False).read_text()
    assert "tuned by the helper on 30 trials × tuning seeds [100, 101] × 300 steps (minimize mse_theta)" in text


def test_the_readme_quick_start_for_your_own_env_runs():
    """The README's "Your own env" snippet, as written (3 steps instead of 50)."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    section = text.split("### Your own env", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, flags=re.DOTALL).group(1)
    assert "MPPIAgent(env, cost=reach)" in code and "range(50)" in code
    namespace: dict = {}
    exec(compile(code.replace("range(50)", "range(3)"), "README.md", "exec"), namespace)
    agent = namespace["agent"]
    assert agent.config.noise_sigma is None and agent.config.temperature is None
    assert agent.planner.sigma.tolist() == [0.5, 0.5] and np.isfinite(namespace["action"]).all()


# -- bad input: the adaptive λ never gives NaN weights -----------------------------------------------------
class _BadCost:
    """A cost of one of the degenerate kinds: all NaN, partly NaN/inf, constant."""

    def __init__(self, kind):
        self.kind = kind

    def running(self, x_next, u, t=0):
        base = (x_next**2).sum(-1) + (u**2).sum(-1)
        if self.kind == "nan":
            return base * float("nan")
        if self.kind == "constant":
            return torch.full_like(base, 3.0)
        mixed = base.clone()
        mixed.view(-1)[::3] = float("nan")
        mixed.view(-1)[1::3] = float("inf")
        return mixed

    def terminal(self, x):
        return torch.zeros(x.shape[:-1], dtype=x.dtype)


@pytest.mark.parametrize("kind", ["nan", "constant", "mixed"])
@pytest.mark.parametrize("num_samples", [1, 16])
@pytest.mark.parametrize("planner_class", [MPPIPlanner, SteinMPCPlanner, SVGMPPIPlanner])
def test_adaptive_weights_stay_finite_for_degenerate_costs(planner_class, num_samples, kind):
    extra = {"num_particles": 1} if planner_class is SteinMPCPlanner else {}
    config = planner_class.config_class(num_samples=num_samples, horizon=4, action_low=-10.0, action_high=10.0,
                                        **extra)
    planner = planner_class(config, CartPoleDynamics(), _BadCost(kind))
    action, state = planner.plan(torch.zeros(4), planner.initial_state(0))
    assert torch.isfinite(action).all()
    last = state.last
    assert torch.isfinite(last.weights).all() and last.weights.sum().item() == pytest.approx(1.0, rel=1e-5)
    if "temperature" in last.extras:
        assert torch.isfinite(last.extras["temperature"]) and last.extras["temperature"].item() > 0


# -- review fixes -----------------------------------------------------------------------------------------
def _tiny_run(tmp_path, folder, *overrides):
    from hydra import compose, initialize_config_module

    from soppi_gym.experiments.app import execute_run

    with initialize_config_module(config_module="soppi_gym.hydra_configs", version_base=None):
        cfg = compose(config_name="config", overrides=["agent=mppi", "agent.num_samples=8", "agent.horizon=3",
                                                       "episode_steps=2", "progress=false", *overrides])
    return execute_run(cfg, tmp_path / folder)


def test_a_changed_library_default_is_another_run(tmp_path, monkeypatch):
    from soppi_gym.core import types

    first = _tiny_run(tmp_path, "run", "agent.target_ess=0.5")
    assert first.record["planner_config"]["target_ess"] == 0.5
    assert _tiny_run(tmp_path, "run", "agent.target_ess=0.5").skipped
    # the library's defaults: the record holds the σ and target ESS they resolved to, so a change is a new run
    env = gym.make("Reacher-v5")
    agent = MPPIAgent(env, cost=_reacher_cost, num_samples=8, horizon=3, nthread=1)
    from soppi_gym.experiments.app import resolved_planner_config

    resolved = resolved_planner_config(agent)
    assert resolved["noise_sigma"] == [0.5, 0.5] and resolved["target_ess"] == DEFAULT_TARGET_ESS
    monkeypatch.setattr(types, "DEFAULT_SIGMA_FRACTION", 0.1)
    monkeypatch.setattr(types, "DEFAULT_TARGET_ESS", 0.25)
    agent = MPPIAgent(env, cost=_reacher_cost, num_samples=8, horizon=3, nthread=1)
    changed = resolved_planner_config(agent)
    assert changed["noise_sigma"] == pytest.approx([0.1, 0.1]) and changed["target_ess"] == 0.25


def test_a_record_without_the_new_null_keys_is_still_this_run(tmp_path):
    import json

    first = _tiny_run(tmp_path, "run")
    path = first.run_dir / "result.json"
    record = json.loads(path.read_text())
    for section in (record["identity"]["agent"], record["config"]["agent"], record["planner_config"]):
        for key in ("sigma_fraction", "target_ess"):
            section.pop(key, None)  # a record written before these fields existed
    record["identity"]["env"].pop("cost", None)
    record["config"]["env"].pop("cost", None)
    path.write_text(json.dumps(record))
    again = _tiny_run(tmp_path, "run")
    assert again.skipped and again.run_dir == first.run_dir


def test_your_own_cost_on_a_task_env_gets_the_adaptive_lambda():
    env = gym.make("InvertedPendulum-v5")  # its task's fixed λ = 0.1 is in its shipped cost's units
    assert MPPIAgent(env, nthread=1).config.temperature == 0.1
    agent = MPPIAgent(env, cost=lambda x, u: 1e4 * x[:, 1] ** 2, nthread=1)
    assert agent.config.temperature is None and agent.config.noise_sigma == 0.3  # σ: the task's, in action units
    assert MPPIAgent(env, cost=lambda x, u: x[:, 1] ** 2, temperature=2.0, nthread=1).config.temperature == 2.0


@pytest.mark.parametrize("bound", [3.4e38, 1e30])
def test_huge_bounds_count_as_unbounded(bound):
    with pytest.raises(ValueError, match=r"unbounded.*pass noise_sigma="):
        MPPIConfig(action_low=-bound, action_high=bound).resolved_noise_sigma()


def test_a_cost_function_with_a_default_argument_is_not_taken_for_a_factory():
    from soppi_gym.experiments.app import build_cost

    env = gym.make("soppi_gym/CartPoleSwingUp-v0")
    assert build_cost({"_target_": "hydra.utils.get_method", "path": f"{__name__}._module_cost"}, env) is _module_cost
    assert build_cost({"_target_": "hydra.utils.get_method", "path": f"{__name__}._module_factory"},
                      env) is _module_cost


def _module_cost(x, u=None):
    return (x**2).sum(-1)


def _module_factory(env):
    return _module_cost


def test_stein_mpc_records_its_lambda_and_ess():
    env = gym.make("soppi_gym/CartPoleSwingUp-v0")
    agent = SteinMPCAgent(env, num_samples=32, horizon=4, temperature=None, num_particles=4)
    observation, _ = env.reset(seed=0)
    agent.predict(observation)
    extras = agent.last_diagnostics.extras
    assert torch.isfinite(extras["temperature"]) and extras["temperature"].item() > 0
    assert 1.0 <= extras["ess"].item() <= 32.0
