"""Gymnasium envs (registered on import as ``soppi_gym/…-v0``) and the planning-task mechanism."""

from gymnasium.envs.registration import register, registry

from soppi_gym.envs.cartpole_swingup import CartPoleSwingUpEnv, cartpole_swingup_cost
from soppi_gym.envs.task import PlanningTask, PlanningTaskProvider, get_planning_task

__all__ = ["CartPoleSwingUpEnv", "PlanningTask", "PlanningTaskProvider", "cartpole_swingup_cost", "get_planning_task"]

if "soppi_gym/CartPoleSwingUp-v0" not in registry:
    register(
        id="soppi_gym/CartPoleSwingUp-v0",
        entry_point="soppi_gym.envs.cartpole_swingup:CartPoleSwingUpEnv",
    )  # the env truncates itself after episode_seconds (10 s by default)

if "soppi_gym/Walker2dStairs-v0" not in registry:
    register(
        id="soppi_gym/Walker2dStairs-v0",
        entry_point="soppi_gym.envs.walker:Walker2dStairsEnv",
        max_episode_steps=1000,
    )

if "soppi_gym/PandaPush-v0" not in registry:
    register(
        id="soppi_gym/PandaPush-v0",
        entry_point="soppi_gym.envs.panda_push:PandaPushEnv",
        max_episode_steps=20,
    )  # 20 pushes: the sampling planners need ~10 to reach the target, then settle
