"""Issue 17 §3: one source of truth for hyperparameters.

Each task's tuned values live in ``soppi_gym/envs/defaults`` (one module per task, keyed by planner config);
the agent applies them in Python and the CLI resolves them through the same function (the Hydra agent
configs keep ``null``). Here: every (agent config, env config) pair resolves the same planner config from
Hydra and from Python, the agent configs list exactly the dataclasses' fields with their defaults (or null),
and no planner tuning is left in the Hydra configs.
"""

import ast
import dataclasses
from pathlib import Path

import gymnasium as gym
import pytest
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

import soppi_gym
from soppi_gym.agents import AGENTS, SVGMPPIAgent
from soppi_gym.core import MPPIConfig, PosteriorSOPPIConfig, SOPPIConfig, SteinMPCConfig, SVGMPPIConfig
from soppi_gym.envs.defaults import TASK_DEFAULTS, TASK_MODULES, no_defaults, task_defaults
from soppi_gym.envs.mujoco_tasks import env_name
from soppi_gym.experiments.app import build_agent, make_env

CONFIGS = Path(soppi_gym.__file__).parent / "hydra_configs"
DEFAULTS = Path(soppi_gym.__file__).parent / "envs" / "defaults"
ENV_CHOICES = sorted(p.stem for p in (CONFIGS / "env").glob("*.yaml"))

VARIANTS = {
    "mppi": ("mppi", {}),
    "posterior_soppi": ("posterior_soppi", {}),
    "soppi": ("soppi", {}),
    "soppi_noisy": ("soppi", {"gradient_noise_std": 1.0}),
    "stein_mpc": ("stein_mpc", {}),
    "stein_mpc_autograd": ("stein_mpc", {"grad_mode": "autograd"}),
    "stein_mpc_noisy": ("stein_mpc", {"grad_mode": "autograd", "gradient_noise_std": 1.0}),
    "svg_mppi": ("svg_mppi", {}),
    "svg_mppi_autograd": ("svg_mppi", {"grad_mode": "autograd"}),
    "svg_mppi_noisy": ("svg_mppi", {"grad_mode": "autograd", "gradient_noise_std": 1.0}),
}
"""Each planner agent config group: the agent it builds and its explicit keywords (what the variant is:
gradient mode and noise; ``gradient_iterations``/``gradient_noise`` at their top-level defaults)."""

AGENT_KEYWORDS = {"gradient_model", "gradient_weights", "nthread", "reference", "reference_weight", "trust_pickle"}
"""Keys of the agent configs that are agent keywords, not config fields (``experiments.app._AGENT_KEYS``)."""

_ENVS: dict[str, gym.Env] = {}


