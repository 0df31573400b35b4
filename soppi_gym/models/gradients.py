"""Choosing where a planner's gradients come from: ``gradient_model="autograd" | "finite_difference" |
"learned"`` (or a model object), turned into the differentiable ``gradient_model`` the planners take.

States and costs always come from the rollout model; the gradient model only supplies derivatives:
autograd through the model itself (analytic models), finite differences of the model's own steps
(:class:`~soppi_gym.core.gradients.FiniteDifferenceDynamics`, for simulators such as MuJoCo, RK4
included), or a learned one-step model (:class:`~soppi_gym.models.learned.RecurrentDynamicsModel`)
whose derivatives ride on the simulator's values
(:class:`~soppi_gym.core.gradients.SurrogateGradientDynamics`). Gaussian noise on the choice is a
planner setting (``gradient_noise_std``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from soppi_gym.core import Dynamics, PlannerConfig
from soppi_gym.core.gradients import FiniteDifferenceDynamics, SurrogateGradientDynamics
from soppi_gym.models.learned import RecurrentDynamicsModel

__all__ = ["GRADIENT_MODELS", "resolve_gradient_model"]

GRADIENT_MODELS = ("autograd", "finite_difference", "learned")
"""The names ``gradient_model=`` accepts."""


def _env_ids(env: Any) -> tuple[str, ...] | None:
    # the env's id and the ids whose learned models it accepts (the stairs accept Walker2d-v5's)
    spec = getattr(env, "spec", None) or getattr(getattr(env, "unwrapped", None), "spec", None)
    if spec is None:
        return None
    return (spec.id, *getattr(getattr(env, "unwrapped", env), "compatible_model_env_ids", ()))


def resolve_gradient_model(
    choice: str | Dynamics | None,
    model: Dynamics,
    config: PlannerConfig,
    env: Any = None,
    weights: str | Path | None = None,
    finite_difference_eps: float = 1e-4,
) -> Dynamics:
    """The differentiable model a planner takes its gradients through.

    Args:
        choice: ``"autograd"``, ``"finite_difference"``, ``"learned"``, a differentiable model, or None
            (autograd when ``model`` is differentiable, finite differences otherwise).
        model: the rollout model.
        config: the planner's config (its action bounds keep the finite differences inside the box).
        env: the env, whose id a learned model's file must match.
        weights: the learned model's weights file (``gradient_model="learned"``).
        finite_difference_eps: the perturbation of the finite differences.

    Raises:
        ValueError: for an unknown name, ``"autograd"`` on a model that is not differentiable, or
            ``"learned"`` without a weights file.
    """
    if choice is None:
        choice = "autograd" if getattr(model, "differentiable", False) else "finite_difference"
    if not isinstance(choice, str):
        if not getattr(choice, "differentiable", False):
            raise ValueError("gradient_model= must be one of "
                             f"{GRADIENT_MODELS} or a differentiable model (its .differentiable is False)")
        return choice if choice is model else SurrogateGradientDynamics(model, choice)
    if choice == "autograd":
        if not getattr(model, "differentiable", False):
            raise ValueError(
                f"gradient_model='autograd' needs a differentiable model, and {type(model).__name__} is not; use "
                "gradient_model='finite_difference' or gradient_model='learned' (with gradient_weights=)"
            )
        return model
    if choice == "finite_difference":
        return FiniteDifferenceDynamics(model, finite_difference_eps, action_high=config.action_high)
    if choice == "learned":
        if weights is None:
            raise ValueError(
                "gradient_model='learned' needs gradient_weights= (a file from python -m soppi_gym.train_dynamics "
                "env=...)"
            )
        learned = RecurrentDynamicsModel.load(weights, nx=model.nx, nu=model.nu, env_id=_env_ids(env))
        return SurrogateGradientDynamics(model, learned.to(config.device))
    raise ValueError(f"gradient_model must be one of {GRADIENT_MODELS} or a differentiable model, got {choice!r}")
