"""The hooks every planner gives the agent layer (gradients, warm start, last action, nominal plan), and
that a planner holds no per-step state: plan(x0, plan_state) is a pure function."""

import pytest
import torch

from soppi_gym.core import (
    MPPIConfig,
    MPPIPlanner,
    SOPPIConfig,
    SOPPIPlanner,
    SteinMPCConfig,
    SteinMPCPlanner,
    SVGMPPIConfig,
    SVGMPPIPlanner,
    check_plan_state,
)
from soppi_gym.envs.cartpole_swingup import cartpole_swingup_cost
from soppi_gym.models import CartPoleDynamics

SMALL = {"num_samples": 16, "horizon": 5, "action_low": -10.0, "action_high": 10.0, "seed": 1}
PLANNERS = {
    "mppi": (MPPIPlanner, MPPIConfig(**SMALL)),
    "soppi": (SOPPIPlanner, SOPPIConfig(gradient_noise_std=0.3, **SMALL)),
    "stein_mpc": (SteinMPCPlanner, SteinMPCConfig(num_particles=3, **SMALL)),
    "svg_mppi": (SVGMPPIPlanner, SVGMPPIConfig(guide_samples=8, guide_iterations=2, **SMALL)),
}
X0 = torch.tensor([0.1, 0.5, 2.0, 1.0])


def _planner(name):
    planner_class, config = PLANNERS[name]
    return planner_class(config, CartPoleDynamics(), cartpole_swingup_cost())


@pytest.mark.parametrize(("planner_class", "config", "expected"), [
    (MPPIPlanner, MPPIConfig(), False),
    (SOPPIPlanner, SOPPIConfig(), True),
    (SOPPIPlanner, SOPPIConfig(svgd_steps=0), False),
    (SOPPIPlanner, SOPPIConfig(svgd_step_size=0.0), False),
    (SteinMPCPlanner, SteinMPCConfig(), False),
    (SteinMPCPlanner, SteinMPCConfig(grad_mode="autograd"), True),
    (SVGMPPIPlanner, SVGMPPIConfig(), False),
    (SVGMPPIPlanner, SVGMPPIConfig(grad_mode="autograd"), True),
])
def test_planners_say_whether_they_use_gradients_before_and_after_they_exist(planner_class, config, expected):
    assert planner_class.config_uses_gradients(config) is expected
    small = type(config)(**{**config.__dict__, "num_samples": 8, "horizon": 3, "noise_sigma": 1.0})
    assert planner_class(small, CartPoleDynamics(), cartpole_swingup_cost()).uses_gradients is expected


@pytest.mark.parametrize("name", list(PLANNERS))
def test_warm_start_and_last_action_change_a_copy_of_the_plan(name):
    planner = _planner(name)
    _, state = planner.plan(X0, planner.initial_state())
    before = {"nominal": state.nominal.clone(), **{k: v.clone() for k, v in state.carry.items()}}
    actions = torch.arange(5.0).view(5, 1)
    started = planner.warm_start(state, actions)
    torch.testing.assert_close(started.nominal, before["nominal"] + actions, rtol=0, atol=0)  # Stein: every particle
    if name == "svg_mppi":
        torch.testing.assert_close(started.carry["guide"], before["guide"] + actions, rtol=0, atol=0)
    filled = planner.set_last_action(started, torch.tensor([7.0]))
    assert (filled.nominal[..., -1, :] == 7.0).all() and torch.equal(filled.nominal[..., :-1, :],
                                                                     started.nominal[..., :-1, :])
    torch.testing.assert_close(state.nominal, before["nominal"], rtol=0, atol=0)  # the given state is unchanged
    for key, value in state.carry.items():
        assert torch.equal(value, before[key])
    for made in (started, filled):
        assert made.step == state.step and made.generator is state.generator and made.planner == state.planner
        check_plan_state(made, planner)
        action, _ = planner.plan(X0, made)
        assert torch.isfinite(action).all()
    mean = planner.nominal_plan(filled)
    assert mean.shape == (5, 1)
    expected = filled.nominal.mean(0) if name == "stein_mpc" else filled.nominal
    assert torch.equal(mean, expected)
    with pytest.raises(ValueError, match=r"actions must be a tensor of shape \(5, 1\)"):
        planner.warm_start(state, torch.zeros(4, 1))
    with pytest.raises(ValueError, match=r"action must be a tensor of shape \(1,\)"):
        planner.set_last_action(state, torch.zeros(2))


def _outputs(action, state):
    last = state.last
    return [action, state.nominal, *state.carry.values(), last.samples, last.costs, last.weights,
            *last.extras.values()]


@pytest.mark.parametrize("name", list(PLANNERS))
def test_plan_is_a_pure_function_of_its_arguments(name):
    """Interleaving the steps of two plan states changes neither: the planner carries nothing between calls."""
    planner = _planner(name)
    first = planner.initial_state()
    other = planner.initial_state(seed=5)
    alone = _outputs(*planner.plan(X0, first))
    planner.plan(X0 + 0.3, other)
    again = _outputs(*planner.plan(X0, first))
    planner.plan(X0 - 0.2, other)
    for a, b in zip(alone, again, strict=True):
        assert torch.equal(a, b)