def _compose(overrides: list[str]):
    with initialize_config_module(config_module="soppi_gym.hydra_configs", version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


def _env(choice: str) -> gym.Env:
    # one env per env config and test process (building it is the slow part for MuJoCo envs)
    if choice not in _ENVS:
        _ENVS[choice] = make_env(OmegaConf.to_container(_compose([f"env={choice}"]).env, resolve=True))
    return _ENVS[choice]


def _field_defaults(config_class: type) -> dict:
    return {f.name: f.default for f in dataclasses.fields(config_class)}


def test_every_agent_config_group_is_a_known_variant():
    groups = {p.stem for p in (CONFIGS / "agent").glob("*.yaml")} - {"sb3"}
    assert groups == set(VARIANTS)


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_agent_configs_list_the_dataclass_fields_with_their_defaults_or_null(variant):
    """Every config field is overridable (agent.<field>=...); a non-null value is the dataclass default,
    except the variant's own keywords (grad_mode, gradient noise)."""
    name, keywords = VARIANTS[variant]
    agent = OmegaConf.to_container(_compose([f"agent={variant}"]).agent, resolve=True)
    config_class = AGENTS[name].config_class
    defaults = _field_defaults(config_class)
    agent_keys = AGENT_KEYWORDS - ({"gradient_model", "gradient_weights"} if name == "mppi" else set())
    assert set(agent) == set(defaults) | {"name", "label"} | agent_keys
    assert agent["name"] == name
    explicit = {k: v for k, v in agent.items() if k in defaults and v is not None and v != defaults[k]}
    assert explicit == keywords


@pytest.mark.parametrize("env", ENV_CHOICES)
@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_python_and_hydra_resolve_the_same_config(variant, env):
    """``python -m soppi_gym agent=<variant> env=<env>`` and ``AGENTS[name](env, **the variant's keywords)``
    build the same planner config (no small K/H override: the full configs are compared, without planning)."""
    name, keywords = VARIANTS[variant]
    cfg = _compose([f"agent={variant}", f"env={env}"])
    from_hydra = build_agent(OmegaConf.to_container(cfg.agent, resolve=True), _env(env))
    from_python = AGENTS[name](_env(env), **keywords)
    assert type(from_hydra.config) is type(from_python.config)
    assert from_hydra.config == from_python.config


def test_the_push_svg_mppi_divergence_is_gone():
    """The old divergence: Python gave SVG-MPPI in autograd mode on the push task the config default 0.05
    (``guide_step_size=None``), the CLI the tuned 0.2 from a Hydra hyperparams file."""
    env = _env("panda_push")
    python = SVGMPPIAgent(env, grad_mode="autograd").config
    hydra = build_agent(OmegaConf.to_container(_compose(["agent=svg_mppi_autograd", "env=panda_push"]).agent,
                                               resolve=True), env).config
    assert python.guide_step_size == hydra.guide_step_size == 0.2
    assert SVGMPPIAgent(env).config.guide_step_size is None  # the score mode keeps its default σ_g²/2


def test_task_defaults_depend_on_the_given_keywords():
    push = TASK_DEFAULTS["PandaPush"]
    assert push(SVGMPPIConfig, {"grad_mode": "autograd"})["guide_step_size"] == 0.2
    assert "guide_step_size" not in push(SVGMPPIConfig, {})
    assert "guide_step_size" not in push(SVGMPPIConfig, {"grad_mode": "score"})
    assert "step_size" not in push(SteinMPCConfig, {"grad_mode": "autograd"})  # its default was the best
    assert push(SOPPIConfig, {})["svgd_step_size"] == 0.1 and "svgd_step_size" not in push(MPPIConfig, {})


@pytest.mark.parametrize("task", sorted(TASK_DEFAULTS))
def test_a_task_tuned_soppi_step_never_reaches_posterior_soppi(task):
    """SOPPI's ε is a step in action units, Posterior SOPPI's a multiple of σ²: the two share the field's name only.
    The old tables gave every planner ``{**EVERY_PLANNER, **SOPPI}``, so Posterior SOPPI ran SOPPI's ε (0.1 on the
    walker, 0.03 on the point mass), a value nobody tuned for it. Now it gets its own table's ε or its default."""
    own = getattr(TASK_MODULES[task], "POSTERIOR_SOPPI", {})
    posterior = TASK_DEFAULTS[task](PosteriorSOPPIConfig, {})
    assert posterior.get("svgd_step_size") == own.get("svgd_step_size")
    assert {"num_samples", "horizon", "noise_sigma", "temperature"} <= set(posterior)  # the shared values reach it
    PosteriorSOPPIConfig(**posterior)


@pytest.mark.parametrize("task", sorted(TASK_DEFAULTS))
@pytest.mark.parametrize("config_class", [MPPIConfig, SOPPIConfig, SteinMPCConfig, SVGMPPIConfig])
def test_task_defaults_are_fields_of_the_config_and_build_it(task, config_class):
    for given in ({}, {"grad_mode": "autograd"} if hasattr(config_class, "grad_mode") else {}):
        values = TASK_DEFAULTS[task](config_class, given)
        assert set(values) <= set(_field_defaults(config_class))
        assert {"num_samples", "horizon", "noise_sigma", "temperature"} <= set(values)  # every task sets them
        config_class(**values, **given)


def test_every_env_config_has_task_defaults():
    for choice in ENV_CHOICES:
        assert task_defaults(env_name(_env(choice))) is not no_defaults, choice
    assert task_defaults("NoSuchEnv") is no_defaults and no_defaults(MPPIConfig, {}) == {}


def test_python_and_cli_agree_on_the_cartpole_defaults():
    cfg = _compose(["agent=mppi", "agent.num_samples=1000"])
    assert cfg.agent.num_samples == 1000 and cfg.agent.horizon is None  # the task's value, not Hydra's
    config = build_agent(OmegaConf.to_container(cfg.agent, resolve=True), _env("cartpole_swingup")).config
    assert (config.num_samples, config.horizon, config.noise_sigma, config.temperature) == (1000, 80, 3.0, 10.0)


def test_no_planner_tuning_is_left_in_the_hydra_configs():
    """The only per-(agent, env) Hydra files left are the SB3 row's policy (not planner tuning)."""
    files = sorted(p.relative_to(CONFIGS / "hyperparams") for p in (CONFIGS / "hyperparams").rglob("*.yaml"))
    assert files and all(p.parts[0] == "sb3" for p in files), files
    cfg = _compose(["agent=sb3", "env=walker2d"])
    assert Path(cfg.agent.path).joinpath("policy.json").is_file()


def test_the_defaults_modules_import_only_the_core():
    for path in DEFAULTS.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("soppi_gym"):
                core = node.module == "soppi_gym.core" or node.module.startswith("soppi_gym.core.")
                assert core or node.module.startswith("soppi_gym.envs.defaults"), path
            elif isinstance(node, ast.Import):
                assert not any(a.name.startswith("soppi_gym") for a in node.names), path
