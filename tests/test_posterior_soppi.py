"""Posterior SOPPI (an extension, issue 20 §3): MPPI at ε = 0, the score against finite differences, the
batched kernels against the per-timestep ones, the consistent update, the config checks and the agent."""

import ast
import dataclasses
import itertools
import math
from pathlib import Path

import gymnasium as gym
import pytest
import torch
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf
from planner_checks import InfiniteCost, assert_swings_up

from soppi_gym import AGENTS, PosteriorSOPPIAgent, PosteriorSOPPIConfig, make_agent
from soppi_gym.core import (
    MPPIConfig,
    MPPIPlanner,
    PosteriorSOPPIPlanner,
    posterior_soppi,
    rollout_costs,
    rollout_states,
)
from soppi_gym.core.gradients import FiniteDifferenceDynamics
from soppi_gym.core.kernels import binned_svgd_direction, median_bandwidth, svgd_direction
from soppi_gym.core.posterior_soppi import (
    batched_binned_svgd_directions,
    batched_median_bandwidth,
    batched_svgd_directions,
)
from soppi_gym.envs.cartpole_swingup import cartpole_swingup_cost
from soppi_gym.experiments.app import DISPLAY_NAMES, build_agent
from soppi_gym.models.cartpole import CartPoleDynamics

SMALL = {"num_samples": 32, "horizon": 8, "noise_sigma": 3.0, "temperature": 10.0, "action_low": -10.0,
         "action_high": 10.0, "seed": 3}
X0 = torch.tensor([0.1, 0.5, 2.0, 1.0])


def _planner(**overrides) -> PosteriorSOPPIPlanner:
    return PosteriorSOPPIPlanner(PosteriorSOPPIConfig(**{**SMALL, **overrides}), CartPoleDynamics(),
                                 cartpole_swingup_cost())


def _run(planner, steps=3, x0=X0):
    state, out = planner.initial_state(), []
    for i in range(steps):
        action, state = planner.plan(x0 + 0.1 * i, state)
        last = state.last
        out.append((action, state.nominal, last.samples, last.noise, last.costs, last.weights, last.plan,
                    last.extras["temperature"], last.extras["ess"]))
    return out


@pytest.mark.parametrize("update", ["noise", "samples"])
@pytest.mark.parametrize("off", [{"svgd_step_size": 0.0}, {"svgd_steps": 0}])
def test_without_svgd_steps_it_is_mppi_bit_for_bit(off, update):
    mppi = MPPIPlanner(MPPIConfig(**SMALL, update=update), CartPoleDynamics(), cartpole_swingup_cost())
    posterior = _planner(update=update, **off)
    assert not posterior.uses_gradients
    for ours, theirs in zip(_run(posterior), _run(mppi), strict=True):
        for a, b in zip(ours, theirs, strict=True):
            assert torch.equal(a, b)


def _central_differences(function, v, eps):
    flat = v.reshape(-1)
    grad = torch.zeros_like(flat)
    for i in range(flat.numel()):
        plus, minus = flat.clone(), flat.clone()
        plus[i] += eps
        minus[i] -= eps
        grad[i] = (function(plus.view_as(v)) - function(minus.view_as(v))) / (2 * eps)
    return grad.view_as(v)


def test_the_cost_gradient_matches_central_finite_differences_in_float64():
    planner = _planner(dtype="float64", num_samples=3)
    x0 = X0.double()
    v = (torch.randn(3, 8, 1, generator=torch.Generator().manual_seed(0), dtype=torch.float64) * 3).clamp(-9, 9)
    costs, gradient = planner.cost_gradient(x0, v)

    def total(u):
        return rollout_costs(planner.cost, rollout_states(planner.dynamics, x0, u), u, x0).sum()

    torch.testing.assert_close(costs, rollout_costs(planner.cost, rollout_states(planner.dynamics, x0, v), v, x0))
    expected = _central_differences(total, v, 1e-6)
    assert gradient.abs().max() > 1.0  # a real gradient, not zeros
    torch.testing.assert_close(gradient, expected, rtol=1e-6, atol=1e-6)


