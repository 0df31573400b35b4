"""Gymnasium envs (registered on import as ``soppi_gym/…-v0``) and their planning tasks.

Importing this package registers the envs with Gymnasium and the MuJoCo task provider with
:func:`soppi_gym.core.task.register_task_provider` (any env whose ``unwrapped`` holds a MuJoCo model and
data plans on simulator rollouts, :mod:`soppi_gym.envs.mujoco_tasks`).
"""

from gymnasium.envs.registration import register, registry

from soppi_gym.core.task import PlanningTask, PlanningTaskProvider, get_planning_task, register_task_provider
from soppi_gym.envs.cartpole_swingup import CartPoleSwingUpEnv, cartpole_swingup_cost
from soppi_gym.envs.mujoco_tasks import mujoco_planning_task
from soppi_gym.envs.point_mass_obstacle import PointMassObstacleEnv
from soppi_gym.envs.wrappers import is_mujoco_env, mujoco_dynamics

__all__ = [
    "CartPoleSwingUpEnv",
    "PlanningTask",
    "PlanningTaskProvider",
    "PointMassObstacleEnv",
    "cartpole_swingup_cost",
    "get_planning_task",
    "mujoco_dynamics",
]

register_task_provider("mujoco", is_mujoco_env, mujoco_planning_task, "a MuJoCo env (env.unwrapped.model / .data)")

if "soppi_gym/CartPoleSwingUp-v0" not in registry:
    register(
        id="soppi_gym/CartPoleSwingUp-v0",
        entry_point="soppi_gym.envs.cartpole_swingup:CartPoleSwingUpEnv",
        max_episode_steps=500,
    )  # 500 steps = the default 10 s at dt 0.02 s, as the env truncates itself after episode_seconds; a longer
    # episode also needs gym.make(..., max_episode_steps=n) (Gymnasium's TimeLimit cuts at the registered 500)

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

if "soppi_gym/PointMassObstacle-v0" not in registry:
    register(
        id="soppi_gym/PointMassObstacle-v0",
        entry_point="soppi_gym.envs.point_mass_obstacle:PointMassObstacleEnv",
        max_episode_steps=80,
    )  # 8 s at dt 0.1 s: about twice the time the point mass needs to get round the obstacle

if "soppi_gym/PointMassGap-v0" not in registry:
    register(
        id="soppi_gym/PointMassGap-v0",
        entry_point="soppi_gym.envs.point_mass_obstacle:PointMassObstacleEnv",
        kwargs={"course": "gap"},
        max_episode_steps=80,
    )
