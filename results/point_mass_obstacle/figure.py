"""The sampled trajectories of MPPI and SOPPI at t = 0 on the point-mass obstacle tasks (``samples_t0.png``).

Each planner plans once from the start of seed 0 with the task's values (K = 64, H = 20, the tuned σ = 1.0,
λ = 1; SOPPI's ε = 0.03, and in the third column its config default ε = 0.5). Its ``last_diagnostics.samples``
(the K action sequences it weighed, after SOPPI's SVGD moves) are rolled out through the task's model from the
start state and drawn, darker for larger weights, with the weighted plan u* (red) and the obstacles, goal
and arena::

    .venv/bin/python results/point_mass_obstacle/figure.py [--samples K] [--out PATH]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import torch
from matplotlib.patches import Circle, Rectangle

import soppi_gym  # noqa: F401  (registers the envs)
from soppi_gym.agents import MPPIAgent, SOPPIAgent

HERE = Path(__file__).resolve().parent
ENVS = {"PointMassObstacle-v0": "soppi_gym/PointMassObstacle-v0", "PointMassGap-v0": "soppi_gym/PointMassGap-v0"}
AGENTS = {"MPPI": (MPPIAgent, {}), "SOPPI": (SOPPIAgent, {}),
          "SOPPI ε = 0.5": (SOPPIAgent, {"svgd_step_size": 0.5})}


def rollout(model, x0: np.ndarray, actions: torch.Tensor) -> np.ndarray:
    """Positions ``[K, H + 1, 2]`` of action sequences ``[K, H, 2]`` rolled out from ``x0``."""
    x = torch.as_tensor(x0, dtype=actions.dtype).expand(actions.shape[0], 4)
    positions = [x[:, :2]]
    with torch.no_grad():
        for t in range(actions.shape[1]):
            x = model.step(x, actions[:, t])
            positions.append(x[:, :2])
    return torch.stack(positions, dim=1).numpy()


def draw(ax, env, agent, title: str) -> None:
    """Plan once from the env's seed-0 start and draw the samples on ``ax``."""
    x0, _ = env.reset(seed=0)
    agent.predict(x0, episode_start=np.array([True]))
    diagnostics = agent.last_diagnostics
    model = env.unwrapped.planning_task().dynamics
    paths = rollout(model, x0, diagnostics.samples.detach())
    plan = rollout(model, x0, diagnostics.plan.detach()[None])[0]
    weights = diagnostics.weights.detach().numpy().reshape(-1)
    course = env.unwrapped.course
    x_min, x_max, y_min, y_max = course.arena
    ax.add_patch(Rectangle((x_min, y_min), x_max - x_min, y_max - y_min, fill=False, lw=1.0, color="k"))
    for cx, cy, r in course.obstacles:
        ax.add_patch(Circle((cx, cy), r, color="0.6", zorder=1))
    ax.add_patch(Circle(course.goal, course.goal_radius, color="tab:green", alpha=0.6, zorder=1))
    shade = weights / max(weights.max(), 1e-300)
    for k in np.argsort(shade):
        ax.plot(paths[k, :, 0], paths[k, :, 1], color="tab:blue", lw=0.7, alpha=0.15 + 0.85 * shade[k], zorder=2)
    ax.plot(plan[:, 0], plan[:, 1], color="tab:red", lw=2.0, zorder=3, label="plan u*")
    ax.plot(*x0[:2], "ko", ms=3, zorder=4)
    ax.set_xlim(x_min - 0.1, x_max + 0.1)
    ax.set_ylim(y_min - 0.1, y_max + 0.1)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    ax.tick_params(labelsize=7)


def main() -> None:
    """Draw the figure."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=None, help="K (default: the task's, 64)")
    parser.add_argument("--out", type=Path, default=HERE / "samples_t0.png")
    args = parser.parse_args()
    torch.manual_seed(0)
    fig, axes = plt.subplots(len(ENVS), len(AGENTS), figsize=(12.0, 5.6), squeeze=False)
    keywords = {} if args.samples is None else {"num_samples": args.samples}
    for row, (name, env_id) in enumerate(ENVS.items()):
        for column, (label, (agent_class, own)) in enumerate(AGENTS.items()):
            env = gym.make(env_id)
            agent = agent_class(env, seed=0, **own, **keywords)
            draw(axes[row, column], env, agent, f"{label}, {name}: K = {agent.config.num_samples} at t = 0")
    axes[0, 0].legend(loc="lower left", fontsize=7)
    fig.tight_layout()
    fig.savefig(args.out, dpi=72)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
