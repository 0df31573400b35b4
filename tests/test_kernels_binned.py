"""The binned 1-D SVGD kernel (O(K + bins)) against the exact dense kernel."""

import gymnasium as gym
import pytest
import torch

from soppi_gym import SOPPIAgent
from soppi_gym.core import SOPPIConfig
from soppi_gym.core.kernels import binned_svgd_direction, median_bandwidth, svgd_direction
from soppi_gym.core.soppi import SOPPIPlanner
from soppi_gym.envs.cartpole_swingup import cartpole_swingup_cost
from soppi_gym.models import CartPoleDynamics


def _particles(K, kind, seed=0):
    generator = torch.Generator().manual_seed(seed)
    if kind == "bimodal":
        halves = (torch.randn(K // 2, 1, generator=generator) - 4, torch.randn(K - K // 2, 1, generator=generator) + 4)
        v = torch.cat(halves)
    else:
        v = 3 * torch.randn(K, 1, generator=generator)
    return v.double().clamp(-10, 10), 2 * torch.randn(K, 1, generator=generator).double()


def _relative(a, b):
    return float((a - b).norm() / b.norm())


@pytest.mark.parametrize("kind", ["gaussian", "bimodal"])
@pytest.mark.parametrize("K", [100, 2000, 6000])  # the dense float64 oracle at 6000 is 288 MB
def test_binned_direction_matches_the_exact_kernel(K, kind):
    v, score = _particles(K, kind)
    h = median_bandwidth(v, 128)
    exact_parts, binned_parts = {}, {}
    exact = svgd_direction(v, score, h, parts=exact_parts)
    binned = binned_svgd_direction(v, score, h, 512, parts=binned_parts)
    assert _relative(binned, exact) < 2e-3
    for term in ("driving", "repulsive"):
        assert _relative(binned_parts[term], exact_parts[term]) < 5e-3, term
    torch.testing.assert_close(binned_parts["driving"] + binned_parts["repulsive"], binned)


def test_binned_error_shrinks_with_the_grid():
    v, score = _particles(2000, "bimodal")
    h = median_bandwidth(v, 128)
    exact = svgd_direction(v, score, h)
    errors = [_relative(binned_svgd_direction(v, score, h, bins), exact) for bins in (64, 128, 512)]
    assert errors[0] > errors[1] > errors[2]


def test_binned_direction_handles_equal_particles_and_rejects_bad_input():
    v = torch.zeros(50, 1, dtype=torch.float64)
    score = torch.ones(50, 1, dtype=torch.float64)
    torch.testing.assert_close(binned_svgd_direction(v, score, 1.0), svgd_direction(v, score, 1.0))
    with pytest.raises(ValueError, match="1-D particles"):
        binned_svgd_direction(torch.zeros(5, 2), torch.zeros(5, 2), 1.0)
    with pytest.raises(ValueError, match="bins must be"):
        binned_svgd_direction(v, score, 1.0, bins=1)
    with pytest.raises(ValueError, match="kernel must be"):
        SOPPIConfig(kernel="rff")
    with pytest.raises(ValueError, match="kernel_bins"):
        SOPPIConfig(kernel_bins=0)


def test_soppi_with_the_binned_kernel_plans_like_the_exact_one():
    config = {"num_samples": 1000, "horizon": 20, "noise_sigma": 3.0, "temperature": 10.0, "dtype": "float64",
              "seed": 0, "action_low": -10.0, "action_high": 10.0}
    x0 = torch.tensor([0.1, 0.5, 2.0, 1.0], dtype=torch.float64)
    actions = []
    for kernel in ("exact", "binned"):
        planner = SOPPIPlanner(SOPPIConfig(kernel=kernel, **config), CartPoleDynamics(), cartpole_swingup_cost())
        action, state = planner.plan(x0, planner.initial_state())
        actions.append((action, state.last.samples))
    assert abs(float(actions[0][0] - actions[1][0])) < 0.05
    assert _relative(actions[1][1], actions[0][1]) < 1e-3  # the moved samples


def test_soppi_at_k_16384_runs_without_a_dense_kernel():
    planner = SOPPIPlanner(SOPPIConfig(num_samples=16384, horizon=5, noise_sigma=3.0, temperature=10.0, kernel="binned",
                                       action_low=-10.0, action_high=10.0), CartPoleDynamics(), cartpole_swingup_cost())
    action, _ = planner.plan(torch.tensor([0.0, 0.0, 3.0, 0.0]), planner.initial_state())
    assert torch.isfinite(action).all() and planner.kernel_workspace(16384) is None  # no K×K buffer (1 GB)


def test_binned_kernel_needs_one_action_dim():
    with pytest.raises(ValueError, match=r"kernel='binned' needs one action dim.*nu=3"):
        SOPPIAgent(gym.make("Hopper-v5"), kernel="binned", num_samples=8, horizon=4, nthread=1)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_lower_median_is_torch_median_bit_for_bit(dtype):
    from soppi_gym.core.kernels import lower_median

    generator = torch.Generator().manual_seed(0)
    for n in (1, 2, 3, 10, 8128):
        for _ in range(20):  # clamping makes ties, as with the planners' clamped actions
            values = (3 * torch.randn(n, generator=generator, dtype=dtype)).clamp(-1, 1).abs()
            median = lower_median(values)
            assert median.shape == () and median.dtype == dtype and median.item() == values.median().item()
    assert torch.isnan(lower_median(torch.tensor([1.0, float("nan"), 0.0], dtype=dtype)))
    compiled = torch.compile(lambda x: lower_median(x * 2) + 1)  # a registered op: no graph break
    values = torch.rand(101, generator=generator, dtype=dtype)
    assert compiled(values).item() == ((values * 2).median() + 1).item()
    with pytest.raises(ValueError, match="non-empty 1-D"):
        lower_median(torch.zeros(2, 2))
