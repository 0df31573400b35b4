"""The baselines' whole-horizon gradient (adjoint method) against plain backpropagation."""

import math

import pytest
import torch

from soppi_gym.core.gradients import (
    FiniteDifferenceDynamics,
    SurrogateGradientDynamics,
    sequence_cost_gradient,
    sequence_cost_gradient_autograd,
    step_jacobians,
)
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


class _AutogradOnly:
    """The same model without its own ``step_jacobians``: :func:`step_jacobians` falls back to autograd."""

    differentiable = True

    def __init__(self, model):
        self.model, self.nx, self.nu = model, model.nx, model.nu

    def step(self, x, u):
        return self.model.step(x, u)


@pytest.mark.parametrize("params", [
    CartPoleParams(),
    CartPoleParams(cart_friction=0.0, pole_friction=0.0),
    CartPoleParams(pole_friction=0.0),
    CartPoleParams(integrator="semi_implicit_euler"),
    CartPoleParams(integrator="semi_implicit_euler", cart_friction=0.3, pole_friction=0.05),
], ids=["default", "frictionless", "cart_friction_only", "semi_implicit", "semi_implicit_high_friction"])
def test_cartpole_analytic_jacobians_equal_autograd(params):
    torch.manual_seed(1)
    model = CartPoleDynamics(params)
    # fast spins (|θ̇| up to ~45 rad/s) make the normal force negative for some rows: Florian's sign flip
    x = torch.randn(4000, 4, dtype=torch.float64) * torch.tensor([1.0, 3.0, 3.0, 15.0], dtype=torch.float64)
    u = 8.0 * torch.randn(4000, 1, dtype=torch.float64)
    jac_x, jac_u = model.step_jacobians(x, u)
    ref_x, ref_u = step_jacobians(_AutogradOnly(model), x, u)
    torch.testing.assert_close(jac_x, ref_x, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(jac_u, ref_u, rtol=1e-12, atol=1e-12)
    assert jac_x.shape == (4000, 4, 4) and jac_u.shape == (4000, 4, 1) and not jac_x.requires_grad
    if params.cart_friction:  # the sign flip was exercised: N_c < 0 where m_p l θ̇² cosθ > M g (roughly)
        weight = (params.cart_mass + params.pole_mass) * params.gravity
        lever = params.pole_mass * params.pole_half_length * x[:, 3].square() * torch.cos(x[:, 2])
        assert (lever > 1.5 * weight).any()


def test_sequence_gradient_is_the_same_through_analytic_and_autograd_jacobians():
    torch.manual_seed(2)
    model, cost = CartPoleDynamics(CartPoleParams(cart_friction=0.1)), cartpole_swingup_cost()
    x0 = torch.tensor([0.2, -0.5, 3.0, 1.0])
    sequences = 6.0 * torch.randn(16, 30, 1)
    low, high = torch.tensor([-10.0]), torch.tensor([10.0])
    costs, grad = sequence_cost_gradient(model, cost, x0, sequences, low, high)
    ref_costs, ref_grad = sequence_cost_gradient(_AutogradOnly(model), cost, x0, sequences, low, high)
    torch.testing.assert_close(costs, ref_costs, rtol=0, atol=0)
    torch.testing.assert_close(grad, ref_grad, rtol=1e-5, atol=1e-5 * ref_grad.abs().max().item())


def test_surrogate_and_finite_difference_jacobians_are_those_autograd_took():
    """The wrappers' own step_jacobians give, bit for bit, what nx backward passes through their step gave."""
    torch.manual_seed(3)
    true_model = CartPoleDynamics()
    surrogate = SurrogateGradientDynamics(_AutogradOnly(CartPoleDynamics(CartPoleParams(pole_mass=0.2))),
                                          _AutogradOnly(CartPoleDynamics(CartPoleParams(cart_mass=2.0))))
    finite = FiniteDifferenceDynamics(_AutogradOnly(true_model), eps=1e-4, action_high=10.0)
    x = torch.randn(300, 4) * torch.tensor([1.0, 2.0, 3.0, 5.0])
    u = torch.rand(300, 1) * 20.0 - 10.0
    for wrapper in (surrogate, finite):
        jac_x, jac_u = wrapper.step_jacobians(x, u)
        ref_x, ref_u = step_jacobians(_AutogradOnly(wrapper), x, u)
        assert torch.equal(jac_x, ref_x) and torch.equal(jac_u, ref_u), type(wrapper).__name__


def test_cartpole_jacobians_refuse_bad_shapes_by_name():
    model = CartPoleDynamics()
    with pytest.raises(ValueError, match=r"x must have shape \[N, 4\]"):
        model.step_jacobians(torch.zeros(5, 3), torch.zeros(5, 1))
    with pytest.raises(ValueError, match=r"u must have shape \[N, 1\]"):
        model.step_jacobians(torch.zeros(5, 4), torch.zeros(4, 1))


class _WeakMotor(CartPoleDynamics):
    """A subclass that changes the dynamics (half the force) but not their Jacobians."""

    def step(self, x, u):
        return super().step(x, 0.5 * u)

    rollout = None


def test_a_subclass_that_overrides_step_is_differentiated_through_its_own_step():
    torch.manual_seed(4)
    model, cost = _WeakMotor(), cartpole_swingup_cost()
    x0 = torch.tensor([0.1, 0.2, 2.5, -0.5], dtype=torch.float64)
    sequences = 3.0 * torch.randn(2, 20, 1, dtype=torch.float64)
    _, grad = sequence_cost_gradient(model, cost, x0, sequences, None, None)
    _, ref = sequence_cost_gradient_autograd(model, cost, x0, sequences, None, None)
    torch.testing.assert_close(grad, ref, rtol=1e-9, atol=1e-9)


def test_jacobians_of_a_non_differentiable_model_are_refused_by_name():
    class Simulator:
        nx, nu, differentiable = 2, 1, False

        def step(self, x, u):
            return x

    with pytest.raises(ValueError, match="dynamics must be differentiable"):
        step_jacobians(Simulator(), torch.zeros(3, 2), torch.zeros(3, 1))