def test_the_score_is_the_gradient_of_the_log_posterior():
    """``-(1/λ) ∇S - (v - U)/σ²`` against central differences of ``log p(v) = -S(v)/λ - ‖v - U‖²/(2σ²)``."""
    planner = _planner(dtype="float64", num_samples=2, horizon=6, temperature=7.0)
    x0 = X0.double()
    nominal = torch.linspace(-2.0, 3.0, 6, dtype=torch.float64).view(6, 1)
    v = nominal + torch.randn(2, 6, 1, generator=torch.Generator().manual_seed(1), dtype=torch.float64) * 3
    costs, gradient = planner.cost_gradient(x0, v)
    score = planner.score(v, nominal, costs, gradient)

    def log_posterior(u):
        costs = rollout_costs(planner.cost, rollout_states(planner.dynamics, x0, u), u, x0)
        return (-costs / 7.0 - ((u - nominal) ** 2).sum((1, 2)) / (2 * 9.0)).sum()

    torch.testing.assert_close(score, _central_differences(log_posterior, v, 1e-6), rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("dims", [1, 3])
def test_the_batched_median_heuristic_is_the_per_timestep_one(dims):
    rows = torch.randn(7, 150, dims, generator=torch.Generator().manual_seed(2), dtype=torch.float64) * 2
    for subsample in (1, 40, 128, 500):
        expected = torch.stack([median_bandwidth(rows[t], subsample) for t in range(7)])
        torch.testing.assert_close(batched_median_bandwidth(rows, subsample), expected, rtol=1e-14, atol=0)


def test_both_row_medians_pick_the_same_element():
    values = torch.randint(0, 20, (6, 301), generator=torch.Generator().manual_seed(5)).float()  # many ties
    expected = values.median(dim=1).values
    for introselect in (True, False):
        assert torch.equal(posterior_soppi._lower_median_rows(values, introselect), expected)
    even = values[:, :300]
    for introselect in (True, False):
        assert torch.equal(posterior_soppi._lower_median_rows(even, introselect), even.median(dim=1).values)


@pytest.mark.parametrize("dims", [1, 2])
def test_the_batched_svgd_directions_are_the_per_timestep_ones(dims):
    g = torch.Generator().manual_seed(3)
    rows = torch.randn(5, 60, dims, generator=g, dtype=torch.float64) * 3
    scores = torch.randn(5, 60, dims, generator=g, dtype=torch.float64)
    bandwidth = batched_median_bandwidth(rows)
    expected = torch.stack([svgd_direction(rows[t], scores[t], bandwidth[t]) for t in range(5)])
    torch.testing.assert_close(batched_svgd_directions(rows, scores, bandwidth), expected, rtol=1e-12, atol=1e-14)
    workspace = torch.empty(5, 60, 60, dtype=torch.float64)
    torch.testing.assert_close(batched_svgd_directions(rows, scores, bandwidth, workspace), expected,
                               rtol=1e-12, atol=1e-14)


def test_the_batched_binned_directions_are_the_per_timestep_ones_and_close_to_exact():
    g = torch.Generator().manual_seed(4)
    rows = torch.randn(6, 400, 1, generator=g, dtype=torch.float64) * 3
    scores = torch.randn(6, 400, 1, generator=g, dtype=torch.float64)
    bandwidth = batched_median_bandwidth(rows)
    binned = batched_binned_svgd_directions(rows, scores, bandwidth, 512)
    per_step = torch.stack([binned_svgd_direction(rows[t], scores[t], bandwidth[t], 512) for t in range(6)])
    torch.testing.assert_close(binned, per_step, rtol=1e-10, atol=1e-12)
    exact = batched_svgd_directions(rows, scores, bandwidth)
    assert ((binned - exact).abs().max() / exact.abs().max()) < 2e-3
    with pytest.raises(ValueError, match="1-D particles"):
        batched_binned_svgd_directions(rows.expand(6, 400, 2), scores.expand(6, 400, 2), bandwidth)


@pytest.mark.parametrize("repulsion", [0.0, 0.5])
def test_the_repulsion_weighs_the_kernel_gradient_term_alone(repulsion):
    """φ = (1/K) Σ_j k_ij s_j + repulsion · (1/K) Σ_j ∇_{v_j} k_ij: 0 leaves the kernel-smoothed score (an
    ablation), in the exact and the binned kernel alike."""
    g = torch.Generator().manual_seed(5)
    rows = torch.randn(4, 300, 1, generator=g, dtype=torch.float64) * 3
    scores = torch.randn(4, 300, 1, generator=g, dtype=torch.float64)
    bandwidth = batched_median_bandwidth(rows)
    kernel = torch.exp(-(rows - rows.transpose(1, 2)).square() / bandwidth.view(4, 1, 1))  # [B, K, K]
    driving = kernel @ scores / 300
    svgd = batched_svgd_directions(rows, scores, bandwidth)
    expected = driving + repulsion * (svgd - driving)
    torch.testing.assert_close(batched_svgd_directions(rows, scores, bandwidth, repulsion=repulsion), expected,
                               rtol=1e-10, atol=1e-12)
    binned = batched_binned_svgd_directions(rows, scores, bandwidth, 512, repulsion=repulsion)
    assert ((binned - expected).abs().max() / expected.abs().max()) < 2e-3
    planner = _planner(repulsion=repulsion)
    moved = _run(planner, steps=1)[0][2]
    assert not torch.equal(moved, _run(_planner(), steps=1)[0][2])  # the planner passes it on


@pytest.mark.parametrize("bad", [-0.1, math.nan, "1"])
def test_a_negative_or_non_numeric_repulsion_is_refused(bad):
    with pytest.raises(ValueError, match="repulsion"):
        PosteriorSOPPIConfig(**SMALL, repulsion=bad)


def test_kernel_blocks_and_a_single_batch_give_the_same_moves():
    """``kernel_elements`` only chooses how many timesteps share one [B, K, K] batch."""
    one = _run(_planner(kernel_elements=1), steps=2)  # B = 1
    three = _run(_planner(kernel_elements=3 * 32**2), steps=2)  # B = 3 (blocks 3, 3, 2)
    whole = _run(_planner(kernel_elements=8 * 32**2), steps=2)  # one [H, K, K] batch
    assert _planner(kernel_elements=3 * 32**2).kernel_block(32) == 3
    for a, b, c in zip(one, three, whole, strict=True):
        for x, y, z in zip(a, b, c, strict=True):
            torch.testing.assert_close(x, y, rtol=1e-5, atol=1e-5)
            torch.testing.assert_close(x, z, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("update", ["noise", "samples"])
def test_the_update_uses_the_moved_samples_consistently(update):
    planner = _planner(update=update, svgd_step_size=0.5, svgd_steps=2, action_low=-100.0, action_high=100.0)
    state = planner.initial_state()
    action, new = planner.plan(X0, state)
    last = new.last
    start = (state.nominal + last.noise).clamp(-100.0, 100.0)
    displacement = last.samples - start
    assert last.extras["move"].shape == () and last.extras["move"] > 0.01
    torch.testing.assert_close(last.extras["move"], displacement.abs().mean())
    expected = torch.exp(-(last.costs - last.costs.min()) / 10.0)
    torch.testing.assert_close(last.weights, expected / expected.sum())
    if update == "noise":  # u* = U + Σ w (ε + Δ)
        plan = state.nominal + torch.tensordot(last.weights, last.noise + displacement, dims=1)
    else:  # u* = Σ w v
        plan = torch.tensordot(last.weights, last.samples, dims=1)
    torch.testing.assert_close(last.plan, plan.clamp(-100.0, 100.0))
    assert torch.equal(action, last.plan[0])
    # the costs are those of the moved samples
    states = rollout_states(planner.dynamics, X0, last.samples)
    torch.testing.assert_close(last.costs, rollout_costs(planner.cost, states, last.samples, X0))


def _start(planner, x0):
    state = planner.initial_state()
    noise = torch.randn(32, 8, 1, generator=planner._copy_generator(state.generator), dtype=planner.dtype) * 3
    return state.nominal, (state.nominal + noise).clamp(-10, 10)


def test_a_wide_kernel_moves_every_particle_by_the_mean_score():
    """With h → ∞ the kernel is 1 and the repulsion 0: ``φ_t = mean_k s_{k,t}``, and the step is ``ε σ² φ``."""
    planner = _planner(dtype="float64", svgd_step_size=0.1, bandwidth=1e8)
    x0 = X0.double()
    nominal, start = _start(planner, x0)
    costs, gradient = planner.cost_gradient(x0, start)
    score = planner.score(start, nominal, costs, gradient)
    expected = (start + 0.1 * 9.0 * score.mean(0, keepdim=True)).clamp(-10, 10)
    torch.testing.assert_close(planner.transport(x0, nominal, start), expected, rtol=1e-6, atol=1e-6)


def test_svgd_raises_the_mean_log_posterior_of_the_samples():
    planner = _planner(dtype="float64", svgd_step_size=0.5, svgd_steps=5)
    x0 = X0.double()
    nominal, start = _start(planner, x0)

    def log_posterior(v):
        costs = rollout_costs(planner.cost, rollout_states(planner.dynamics, x0, v), v, x0)
        return (-costs / 10.0 - ((v - nominal) ** 2).sum((1, 2)) / 18.0).mean()

    assert log_posterior(planner.transport(x0, nominal, start)) > log_posterior(start) + 0.1


def test_diagnostics_adaptive_temperature_and_purity():
    planner = _planner(temperature=None, gradient_noise_std=0.5)
    state = planner.initial_state()
    first = planner.plan(X0, state)
    again = planner.plan(X0, state)  # the same state replays (the gradient noise comes from its generator)
    assert torch.equal(first[0], again[0]) and torch.equal(first[1].last.samples, again[1].last.samples)
    extras = first[1].last.extras
    assert set(extras) == {"temperature", "ess", "move"} and all(v.shape == () for v in extras.values())
    assert torch.isfinite(torch.stack(list(extras.values()))).all()
    quiet = _planner(temperature=None).plan(X0, _planner(temperature=None).initial_state())
    assert not torch.equal(first[1].last.samples, quiet[1].last.samples)


@pytest.mark.parametrize("overrides", [{"kernel": "binned"}, {"dtype": "float64"}, {"bandwidth": 2.0}])
def test_variants_run_and_stay_in_bounds(overrides):
    planner = _planner(**overrides)
    for action, nominal, samples, *_ in _run(planner, steps=2):
        assert torch.isfinite(samples).all() and samples.abs().max() <= 10.0 and action.abs().max() <= 10.0
        assert samples.dtype == planner.dtype and nominal.dtype == planner.dtype


def test_an_infinite_cost_still_gives_finite_bounded_actions():
    planner = PosteriorSOPPIPlanner(PosteriorSOPPIConfig(**SMALL), CartPoleDynamics(), InfiniteCost())
    action, state = planner.plan(X0, planner.initial_state())
    assert torch.isfinite(action).all() and action.abs().max() <= 10.0
    assert torch.isfinite(state.last.samples).all()


@pytest.mark.parametrize(("field", "value"), [
    ("svgd_steps", -1), ("svgd_steps", 1.5), ("svgd_step_size", -0.1), ("svgd_step_size", math.nan),
    ("bandwidth", 0.0), ("median_subsample", 0), ("gradient_noise_std", -1.0), ("kernel", "dense"),
    ("kernel_bins", 1), ("kernel_elements", 0),
])
def test_bad_fields_raise_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        PosteriorSOPPIConfig(**{field: value})


def test_every_field_has_a_docstring():
    tree = ast.parse(Path(posterior_soppi.__file__).read_text(encoding="utf-8"))
    body = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "PosteriorSOPPIConfig").body
    documented = {a.target.id for a, b in itertools.pairwise(body) if isinstance(a, ast.AnnAssign)
                  and isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant) and isinstance(b.value.value, str)}
    own = {f.name for f in dataclasses.fields(PosteriorSOPPIConfig)} - {f.name for f in dataclasses.fields(MPPIConfig)}
    assert own == documented


