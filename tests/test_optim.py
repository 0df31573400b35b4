"""The baselines' update rules (soppi_gym.core.optim) and their config switch."""

import pytest
import torch

from soppi_gym.core import SteinMPCConfig, SVGMPPIConfig
from soppi_gym.core.optim import AscentOptimizer


def test_sgd_is_a_plain_step_and_leaves_the_input_alone():
    params, direction = torch.zeros(3), torch.tensor([1.0, -2.0, 0.5])
    moved = AscentOptimizer("sgd", torch.tensor(0.1)).step(params, direction)
    torch.testing.assert_close(moved, 0.1 * direction)
    assert torch.equal(params, torch.zeros(3))


def test_adam_first_step_is_the_learning_rate_times_the_sign_whatever_the_scale():
    """Adam's bias-corrected first step is ±lr per coordinate: the paper's 'learning rate 0.05' does not
    depend on the cost's units."""
    for scale in (1e-4, 1.0, 1e4):
        moved = AscentOptimizer("adam", torch.tensor(0.05)).step(torch.zeros(3), scale * torch.tensor([1.0, -3.0, 2.0]))
        torch.testing.assert_close(moved, torch.tensor([0.05, -0.05, 0.05]), rtol=1e-4, atol=1e-6)


def test_adam_matches_torch_optim_adam_ascending():
    torch.manual_seed(0)
    target = torch.randn(5)
    ours, theirs = torch.zeros(5), torch.zeros(5, requires_grad=True)
    optimizer, reference = AscentOptimizer("adam", torch.tensor(0.05)), torch.optim.Adam([theirs], lr=0.05)
    for _ in range(20):
        ours = optimizer.step(ours, target - ours)  # ascend -(θ - target)²/2
        reference.zero_grad()
        theirs.grad = -(target - theirs.detach())
        reference.step()
    torch.testing.assert_close(ours, theirs.detach(), rtol=1e-5, atol=1e-6)


def test_non_finite_directions_count_as_zero():
    moved = AscentOptimizer("adam", torch.tensor(0.05)).step(torch.ones(2), torch.tensor([float("nan"), 1.0]))
    assert torch.isfinite(moved).all() and moved[0] == 1.0


@pytest.mark.parametrize("config_class", [SteinMPCConfig, SVGMPPIConfig])
def test_optimizer_is_validated(config_class):
    with pytest.raises(ValueError, match="optimizer must be 'sgd', 'adam' or None, got 'rmsprop'"):
        config_class(optimizer="rmsprop")
    assert config_class(optimizer="adam").optimizer == "adam"
    with pytest.raises(ValueError, match="optimizer must be 'sgd' or 'adam'"):
        AscentOptimizer("rmsprop", torch.tensor(1.0))


def test_autograd_mode_defaults_to_adam_and_score_mode_to_plain_steps():
    from soppi_gym.core import SteinMPCPlanner, SVGMPPIPlanner
    from soppi_gym.envs.cartpole_swingup import cartpole_swingup_cost
    from soppi_gym.models.cartpole import CartPoleDynamics

    for planner_class, config_class in ((SteinMPCPlanner, SteinMPCConfig), (SVGMPPIPlanner, SVGMPPIConfig)):
        for mode, expected in (("score", "sgd"), ("autograd", "adam")):
            config = config_class(grad_mode=mode, horizon=5, noise_sigma=1.0)
            planner = planner_class(config, CartPoleDynamics(), cartpole_swingup_cost())
            assert planner.optimizer == expected
        config = config_class(grad_mode="autograd", optimizer="sgd", horizon=5, noise_sigma=1.0)
        planner = planner_class(config, CartPoleDynamics(), cartpole_swingup_cost())
        assert planner.optimizer == "sgd"
