"""Task costs as batched torch callables.

A cost is an object with ``running(x_next, u, t)`` and ``terminal(x)`` (see
:class:`~soppi_gym.core.types.Cost`), or any batched function ``cost(x_next [K, nx], u [K, nu]) -> [K]``
(wrapped by :func:`as_cost`). For MuJoCo envs the state is ``x = [qpos, qvel]`` (plus ``act`` when the
model has activations).
"""

from soppi_gym.costs.callable import CallableCost, as_cost
from soppi_gym.costs.mujoco import (
    InvertedPendulumCost,
    LocomotionCost,
    hopper_forward,
    inverted_pendulum_balance,
    walker2d_forward,
)
from soppi_gym.costs.obstacles import ObstacleCost, ObstacleCourse
from soppi_gym.costs.quadratic import QuadraticCost, wrap_angle
from soppi_gym.costs.walker import WalkerCost

__all__ = [
    "CallableCost",
    "InvertedPendulumCost",
    "LocomotionCost",
    "ObstacleCost",
    "ObstacleCourse",
    "QuadraticCost",
    "WalkerCost",
    "as_cost",
    "hopper_forward",
    "inverted_pendulum_balance",
    "walker2d_forward",
    "wrap_angle",
]