def test_binned_needs_one_action_dim_and_the_gradient_model_must_be_differentiable():
    class TwoInputs:
        nx, nu, differentiable = 4, 2, True

        def step(self, x, u):
            return x

    with pytest.raises(ValueError, match="kernel='binned' needs one action dim"):
        PosteriorSOPPIPlanner(PosteriorSOPPIConfig(**SMALL, kernel="binned"), TwoInputs(), cartpole_swingup_cost())

    class Simulator:
        nx, nu, differentiable = 4, 1, False
        step = staticmethod(CartPoleDynamics().step)

    with pytest.raises(ValueError, match="gradient_model"):
        PosteriorSOPPIPlanner(PosteriorSOPPIConfig(**SMALL), Simulator(), cartpole_swingup_cost())
    # finite differences of the simulator's own steps make it plannable, and agree with autograd
    fd = PosteriorSOPPIPlanner(PosteriorSOPPIConfig(**SMALL, dtype="float64"), Simulator(), cartpole_swingup_cost(),
                               gradient_model=FiniteDifferenceDynamics(Simulator(), eps=1e-6, action_high=10.0))
    exact = _planner(dtype="float64")
    v = torch.full((2, 8, 1), 1.5, dtype=torch.float64)
    torch.testing.assert_close(fd.cost_gradient(X0.double(), v)[1], exact.cost_gradient(X0.double(), v)[1],
                               rtol=1e-3, atol=1e-3)
    assert torch.isfinite(fd.plan(X0, fd.initial_state())[0]).all()


