"""The baselines' whole-horizon gradient (adjoint method) against plain backpropagation."""

import math

import pytest
import torch

from soppi_gym.core.gradients import sequence_cost_gradient, sequence_cost_gradient_autograd
from soppi_gym.envs.cartpole_swingup import cartpole_swingup_cost
from soppi_gym.models.cartpole import CartPoleDynamics, CartPoleParams


@pytest.mark.parametrize("integrator", ["euler", "semi_implicit_euler"])
def test_adjoint_equals_backpropagation_through_the_rollout(integrator):
    torch.manual_seed(0)
    dynamics = CartPoleDynamics(CartPoleParams(integrator=integrator, cart_friction=0.1))  # normal-force flips
    cost = cartpole_swingup_cost()
    x0 = torch.tensor([0.2, -0.5, 3.0, 1.0], dtype=torch.float64)
    sequences = 8.0 * torch.randn(5, 40, 1, dtype=torch.float64)  # many outside ±10: straight-through clamp
    low, high = torch.tensor([-10.0], dtype=torch.float64), torch.tensor([10.0], dtype=torch.float64)
    costs, grad = sequence_cost_gradient(dynamics, cost, x0, sequences, low, high)
    ref_costs, ref_grad = sequence_cost_gradient_autograd(dynamics, cost, x0, sequences, low, high)
    torch.testing.assert_close(costs, ref_costs, rtol=1e-12, atol=1e-9)
    torch.testing.assert_close(grad, ref_grad, rtol=1e-9, atol=1e-9)
    assert (sequences.abs() > 10).any() and grad[sequences.abs() > 10].abs().min() > 0  # clamping zeroes nothing


def test_float32_agrees_and_inputs_are_untouched():
    dynamics, cost = CartPoleDynamics(), cartpole_swingup_cost()
    x0 = torch.tensor([0.0, 0.0, math.pi, 0.0])
    sequences = torch.linspace(-12, 12, 2 * 80).view(2, 80, 1)
    before = sequences.clone()
    _, grad = sequence_cost_gradient(dynamics, cost, x0, sequences, None, None)
    _, ref = sequence_cost_gradient_autograd(dynamics, cost, x0, sequences, None, None)
    torch.testing.assert_close(grad, ref, rtol=1e-4, atol=1e-3 * ref.abs().max().item())
    assert torch.equal(sequences, before) and not grad.requires_grad


def test_a_cost_without_the_actions_gives_zero_gradient():
    class ConstantCost:
        def running(self, x_next, u, t=0):
            return torch.ones(x_next.shape[:-1], dtype=x_next.dtype)

        def terminal(self, x):
            return torch.zeros(x.shape[:-1], dtype=x.dtype)

    costs, grad = sequence_cost_gradient(CartPoleDynamics(), ConstantCost(), torch.zeros(4), torch.ones(3, 6, 1),
                                         None, None)
    assert torch.equal(grad, torch.zeros(3, 6, 1)) and torch.equal(costs, torch.full((3,), 6.0))
