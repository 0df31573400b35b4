"""Dynamics models as batched callables: the analytic cart-pole, MuJoCo rollouts, a learned model."""

from soppi_gym.models.cartpole import CartPoleDynamics, CartPoleParams
from soppi_gym.models.learned import RecurrentDynamicsModel
from soppi_gym.models.mujoco_rollout import MujocoDynamics, MujocoRollout

__all__ = ["CartPoleDynamics", "CartPoleParams", "MujocoDynamics", "MujocoRollout", "RecurrentDynamicsModel"]