def test_the_agent_is_registered_labelled_and_gets_the_task_defaults():
    env = gym.make("soppi_gym/CartPoleSwingUp-v0")
    agent = PosteriorSOPPIAgent(env)
    config = agent.config
    assert (config.num_samples, config.horizon, config.noise_sigma, config.temperature) == (500, 80, 3.0, 10.0)
    assert config.svgd_step_size == 0.03  # the cart-pole's own ε (POSTERIOR_SOPPI), not the config default 0.3
    assert isinstance(agent.planner, PosteriorSOPPIPlanner) and agent.planner.uses_gradients
    assert AGENTS["posterior_soppi"] is PosteriorSOPPIAgent
    assert DISPLAY_NAMES["posterior_soppi"] == "Posterior SOPPI (ext.)"
    assert "extension" in PosteriorSOPPIAgent.__doc__ and "extension" in PosteriorSOPPIPlanner.__doc__
    small = make_agent("posterior_soppi", env, num_samples=16, horizon=5, seed=1)
    action, _ = small.predict(env.reset(seed=0)[0])
    assert env.action_space.contains(action)


def test_the_hydra_agent_config_lists_every_field_and_builds_the_same_agent():
    with initialize_config_module(config_module="soppi_gym.hydra_configs", version_base="1.3"):
        cfg = compose(config_name="config", overrides=["agent=posterior_soppi"])
    agent = OmegaConf.to_container(cfg.agent, resolve=True)
    fields = {f.name: f.default for f in dataclasses.fields(PosteriorSOPPIConfig)}
    keywords = {"gradient_model", "gradient_weights", "nthread", "reference", "reference_weight", "trust_pickle"}
    assert set(agent) == set(fields) | {"name", "label"} | keywords
    assert agent["name"] == "posterior_soppi"
    assert {k: v for k, v in agent.items() if k in fields and v is not None and v != fields[k]} == {}
    env = gym.make("soppi_gym/CartPoleSwingUp-v0")
    assert build_agent(agent, env).config == PosteriorSOPPIAgent(env).config


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(3))
def test_swings_the_cartpole_up_within_6_seconds(seed):
    assert_swings_up("posterior_soppi", 6.0, 300, seed=seed)
