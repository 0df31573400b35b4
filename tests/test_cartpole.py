"""The cart-pole model (Florian 2007) and the swing-up env."""

import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

import soppi_gym  # noqa: F401
from soppi_gym.core import MPPIConfig
from soppi_gym.envs import CartPoleSwingUpEnv, get_planning_task
from soppi_gym.models import CartPoleDynamics, CartPoleParams


def florian_reference(x_dot, theta, theta_dot, force, p):
    """Florian's equations (21-23) in plain Python, with his sign check on the normal force."""
    M, ml, l, g = p.cart_mass + p.pole_mass, p.pole_mass * p.pole_half_length, p.pole_half_length, p.gravity
    mu_c, mu_p = p.cart_friction, p.pole_friction
    sin, cos = math.sin(theta), math.cos(theta)
    normal_sign = 1.0
    for _ in range(2):
        s = normal_sign * (math.copysign(1.0, x_dot) if x_dot else 0.0)
        numerator = (g * sin + cos * ((-force - ml * theta_dot**2 * (sin + mu_c * s * cos)) / M + mu_c * g * s)
                     - mu_p * theta_dot / ml)
        theta_acc = numerator / (l * (4 / 3 - p.pole_mass * cos / M * (cos - mu_c * s)))
        normal = M * g - ml * (theta_acc * sin + theta_dot**2 * cos)
        if normal >= 0:
            break
        normal_sign = -1.0
    x_acc = (force + ml * (theta_dot**2 * sin - theta_acc * cos) - mu_c * normal * s) / M
    return x_acc, theta_acc


@pytest.mark.parametrize("friction", [(5e-4, 2e-6), (0.3, 0.01), (0.0, 0.0)])
def test_accelerations_match_florian(friction):
    params = CartPoleParams(cart_friction=friction[0], pole_friction=friction[1])
    model = CartPoleDynamics(params)
    generator = torch.Generator().manual_seed(0)
    x_dot = torch.randn(300, generator=generator, dtype=torch.float64) * 2
    theta = torch.rand(300, generator=generator, dtype=torch.float64) * 2 * math.pi
    theta_dot = torch.randn(300, generator=generator, dtype=torch.float64) * 20  # fast enough to flip N_c
    force = torch.randn(300, generator=generator, dtype=torch.float64) * 10
    x_acc, theta_acc = model.accelerations(x_dot, theta, theta_dot, force)
    reference = np.array([florian_reference(*args, params) for args in
                          zip(x_dot.tolist(), theta.tolist(), theta_dot.tolist(), force.tolist(), strict=True)])
    np.testing.assert_allclose(x_acc.numpy(), reference[:, 0], atol=1e-10)
    np.testing.assert_allclose(theta_acc.numpy(), reference[:, 1], atol=1e-10)


def test_frictionless_model_matches_gymnasium_cartpole():
    model = CartPoleDynamics(CartPoleParams(cart_friction=0.0, pole_friction=0.0))
    env = gym.make("CartPole-v1").unwrapped
    env.reset(seed=0)
    state = np.array([0.1, -0.3, 0.05, 0.4])
    env.state = state.copy()
    env.step(1)  # +10 N in Gymnasium's cart-pole, explicit Euler, dt 0.02
    ours = model.step(torch.tensor(state).reshape(1, 4), torch.tensor([[10.0]]))[0].numpy()
    np.testing.assert_allclose(ours, np.asarray(env.state), atol=1e-12)


@pytest.mark.parametrize("integrator", ["euler", "semi_implicit_euler"])
def test_rollout_equals_repeated_steps_bit_for_bit(integrator):
    model = CartPoleDynamics(CartPoleParams(integrator=integrator))
    generator = torch.Generator().manual_seed(0)
    x0 = torch.randn(50, 4, generator=generator)
    actions = torch.randn(50, 30, 1, generator=generator) * 5
    states, x = model.rollout(x0, actions), x0
    for t in range(30):
        x = model.step(x, actions[:, t])
        assert torch.equal(states[:, t], x)


def test_semi_implicit_euler_makes_the_next_angle_depend_on_force():
    x = torch.tensor([[0.0, 0.0, 1.0, 0.0]], dtype=torch.float64)
    for integrator, depends in (("euler", False), ("semi_implicit_euler", True)):
        model = CartPoleDynamics(CartPoleParams(integrator=integrator))
        u = torch.tensor([[2.0]], dtype=torch.float64, requires_grad=True)
        (grad,) = torch.autograd.grad(model.step(x, u)[0, 2], u)
        assert (abs(grad.item()) > 0) == depends


@pytest.mark.parametrize(("field", "value"), [("cart_mass", 0.0), ("dt", -0.01), ("cart_friction", -1.0),
                                              ("integrator", "rk4"), ("force_max", float("nan"))])
def test_params_reject_bad_values(field, value):
    with pytest.raises(ValueError, match=field):
        CartPoleParams(**{field: value})


