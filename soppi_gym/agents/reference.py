"""Reference policies for planners: any SB3 model (with its ``VecNormalize`` statistics) or callable as
``u_ref(x)``, rolled forward from the current state each control step.

The walker task follows the paper: the running cost gains a tracking term ``(v_t − u_ref,t)ᵀ R (v_t −
u_ref,t)``, where ``u_ref,0..H−1`` are the actions the reference takes when it is rolled forward from the
current state with its own actions, and the shifted plan's last action is the reference's action at the
plan's next-to-last state, ``PPO(x_{N−1})``. :class:`ReferenceTracker` does both, for any agent:
``SOPPIAgent(env, reference=PPO.load("model.zip"))``, or ``reference="path/folder"`` (a pickle-free export,
see :mod:`soppi_gym.agents.sb3`), or a function of the observation. A path to SB3's own ``model.zip`` loads
only with ``trust_pickle=True`` (SB3 unpickles it, and a crafted file runs code). The walker envs load the
shipped PPO gait by default (:func:`default_reference_path`, a pickle-free export).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
import torch
from torch import Tensor

from soppi_gym.agents.sb3 import SB3Agent
from soppi_gym.agents.sb3_files import POLICY_FILE, is_safe_export
from soppi_gym.core import Cost, Dynamics, Planner, PlanState

__all__ = [
    "REFERENCE_DIR",
    "CallableReference",
    "ReferencePolicy",
    "ReferenceTracker",
    "ReferenceTrackingCost",
    "SB3Reference",
    "as_reference_policy",
    "default_reference_path",
]

REFERENCE_DIR = Path(__file__).resolve().parent.parent / "assets" / "reference"
"""Where ``python -m soppi_gym.train_reference env=<name> install=true`` installs a reference: the
pickle-free export folder ``<name>/`` (``policy.json``, ``policy.pt``, ``vecnormalize.npz``)."""


def default_reference_path(env_name: str) -> Path:
    """The shipped reference of an app env name (``"walker2d"``): its pickle-free export folder; raises
    ``FileNotFoundError`` if it is not installed."""
    path = REFERENCE_DIR / env_name
    if not is_safe_export(path):
        raise FileNotFoundError(
            f"no reference policy is installed for {env_name!r} ({path / POLICY_FILE} is missing); make it with "
            f"`python -m soppi_gym.train_reference env={env_name} install=true` or pass reference="
        )
    return path


@runtime_checkable
class ReferencePolicy(Protocol):
    """A batched deterministic policy on observations: ``policy(observations [B, obs]) -> actions [B, nu]``."""

    def __call__(self, observations: Tensor) -> Tensor:
        """Actions for a batch of observations (torch tensors in, torch tensors out)."""
        ...


class SB3Reference:
    """An SB3 model's deterministic action, with its ``VecNormalize`` observation transform, as a batched
    torch function (the same action as ``model.predict(normalized_obs, deterministic=True)``).

    Args:
        model: a loaded SB3 algorithm or policy with a Box action space.
        obs_rms: ``VecNormalize.obs_rms`` (mean, var) or None for raw observations.
        clip_obs, epsilon: VecNormalize's observation clip and variance epsilon.
    """

    def __init__(self, model: Any, obs_rms: Any = None, clip_obs: float = 10.0, epsilon: float = 1e-8) -> None:
        self.policy = getattr(model, "policy", model)
        self.policy.set_training_mode(False)
        space = self.policy.action_space
        self.low = torch.as_tensor(space.low, dtype=torch.float32)
        self.high = torch.as_tensor(space.high, dtype=torch.float32)
        self.mean = None if obs_rms is None else torch.as_tensor(obs_rms.mean, dtype=torch.float32)
        self.scale = None if obs_rms is None else torch.as_tensor(np.sqrt(obs_rms.var + epsilon), dtype=torch.float32)
        self.clip_obs = float(clip_obs)

    @classmethod
    def from_agent(cls, agent: Any) -> SB3Reference:
        """From an :class:`~soppi_gym.agents.sb3.SB3Agent` (model plus statistics)."""
        return cls(agent.model, agent.obs_rms, agent.clip_obs, agent.epsilon)

    def __call__(self, observations: Tensor) -> Tensor:
        """Deterministic actions [B, nu] (clipped to the action space, as SB3's ``predict``)."""
        obs = observations.to(torch.float32)
        if self.mean is not None:
            obs = ((obs - self.mean) / self.scale).clamp(-self.clip_obs, self.clip_obs)
        with torch.no_grad():
            actions = self.policy._predict(obs.to(self.policy.device), deterministic=True).cpu()
        return torch.maximum(torch.minimum(actions.to(torch.float32), self.high), self.low)


class CallableReference:
    """A user function ``action = f(observation)`` on one numpy observation, as a batched reference."""

    def __init__(self, function: Callable[[np.ndarray], Any]) -> None:
        self.function = function

    def __call__(self, observations: Tensor) -> Tensor:
        """``f`` applied to each row."""
        rows = [np.asarray(self.function(o), dtype=np.float32).reshape(-1) for o in observations.cpu().numpy()]
        return torch.from_numpy(np.stack(rows))


def as_reference_policy(reference: Any, *, trust_pickle: bool = False) -> ReferencePolicy:
    """A :class:`ReferencePolicy` from a path (a pickle-free export folder, or — only with
    ``trust_pickle=True`` — an SB3 ``.zip`` with its statistics next to it), an SB3 model, an
    :class:`~soppi_gym.agents.sb3.SB3Agent`, an SB3-style object with ``predict``, or a function of one
    observation.

    Raises:
        UntrustedFileError: (a ``ValueError``) for a path to a pickled SB3 file without ``trust_pickle=True``.
    """
    if isinstance(reference, (str, Path)):
        return SB3Reference.from_agent(SB3Agent.load(reference, trust_pickle=trust_pickle))
    if isinstance(reference, (SB3Reference, CallableReference)):
        return reference
    if isinstance(reference, SB3Agent):
        return SB3Reference.from_agent(reference)
    if hasattr(reference, "policy") and hasattr(reference.policy, "_predict"):
        return SB3Reference(reference)
    if hasattr(reference, "predict"):
        return CallableReference(lambda obs: reference.predict(obs, deterministic=True)[0])
    if callable(reference):
        return CallableReference(reference)
    raise ValueError(
        "reference must be a path (a pickle-free export folder, or an SB3 .zip with trust_pickle=True), an SB3 "
        "model or SB3Agent, or a function "
        f"observation -> action; got {type(reference).__name__}"
    )


class ReferenceTrackingCost:
    """``base.running + weight · ‖u_t − u_ref,t‖²`` (the paper's ``(v − u_ref)ᵀ R (v − u_ref)``, R = weight·I),
    with ``u_ref`` [H, nu] set before each plan by :class:`ReferenceTracker`.

    Args:
        base: the task cost (state terms, the paper's ``xᵀQx``; keep them ≫ the tracking term).
        weight: R's diagonal (≥ 0).
    """

    def __init__(self, base: Cost, weight: float) -> None:
        if not (isinstance(weight, (int, float)) and math.isfinite(weight) and weight >= 0):
            raise ValueError(f"reference_weight must be a finite number >= 0, got {weight!r}")
        self.base = base
        self.weight = float(weight)
        self.uses_previous_state = bool(getattr(base, "uses_previous_state", False))
        self.reference: Tensor | None = None

    def set_reference(self, actions: Tensor) -> None:
        """The reference actions ``u_ref,0..H−1`` [H, nu] of the coming plan."""
        self.reference = actions

    def running(self, x_next: Tensor, u: Tensor, t: int = 0, previous: Tensor | None = None) -> Tensor:
        """The base cost plus the tracking term of timestep ``t``."""
        cost = self.base.running(x_next, u, t, previous=previous) if self.uses_previous_state else \
            self.base.running(x_next, u, t)
        if self.reference is None or self.weight == 0:
            return cost
        reference = self.reference[min(t, self.reference.shape[0] - 1)].to(u.dtype)
        return cost + self.weight * (u - reference).square().sum(-1)

    def terminal(self, x: Tensor) -> Tensor:
        """The base cost's terminal cost."""
        return self.base.terminal(x)

    def __getattr__(self, name: str) -> Any:  # expose the base cost's attributes (reward, healthy, …)
        if name == "base":
            raise AttributeError(name)
        return getattr(self.base, name)


class ReferenceTracker:
    """Before each plan: roll the reference forward from the current state (its own actions, through the
    agent's dynamics), hand its actions to the tracking cost, and make the plan's last action
    ``policy(x_{N−1})``, the reference's action at the state the nominal plan reaches at its next-to-last
    step. At an episode's first step the whole nominal plan starts from the reference's actions.

    The plan is changed through the planner's own hooks (``nominal_plan``, ``warm_start``,
    ``set_last_action``), so the tracker works with any planner without knowing how it stores its plan.
    Both rollouts are one batch of two trajectories through ``dynamics.step``, so a MuJoCo task's are exact
    simulator steps. Costs ``H`` model steps and ``2H`` policy calls per control step.

    Args:
        policy: the reference (anything :func:`as_reference_policy` accepts).
        observation: maps planning states [B, nx] to the policy's observations [B, obs].
        weight: the tracking weight R (see :class:`ReferenceTrackingCost`).
        fill_last: make the last action ``policy(x_{N−1})`` (the paper's ``U_init``).
        warm_start: start each episode's plan from the reference's actions.
        trust_pickle: let a path to SB3's pickled ``.zip`` / ``.pkl`` load (they run code when crafted).
    """

    def __init__(self, policy: Any, observation: Callable[[Tensor], Tensor], weight: float = 0.1,
                 fill_last: bool = True, warm_start: bool = True, *, trust_pickle: bool = False) -> None:
        self.policy = as_reference_policy(policy, trust_pickle=trust_pickle)
        self.observation = observation
        self.weight = float(weight)
        self.fill_last = bool(fill_last)
        self.warm_start = bool(warm_start)
        self.last_reference: Tensor | None = None
        self.planner: Planner | None = None

    def attach(self, planner: Planner) -> None:
        """The planner whose plans :meth:`prepare` prepares by default (the agent attaches its own)."""
        self.planner = planner

    def wrap_cost(self, cost: Cost) -> ReferenceTrackingCost:
        """The task cost with the tracking term (what the planner is built with)."""
        return ReferenceTrackingCost(cost, self.weight)

    def prepare(self, x0: Tensor, plan_state: PlanState, dynamics: Dynamics, cost: ReferenceTrackingCost,
                planner: Planner | None = None) -> PlanState:
        """Set ``cost``'s reference for a plan from ``x0`` [nx] and return the plan state to plan with.

        Args:
            x0: the current state [nx].
            plan_state: the plan the planner is about to plan from.
            dynamics: the model both trajectories roll forward in.
            cost: the tracking cost the planner was built with (:meth:`wrap_cost`).
            planner: the planner that made ``plan_state`` (default: the attached one, see :meth:`attach`).
        """
        planner = planner if planner is not None else self.planner
        if planner is None:
            raise ValueError("ReferenceTracker.prepare needs the planner (pass planner= or attach() it first)")
        plan = planner.nominal_plan(plan_state)  # [H, nu] (Stein MPC: the particles' mean)
        horizon, dtype = plan.shape[0], plan.dtype
        reference = torch.empty_like(plan)
        with torch.no_grad():
            x = x0.to(dtype).reshape(1, -1).expand(2, -1).clone()
            fill = None
            for t in range(horizon):
                action = self.policy(self.observation(x)).to(dtype=dtype, device=plan.device)
                reference[t] = action[0]
                if t == horizon - 1:
                    fill = action[1]
                    break
                x = dynamics.step(x, torch.stack((action[0], plan[t])))
        cost.set_reference(reference)
        self.last_reference = reference
        if plan_state.step == 0 and self.warm_start:
            return planner.warm_start(plan_state, reference)
        if self.fill_last and fill is not None:
            return planner.set_last_action(plan_state, fill)
        return plan_state
