"""``compile=True``: MPPI's rollout and costs as one torch.compile'd program, SOPPI's SVGD step compiled;
both equal to eager."""

import numpy as np
import pytest
import torch

from soppi_gym.core import MPPIConfig, MPPIPlanner, SOPPIConfig
from soppi_gym.core.soppi import SOPPIPlanner
from soppi_gym.envs.cartpole_swingup import cartpole_swingup_cost
from soppi_gym.models import CartPoleDynamics

CONFIG = {"num_samples": 32, "horizon": 6, "noise_sigma": 3.0, "temperature": 10.0, "action_low": -10.0,
          "action_high": 10.0, "seed": 0}


def test_compiled_mppi_equals_eager_and_reports_its_compile_time():
    x0 = torch.tensor([0.1, 0.5, 2.0, 1.0])
    plans = {}
    for compiled in (False, True):
        planner = MPPIPlanner(MPPIConfig(compile=compiled, **CONFIG), CartPoleDynamics(), cartpole_swingup_cost())
        state = planner.initial_state()
        actions = []
        for _ in range(3):
            action, state = planner.plan(x0, state)
            actions.append(action)
        plans[compiled] = (torch.stack(actions), state.last.costs, planner)
    torch.testing.assert_close(plans[True][1], plans[False][1], rtol=1e-5, atol=1e-3)
    torch.testing.assert_close(plans[True][0], plans[False][0], rtol=1e-4, atol=1e-4)
    seconds = plans[True][2].compile_seconds
    assert list(seconds) == [(32, 6, 1)] and seconds[(32, 6, 1)] > 0  # compiled once for the one shape


# binned: H = 5 in programs of 2 timesteps, two full programs and a shorter last one (with the terminal
# cost); exact: one timestep per program (smaller programs, a shorter compile)
@pytest.mark.parametrize(("kernel", "timesteps"), [("binned", 2), ("exact", 1)])
def test_compiled_soppi_equals_eager_with_noise_and_reports_its_compile_time(kernel, timesteps):
    x0 = torch.tensor([0.1, 0.5, 2.0, 1.0])
    plans = {}
    for compiled in (False, True):
        config = SOPPIConfig(compile=compiled, kernel=kernel, gradient_noise_std=0.5, svgd_steps=2,
                             compile_timesteps=timesteps, **{**CONFIG, "horizon": 5})
        planner = SOPPIPlanner(config, CartPoleDynamics(), cartpole_swingup_cost())
        state = planner.initial_state()
        actions = []
        for _ in range(3):
            action, state = planner.plan(x0, state)
            actions.append(action)
        plans[compiled] = (torch.stack(actions), state.last, planner)
    eager, compiled = plans[False][1], plans[True][1]
    torch.testing.assert_close(compiled.samples, eager.samples, rtol=1e-4, atol=1e-4)  # the moved samples
    torch.testing.assert_close(compiled.costs, eager.costs, rtol=1e-4, atol=1e-3)
    torch.testing.assert_close(plans[True][0], plans[False][0], rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(compiled.extras["driving_step"], eager.extras["driving_step"], rtol=1e-4, atol=1e-6)
    seconds = plans[True][2].compile_seconds
    assert list(seconds) == [(32, 5, 1)] and seconds[(32, 5, 1)] > 0
    assert plans[False][2].compile_seconds == {}
    assert plans[True][2].compiled.functional_gradient  # the default autograd source: torch.func.grad, one graph


def test_functional_autograd_gradient_equals_autograd_grad():
    from soppi_gym.core.gradients import AutogradGradient

    gradient = AutogradGradient(CartPoleDynamics(), cartpole_swingup_cost(), horizon=6)
    x, u = torch.randn(16, 4), torch.randn(16, 1) * 3
    gradient.warm_up(x, u)
    for t in (0, 5):  # t = 5 adds the terminal cost
        torch.testing.assert_close(gradient.functional(x, u, t), gradient(x, u, t), rtol=1e-5, atol=1e-6)


def test_compile_is_checked():
    with pytest.raises(ValueError, match="compile must be"):
        MPPIConfig(compile="yes")
    with pytest.raises(ValueError, match="compile must be"):
        SOPPIConfig(compile=1)
    with pytest.raises(ValueError, match="compile_timesteps"):
        SOPPIConfig(compile_timesteps=0)


def test_compiled_soppi_on_a_mujoco_env_falls_back_to_autograd_grad_and_equals_eager():
    import gymnasium as gym

    from soppi_gym import SOPPIAgent

    env = gym.make("InvertedPendulum-v5")
    observation, _ = env.reset(seed=0)
    keywords = {"num_samples": 8, "horizon": 3, "nthread": 1, "seed": 0}
    compiled, eager = SOPPIAgent(env, compile=True, **keywords), SOPPIAgent(env, **keywords)
    np.testing.assert_allclose(compiled.predict(observation)[0], eager.predict(observation)[0], atol=1e-5)
    assert not compiled.planner.compiled.functional_gradient  # finite differences through MuJoCo: autograd.grad
    env.close()