def test_env_passes_gymnasium_checker():
    check_env(gym.make("soppi_gym/CartPoleSwingUp-v0").unwrapped, skip_render_check=False)


def test_env_start_state_reward_and_limits():
    env = gym.make("soppi_gym/CartPoleSwingUp-v0")
    obs, info = env.reset(seed=3)
    np.testing.assert_array_equal(obs, [0.0, 0.0, math.pi, 0.0])
    np.testing.assert_array_equal(env.unwrapped.state, obs)
    assert env.unwrapped.max_episode_steps == 500 and env.unwrapped.dt == 0.02  # 10 s episodes
    obs, reward, terminated, truncated, info = env.step(np.array([50.0], dtype=np.float32))  # clipped to 10 N
    expected = CartPoleDynamics().step(torch.tensor([[0.0, 0.0, math.pi, 0.0]], dtype=torch.float64),
                                       torch.tensor([[10.0]], dtype=torch.float64))[0].numpy()
    np.testing.assert_allclose(obs, expected)
    assert reward == pytest.approx(-info["cost"]) and reward < 0
    assert not terminated and not truncated
    obs, _ = env.reset(options={"state": [0.5, 0.0, 0.0, 0.0]})
    assert obs[0] == 0.5
    with pytest.raises(ValueError, match="state"):
        env.reset(options={"state": [0.0, np.nan, 0.0, 0.0]})
    with pytest.raises(ValueError, match="action"):
        env.step(np.array([np.nan], dtype=np.float32))


def test_episode_lasts_episode_seconds_whatever_dt():
    env = gym.make("soppi_gym/CartPoleSwingUp-v0", params=CartPoleParams(dt=0.05), episode_seconds=0.2)
    env.reset()
    flags = [env.step(np.zeros(1, dtype=np.float32))[3] for _ in range(4)]
    assert flags == [False, False, False, True]
    with pytest.raises(ValueError, match="episode_seconds"):
        CartPoleSwingUpEnv(episode_seconds=0)


def test_render_rgb_array_headless():
    env = gym.make("soppi_gym/CartPoleSwingUp-v0", render_mode="rgb_array")
    env.reset()
    frame = env.render()
    assert frame.shape == (400, 600, 3) and frame.dtype == np.uint8
    assert frame.min() < 100 < frame.max()  # something is drawn
    env.close()
    with pytest.raises(ValueError, match="render_mode"):
        CartPoleSwingUpEnv(render_mode="human")


def test_env_exposes_its_planning_task():
    env = gym.make("soppi_gym/CartPoleSwingUp-v0")
    task = get_planning_task(env)
    assert task.dynamics.differentiable and task.dynamics.nx == 4 and task.dynamics.nu == 1
    assert task.hyperparameters(MPPIConfig, {})["horizon"] == 80
    upright, down = torch.zeros(1, 4), torch.tensor([[0.0, 0.0, math.pi, 0.0]])
    assert task.cost.terminal(upright).item() == 0.0 < task.cost.terminal(down).item()
    with pytest.raises(TypeError, match=r"no planning task.*not a MuJoCo env.*model="):
        get_planning_task(gym.make("CartPole-v1"))


def test_cartpole_state_is_cloneable():
    from soppi_gym.envs.wrappers import CloneableState

    env = CartPoleSwingUpEnv()
    env.reset(seed=0)
    assert isinstance(env, CloneableState)
    saved = env.get_state()
    first = env.step(np.array([3.0], dtype=np.float32))[0]
    env.step(np.array([-7.0], dtype=np.float32))
    env.set_state(saved)
    np.testing.assert_array_equal(env.step(np.array([3.0], dtype=np.float32))[0], first)
    with pytest.raises(ValueError, match="4 finite numbers"):
        env.set_state([0.0, 1.0])


def test_reset_noise_gives_seeded_starts_and_defaults_to_the_papers():
    plain = gym.make("soppi_gym/CartPoleSwingUp-v0")
    assert np.array_equal(plain.reset(seed=1)[0], [0.0, 0.0, math.pi, 0.0])
    noisy = gym.make("soppi_gym/CartPoleSwingUp-v0", reset_noise_scale=0.05)
    first, again, other = (noisy.reset(seed=s)[0] for s in (1, 1, 2))
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)
    assert np.all(np.abs(first - [0.0, 0.0, math.pi, 0.0]) <= 0.05) and not np.array_equal(first, plain.reset()[0])
    assert np.array_equal(noisy.reset(options={"state": [0, 0, 1, 0]})[0], [0, 0, 1, 0])  # a given state is exact
    for bad in (-0.1, float("nan"), True, "0.1"):
        with pytest.raises(ValueError, match="reset_noise_scale"):
            gym.make("soppi_gym/CartPoleSwingUp-v0", reset_noise_scale=bad)
