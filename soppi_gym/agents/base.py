"""The SB3-compatible agent shell shared by all planners.

``agent.predict(observation, state=None, episode_start=None, deterministic=False) -> (action, state)``
follows Stable-Baselines3's ``PolicyPredictor`` contract: single or batched observations, Box actions
clipped, numpy out, so ``evaluate_policy(agent, env)`` works. The agent owns one plan state per env
of a batch; ``episode_start[i]`` resets plan i's warm start. Like SB3's ``BaseAlgorithm``, an agent has
``save(path)`` / ``load(path, env=...)`` (a pickle-free ``.zip``, :mod:`soppi_gym.agents.saving`),
``set_random_seed(seed)`` and ``get_env()``.
"""

from __future__ import annotations

import dataclasses
import os
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch
from gymnasium import spaces

from soppi_gym.agents import saving
from soppi_gym.agents.reference import ReferenceTracker, default_reference_path
from soppi_gym.core import Cost, Dynamics, PlanDiagnostics, Planner, PlannerConfig, PlanState, check_plan_state
from soppi_gym.core.checks import SEED_RANGE, is_int
from soppi_gym.core.task import PlanningTask
from soppi_gym.costs.callable import as_cost
from soppi_gym.envs import get_planning_task  # (the package: importing it registers the MuJoCo task provider)
from soppi_gym.envs.defaults.common import overlay
from soppi_gym.envs.wrappers import real_array
from soppi_gym.models.gradients import GRADIENT_MODELS, resolve_gradient_model

__all__ = ["MPCAgent"]

_Agent = TypeVar("_Agent", bound="MPCAgent")



class MPCAgent:
    """Base class of the planning agents; subclasses set ``config_class`` and ``planner_class``.

    Args:
        env: a Gymnasium env, a Gymnasium vector env in this process (``gym.make_vec(id, num_envs=n)``, a
            ``SyncVectorEnv``: its single observation and action spaces are used) or a SB3 ``DummyVecEnv``,
            providing the spaces and, unless ``model`` and ``cost`` are given, the planning task:
            ``env.unwrapped.planning_task()`` for our envs; for any MuJoCo env
            (found through ``env.unwrapped``), rollouts on the simulator from its current state, with
            ``cost`` or the cost shipped for it (:mod:`soppi_gym.envs.mujoco_tasks`).
        model: the dynamics model (overrides the env's).
        cost: the task cost (overrides the env's): a :class:`~soppi_gym.core.types.Cost`, or a batched
            function ``cost(x_next [K, nx], u [K, nu]) -> [K]``; for MuJoCo envs ``x = [qpos, qvel]``
            (plus ``act`` when the model has activations). With your own cost the task's fixed λ (tuned in
            its cost's units) does not apply: λ is adaptive unless you pass ``temperature=``.
        terminal_cost: with a cost function, an optional ``terminal_cost(x_H [K, nx]) -> [K]``.
        gradient_model: the model derivatives are taken through, for the planners that use them (SOPPI, and
            the baselines' ``grad_mode="autograd"``; MPPI ignores it): ``"autograd"`` (through a differentiable model;
            the default when the model is differentiable), ``"finite_difference"`` (perturbed steps of
            the model itself, e.g. MuJoCo; the default otherwise), ``"learned"`` (a learned one-step
            model, see ``gradient_weights``), or a differentiable model object. States and costs always
            come from ``model``; only the derivatives come from the gradient model. (Renamed from ``gradients=``.)
        gradient_weights: with ``gradient_model="learned"``, the weights file of a learned model
            (``python -m soppi_gym.train_dynamics``).
        nthread: threads of the MuJoCo rollouts (default: the CPU cores available).
        reference: a reference policy the plan tracks (see :mod:`soppi_gym.agents.reference`): a path to
            an SB3 model ``.zip`` (its VecNormalize statistics next to it), an SB3 model or
            :class:`~soppi_gym.agents.sb3.SB3Agent`, or a function ``observation -> action``. Each step
            it is rolled forward from the current state, the cost gains ``reference_weight·‖u_t −
            u_ref,t‖²`` and the plan's last action becomes the reference's. None: the task's default
            (the walker envs: the shipped PPO gait; others: none); False: no reference.
        reference_weight: R of the tracking term (None: the task's, else 0.1).
        trust_pickle: load a reference given as a Stable-Baselines3 .zip path even though SB3 unpickles it
            (a pickle can run code); only for files you trust.
        config: a complete config object; otherwise one is built from the task's defaults and
            ``hyperparameters``.
        observation_space: needed when ``env`` is None to check observations (default: a state [nx]).
        action_space: used to clip actions and, when the config has no bounds, as the action bounds.
        planner_kwargs: extra keyword arguments of the planner (e.g. SOPPI's ``gradient_source=``).
        **hyperparameters: fields of ``config_class`` (e.g. ``num_samples=500, horizon=80, seed=0``).
    """

    config_class: ClassVar[type[PlannerConfig]] = PlannerConfig
    planner_class: ClassVar[type[Planner]] = Planner

    def __init__(
        self,
        env: Any = None,
        *,
        model: Dynamics | None = None,
        cost: Cost | Callable[..., Any] | None = None,
        terminal_cost: Callable[..., Any] | None = None,
        gradient_model: str | Dynamics | None = None,
        gradient_weights: str | None = None,
        nthread: int | None = None,
        reference: Any = None,
        reference_weight: float | None = None,
        trust_pickle: bool = False,
        config: PlannerConfig | None = None,
        observation_space: spaces.Space | None = None,
        action_space: spaces.Space | None = None,
        planner_kwargs: dict[str, Any] | None = None,
        **hyperparameters: Any,
    ) -> None:
        if "gradients" in hyperparameters:
            raise TypeError("gradients= is now gradient_model= (the model derivatives are taken through: "
                            f"one of {GRADIENT_MODELS} or a differentiable model)")
        self._env = env
        self._random_seed: int | None = None
        model_given, cost_given = model is not None, cost is not None
        if cost is not None or terminal_cost is not None:
            if cost is None:
                raise ValueError("terminal_cost= needs a running cost function as cost=")
            cost = as_cost(cost, terminal_cost)
        task = None
        if model is None or cost is None:
            if env is None:
                raise ValueError("pass env= (one that provides a planning task) or both model= and cost=")
            task = get_planning_task(env, cost=cost if model is None else None, nthread=nthread)
        self.model = model if model is not None else task.dynamics
        self.cost = cost if cost is not None else task.cost
        self.state_from_observation = task.state_from_observation if task is not None else np.asarray
        self.state_from_env = task.state_from_env if task is not None and model is None else None
        task_cost = self.cost
        given_gradient_model, given_gradient_weights = gradient_model, gradient_weights
        self.reference, reference_file = self._make_reference(reference, reference_weight, task, trust_pickle)
        if self.reference is not None:
            self.cost = self.reference.wrap_cost(self.cost)
        if gradient_model is None and task is not None and task.gradient_model is not None and model is None:
            gradient_model = task.gradient_model
            gradient_weights = gradient_weights if gradient_weights is not None else task.gradient_weights
        self.observation_space = observation_space or self._env_space(env, "observation_space")
        self.action_space = action_space or self._env_space(env, "action_space")
        if config is None:
            # the user's keywords over the task's values; a given sigma_fraction (target_ess) drops the task's
            # noise_sigma (temperature), as the config refuses both (envs.defaults.common.EXCLUSIVE_FIELDS)
            task_values = self._task_defaults(task, hyperparameters)
            if cost_given:  # the task's λ is in its own cost's units
                task_values.pop("temperature", None)
            config = self._make_config(overlay(task_values, hyperparameters))
        elif hyperparameters:
            raise ValueError(
                f"pass either config= or hyperparameter keywords, not both (got {sorted(hyperparameters)})"
            )
        elif not isinstance(config, self.config_class):
            raise ValueError(f"config must be a {self.config_class.__name__}, got {type(config).__name__}")
        else:
            config = dataclasses.replace(config, **self._box_bounds(config))
        self.config = config
        planner_kwargs = dict(planner_kwargs or {})
        given_planner_kwargs = dict(planner_kwargs)
        if self.planner_class.config_uses_gradients(config) and "gradient_model" not in planner_kwargs:
            planner_kwargs["gradient_model"] = resolve_gradient_model(
                gradient_model, self.model, config, env=env, weights=gradient_weights
            )
        elif isinstance(gradient_model, str) and gradient_model not in GRADIENT_MODELS:
            raise ValueError(f"gradient_model must be one of {GRADIENT_MODELS} or a model, got {gradient_model!r}")
        self.planner = self.planner_class(config, self.model, self.cost, **planner_kwargs)
        if self.reference is not None:
            self.reference.attach(self.planner)
        self.asset_files: dict[str, str] = {}
        """The files this agent loaded, by role (``"reference"``: the reference policy's file or export folder;
        ``"gradient_weights"``: the learned gradient model's weights; ``"dynamics"``: the task's learned planning
        model), whether the user named them or the task's defaults filled them in (the walker's shipped PPO gait
        and learned model, the push task's model): the experiments app hashes them into a run's identity, so a
        retrained shipped model is another run."""
        if model is None and task is not None and task.dynamics_file is not None:
            self.asset_files["dynamics"] = task.dynamics_file
        if reference_file is not None:
            self.asset_files["reference"] = reference_file
        uses_learned = self.planner_class.config_uses_gradients(config) and "gradient_model" not in given_planner_kwargs
        if uses_learned and gradient_model == "learned" and gradient_weights is not None:
            self.asset_files["gradient_weights"] = os.fspath(gradient_weights)
        self._plan_states: list[PlanState] = []
        self._logger: Any = None
        self._dump_every_step = True
        self._logged_steps = 0
        self._build_arguments = {  # what save() records of the task and load() passes again (see _task_identity)
            "model": self.model, "cost": task_cost, "model_given": model_given, "cost_given": cost_given,
            "gradient_model": given_gradient_model, "gradient_weights": given_gradient_weights,
            "resolved_gradient_model": self.planner.gradient_model if self.planner.uses_gradients else None,
            "reference": reference, "reference_weight": reference_weight, "nthread": nthread,
            "planner_kwargs": given_planner_kwargs,
        }

    @property
    def _task_identity(self) -> dict[str, Any]:
        """The JSON identity of the agent's task (:func:`~soppi_gym.agents.saving.describe_task`)."""
        return saving.describe_task(self._env, observation_space=self.observation_space,
                                    action_space=self.action_space, **self._build_arguments)

    @staticmethod
    def _env_space(env: Any, name: str) -> Any:
        """The env's ``name`` space: a Gymnasium vector env's ``single_<name>`` (its batched one has a leading
        ``num_envs`` dimension), else ``env.<name>`` (a SB3 VecEnv's spaces are already one env's)."""
        single = getattr(env, f"single_{name}", None)
        return single if single is not None else getattr(env, name, None)

    @staticmethod
    def _make_reference(reference: Any, weight: float | None, task: PlanningTask | None,
                        trust_pickle: bool = False) -> tuple[ReferenceTracker | None, str | None]:
        """``(tracker, file)``: the reference tracker of ``reference`` (a policy, path or function) or of the one
        the task names, and the file or folder it was loaded from (None: none, or a policy object)."""
        if reference is False or (isinstance(reference, str) and reference.lower() in ("none", "false")):
            return None, None
        if task is not None and task.observation_from_state is not None:
            observation = task.observation_from_state
        else:
            def observation(x: torch.Tensor) -> torch.Tensor:
                return x
        if reference is None:
            if task is None or task.reference is None:
                return None, None
            # the task's shipped reference: a pickle-free export, loaded only when the agent uses it
            if weight is None:
                weight = task.reference_weight
            reference, trust_pickle = default_reference_path(task.reference), False
        file = os.fspath(reference) if isinstance(reference, (str, os.PathLike)) else None
        tracker = ReferenceTracker(reference, observation, 0.1 if weight is None else weight, trust_pickle=trust_pickle)
        return tracker, file

    def _task_defaults(self, task: PlanningTask | None, given: dict[str, Any]) -> dict[str, Any]:
        """The task's tuned values for this agent's config class, given the user's keywords."""
        if task is None:
            return {}
        if callable(task.hyperparameters):
            return dict(task.hyperparameters(self.config_class, given))
        # a mapping: each entry applies where the planner has the field (e.g. SOPPI's step size)
        names = {f.name for f in dataclasses.fields(self.config_class)}
        return {k: v for k, v in task.hyperparameters.items() if k in names}

    def _make_config(self, values: dict[str, Any]) -> PlannerConfig:
        names = {f.name for f in dataclasses.fields(self.config_class)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ValueError(
                f"unknown hyperparameter(s) {unknown} for {type(self).__name__}; expected some of {sorted(names)}"
            )
        return self.config_class(**{**self._box_bounds(values), **values})

    def _box_bounds(self, given: Any) -> dict[str, tuple[float, ...]]:
        """The action space's bounds for the bound fields that ``given`` (config or dict) leaves unset."""
        if not isinstance(self.action_space, spaces.Box):
            return {}
        lookup = given.get if isinstance(given, dict) else lambda key: getattr(given, key)
        bounds = {"action_low": self.action_space.low, "action_high": self.action_space.high}
        return {k: tuple(float(b) for b in v.reshape(-1)) for k, v in bounds.items() if lookup(k) is None}

    # -- SB3 contract -------------------------------------------------------------------------------
    def predict(
        self,
        observation: np.ndarray,
        state: Sequence[PlanState] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[PlanState, ...]]:
        """Plan one action per observation.

        Args:
            observation: one observation (shape of the observation space) or a batch ``(n_envs, *shape)``.
            state: the plan states returned by the previous call (None: the agent's own). A state passed in
                is checked (:func:`~soppi_gym.core.planner.check_plan_state`): made by this agent's planner
                class, with its shapes, dtype and device, and finite.
            episode_start: ``(n_envs,)`` booleans; True resets that env's plan (warm start).
            deterministic: accepted for SB3 compatibility; planning is always the same for the same
                seed, and its sampling noise comes from the planner's own seeded generator.

        Returns:
            ``(actions, plan_states)``: actions of shape ``action_space.shape`` (or ``(n_envs, nu)``),
            float32, clipped to the action space.

        Raises:
            ValueError: naming ``observation`` (not real numbers: strings and complex values are refused, not
                coerced; NaN/inf; a wrong shape), ``state`` or ``episode_start`` (not booleans or 0/1, or a
                wrong length).
        """
        batch, batched = self._check_observation(observation)
        n = batch.shape[0]
        plans = self._resolve_plan_states(state, n)
        starts = self._check_episode_start(episode_start, n)
        actions = np.empty((n, self.planner.nu), dtype=np.float32)
        for i in range(n):
            if starts[i]:
                plans[i] = self.planner.reset(plans[i])
            if self.state_from_env is not None:  # the simulator's true state (MuJoCo)
                x0 = np.asarray(self.state_from_env(i), dtype=np.float64)
            else:
                x0 = np.asarray(self.state_from_observation(batch[i]), dtype=np.float64)
            if self.reference is not None:
                plans[i] = self.reference.prepare(torch.from_numpy(x0), plans[i], self.model, self.cost, self.planner)
            tic = time.perf_counter()
            action, plans[i] = self.planner.plan(torch.from_numpy(x0), plans[i])
            actions[i] = action.detach().cpu().numpy()
            if i == 0 and self._logger is not None:
                self._log_step(plans[0], time.perf_counter() - tic)
        if isinstance(self.action_space, spaces.Box):
            low = self.action_space.low.reshape(-1)
            high = self.action_space.high.reshape(-1)
            actions = np.clip(actions, low, high).astype(np.float32)
        self._plan_states = plans
        if not batched:
            shape = self.action_space.shape if isinstance(self.action_space, spaces.Box) else (self.planner.nu,)
            return actions[0].reshape(shape), tuple(plans)
        return actions, tuple(plans)

    def reset(self) -> None:
        """Forget every plan (the next ``predict`` starts fresh plans seeded with ``(config.seed + i) mod 2⁶⁴``;
        a seed from :meth:`set_random_seed` is forgotten too)."""
        self._plan_states = []
        self._random_seed = None

    # -- logging ---------------------------------------------------------------------------------------
    @property
    def logger(self) -> Any:
        """The Stable-Baselines3 logger the agent records its steps to (None: no logging; see
        :meth:`set_logger`)."""
        return self._logger

    def set_logger(self, logger: Any, dump_every_step: bool = True) -> None:
        """Record every step of env 0 to ``logger``, as SB3's ``BaseAlgorithm.set_logger``: a logger from
        ``stable_baselines3.common.logger.configure(folder, ["stdout", "csv", "tensorboard"])``, or None to stop.

        Each ``predict`` records ``plan/ms`` (the planning time of env 0) and the planner's scalar diagnostics
        as ``plan/<name>``: ``temperature`` and ``ess`` (λ and the effective sample size of the weights), and
        SOPPI's SVGD move sizes ``driving_step``, ``repulsive_step``, ``move``. With ``dump_every_step`` the agent
        then writes the row (``logger.dump(step)``, step = the number of logged steps); without, the caller adds
        its own values (the experiments app: the env's cost) and dumps. Reading the diagnostics synchronises
        with the device once per step, so it costs a little time; without a logger nothing is read.

        Raises:
            ValueError: naming ``logger`` when it has no ``record`` and ``dump`` (not an SB3 logger).
        """
        if logger is not None and not (callable(getattr(logger, "record", None))
                                       and callable(getattr(logger, "dump", None))):
            raise ValueError(f"logger must be an SB3 logger (stable_baselines3.common.logger.configure(...)) or "
                             f"None, got {logger!r}")
        self._logger, self._dump_every_step = logger, bool(dump_every_step)

    def _log_step(self, plan: PlanState, seconds: float) -> None:
        self._logger.record("plan/ms", seconds * 1e3)
        extras = getattr(plan.last, "extras", None) or {}
        for name, value in extras.items():
            if isinstance(value, torch.Tensor) and value.numel() == 1:
                self._logger.record(f"plan/{name}", float(value))
        if self._dump_every_step:
            self._logger.dump(self._logged_steps)
        self._logged_steps += 1

    # -- SB3's BaseAlgorithm lifecycle ----------------------------------------------------------------
    def get_env(self) -> Any:
        """The env the agent was built with (a Gymnasium env, vector env or SB3 VecEnv), or None (built from
        ``model=`` and ``cost=`` alone), as SB3's ``BaseAlgorithm.get_env``."""
        return self._env

    def set_random_seed(self, seed: int | None = None) -> None:
        """Re-seed the planner's random generator, as SB3's ``BaseAlgorithm.set_random_seed``: the agent's plans
        start afresh at the next ``predict`` (U = 0) with generators seeded ``(seed + i) mod 2⁶⁴`` for env i, and
        so do the fresh plans of a later batch size; :meth:`reset` returns to ``config.seed``. The planner's
        randomness is its own generator only, so no global seed (``random``, NumPy, torch) is touched.
        ``seed=None`` does nothing (as in SB3).

        Raises:
            ValueError: naming ``seed`` when it is not an integer in [−2⁶³, 2⁶⁴ − 1] (a torch generator seed).
        """
        if seed is None:
            return
        low, high = SEED_RANGE
        if not is_int(seed) or not low <= seed <= high:
            raise ValueError(f"seed must be an integer in [-2**63, 2**64 - 1] (a torch generator seed), got {seed!r}")
        self._random_seed = int(seed)
        self._plan_states = []

    def save(self, path: str | os.PathLike[str], include_plan_states: bool = False) -> Path:
        """Save the agent as one pickle-free ``.zip`` (``.zip`` is appended to a path without a suffix, as SB3
        does): every config field as resolved, the task's identity (env id, spaces, the model's and cost's
        qualified names, the gradient model, the reference setting) and, with ``include_plan_states=True``, the
        plans (nominal, carried tensors, generator state, step; not the last step's diagnostics), so that
        :meth:`load` continues them action for action. The file is written atomically (a temporary file,
        then a rename). See :mod:`soppi_gym.agents.saving` for the format.

        Returns:
            The path written.

        Raises:
            ValueError: when a config field is not a number, string, None or a tuple of them.
        """
        description: dict[str, Any] = {
            "format": saving.AGENT_FORMAT,
            "format_version": saving.FORMAT_VERSION,
            "agent_class": type(self).__name__,
            "planner_class": self.planner_class.__name__,
            "config_class": self.config_class.__name__,
            "config": saving.encode_config(self.config),
            "task": self._task_identity,
            "random_seed": self._random_seed,
            "plan_states": None,
        }
        tensors = None
        if include_plan_states:
            description["plan_states"], tensors = saving.encode_plan_states(self._plan_states)
        return saving.write_agent_file(saving.agent_path(path, reading=False), description, tensors)

    @classmethod
    def load(
        cls: type[_Agent],
        path: str | os.PathLike[str],
        env: Any = None,
        *,
        model: Dynamics | None = None,
        cost: Cost | Callable[..., Any] | None = None,
        terminal_cost: Callable[..., Any] | None = None,
        gradient_model: str | Dynamics | None = None,
        reference: Any = None,
        planner_kwargs: dict[str, Any] | None = None,
        trust_pickle: bool = False,
        nthread: int | None = None,
        device: str | None = None,
    ) -> _Agent:
        """The agent saved in ``path`` by :meth:`save`, planning for ``env``, as SB3's ``load(path, env=...)``.

        The saved config is used as it is (no task defaults are applied again) and the plan states, if saved,
        are restored, so the loaded agent's next actions are those the saved agent would have taken. Nothing in
        the file runs code (JSON and ``torch.load(weights_only=True)``). What cannot be saved is passed again:
        a model or cost of your own (``model=``, ``cost=``; a different qualified name than the saved one
        warns), a reference policy object (``reference=``), ``planner_kwargs``; a saved reference path is loaded
        again (a pickle-free export; an SB3 ``.zip`` only when passed again as ``reference=`` with
        ``trust_pickle=True``, which is never saved).

        Args:
            path: the file (``.zip`` is tried when ``path`` has no suffix and does not exist).
            env: the env to plan for; it must be the saved one's id and have its spaces (a vector env of it
                works, with one plan per sub-env). None only when the agent was saved with its own model and cost.
            model, cost, terminal_cost: the user's model and cost, required when the agent was saved with them.
            gradient_model: a gradient model object, required when the agent was saved with one (a saved name
                such as ``"finite_difference"`` is used again by itself).
            reference: a reference policy, required when the agent was saved with a policy object.
            planner_kwargs: the planner's extra keywords, required when the agent was saved with some.
            trust_pickle: load ``reference`` even if it is a pickled SB3 ``.zip`` (see the agent's argument). It
                applies only to a reference passed here: a reference path the file names is loaded without trust
                (a crafted file could name any file), so pass a pickled one again as ``reference=``.
            nthread: the MuJoCo rollout threads (default: the saved value).
            device: plan on another device than the saved config's (plan states then continue only where the
                generator's device type is the same).

        Raises:
            ValueError (:class:`~soppi_gym.agents.saving.SavedAgentError`): naming the file and what is wrong: it is
                missing or damaged, of a newer format version, saved by another planner class
                (``MPPIAgent.load`` of a ``SOPPIAgent``'s file), or it does not fit ``env`` (another env id,
                spaces, model or cost class) or lacks an object that must be passed again.
        """
        saved = saving.read_agent_file(path)
        data, where = saved.description, f"saved agent {str(saved.path)!r}"
        if data["planner_class"] != cls.planner_class.__name__ or data["config_class"] != cls.config_class.__name__:
            raise saving.SavedAgentError(
                f"{where} is a {data['agent_class']} ({data['planner_class']}, {data['config_class']}), not a "
                f"{cls.__name__} ({cls.planner_class.__name__}): load it with {data['agent_class']}.load"
            )
        overrides = {} if device is None else {"device": device}
        config = saving.decode_config(cls.config_class, data["config"], where, overrides)
        task = data["task"]
        required = cls._objects_to_pass_again(task, env=env, model=model, cost=cost, gradient_model=gradient_model,
                                              reference=reference, planner_kwargs=planner_kwargs)
        if required:
            raise saving.SavedAgentError(f"{where}: " + "; ".join(required))
        saved_reference = task.get("reference")
        trust_reference = trust_pickle and reference is not None  # a path the file names is never trusted
        if reference is None:
            if saved_reference == "none":
                reference = False
            elif isinstance(saved_reference, dict) and isinstance(saved_reference.get("path"), str):
                reference = saved_reference["path"]
        saved_gradient = task.get("gradient_model")
        if gradient_model is None and isinstance(saved_gradient, str):
            gradient_model = saved_gradient
        agent = cls(
            env,
            model=model,
            cost=cost,
            terminal_cost=terminal_cost,
            gradient_model=gradient_model,
            gradient_weights=task.get("gradient_weights"),
            nthread=nthread if nthread is not None else task.get("nthread"),
            reference=reference,
            reference_weight=task.get("reference_weight"),
            trust_pickle=trust_reference,
            config=config,
            observation_space=None if env is not None else saving.decode_space_or_none(
                task.get("observation_space"), "observation_space", where),
            action_space=None if env is not None else saving.decode_space_or_none(
                task.get("action_space"), "action_space", where),
            planner_kwargs=planner_kwargs,
        )
        errors, notes = saving.identity_problems(task, agent._task_identity)
        if errors:
            raise saving.SavedAgentError(f"{where} does not fit what it is loaded with: " + "; ".join(errors))
        for note in notes:
            warnings.warn(f"{where}: {note}", stacklevel=2)
        seed = data.get("random_seed")
        if seed is not None:
            agent.set_random_seed(seed)
        if data.get("plan_states") is not None:
            agent._plan_states = saving.decode_plan_states(data["plan_states"], saved.tensors, agent.planner, where)
        return agent

    @staticmethod
    def _objects_to_pass_again(task: dict[str, Any], **given: Any) -> list[str]:
        """What a saved agent's ``task`` identity needs passed to :meth:`load` again (objects are not saved)."""
        missing = []
        model, cost = task.get("model") or {}, task.get("cost") or {}
        if model.get("given") and given["model"] is None:
            missing.append(f"it was saved with its own model {model.get('name')!r}: pass model=")
        if cost.get("given") and given["cost"] is None:
            missing.append(f"it was saved with its own cost {cost.get('name')!r}: pass cost= (and terminal_cost=)")
        if given["env"] is None and task.get("env_id") is not None and not (model.get("given") and cost.get("given")):
            name = task["env_id"]
            missing.append(f"it was saved for the env {name!r}: pass env= (e.g. gym.make({name!r}))")
        gradient = task.get("gradient_model")
        if isinstance(gradient, dict) and given["gradient_model"] is None:
            missing.append(f"it was saved with the gradient model object {gradient.get('object')!r}: pass "
                           "gradient_model=")
        reference = task.get("reference")
        if isinstance(reference, dict) and "object" in reference and given["reference"] is None:
            missing.append(f"it was saved with the reference policy {reference['object']!r}: pass reference=")
        saved_kwargs = task.get("planner_kwargs") or {}
        if saved_kwargs and not given["planner_kwargs"]:
            missing.append(f"it was saved with planner_kwargs {sorted(saved_kwargs)}: pass planner_kwargs=")
        return missing

    @property
    def last_diagnostics(self) -> PlanDiagnostics | None:
        """Samples, noise, costs, weights and plan of the last step of env 0 (None before any)."""
        return self._plan_states[0].last if self._plan_states else None

    # -- input checks ------------------------------------------------------------------------------
    def _check_observation(self, observation: Any) -> tuple[np.ndarray, bool]:
        if isinstance(observation, tuple) and len(observation) == 2 and isinstance(observation[1], dict):
            raise ValueError(
                "observation is a tuple (observation, info): you passed the whole result of Gymnasium's "
                "env.reset(). Unpack it first: `obs, info = env.reset()` then `agent.predict(obs)`"
            )
        if isinstance(observation, dict):
            raise ValueError("observation must be an array; dict observations are not supported")
        obs = real_array(observation, "observation")  # strings and complex values are refused, not coerced
        shape = self.observation_space.shape if self.observation_space is not None else (self.planner.nx,)
        if obs.shape == tuple(shape):
            batched, obs = False, obs[None]
        elif obs.ndim == len(shape) + 1 and obs.shape[1:] == tuple(shape):
            batched = True
        else:
            raise ValueError(
                f"observation must have shape {tuple(shape)} or (n_envs, *{tuple(shape)}), got {obs.shape}"
            )
        if not np.all(np.isfinite(obs)):
            raise ValueError("observation contains NaN or inf values; expected finite numbers")
        return obs, batched

    def _resolve_plan_states(self, state: Sequence[PlanState] | None, n: int) -> list[PlanState]:
        if state is not None:
            if isinstance(state, (PlanState, str, bytes, dict)) or not isinstance(state, Sequence):
                raise ValueError(
                    f"state must be the tuple of plan states returned by predict ({n} PlanState objects) or None, "
                    f"got {type(state).__name__}"
                )
            if len(state) != n:
                raise ValueError(
                    f"state must be the plan states returned by predict ({n} PlanState objects, one per "
                    f"observation) or None, got {len(state)}"
                )
            # a state from elsewhere (another planner, horizon, dtype, or NaN) is refused here, before the reset
            # and the reference touch it; planner.plan checks again (its own entry point)
            return [check_plan_state(p, self.planner, f"state[{i}]") for i, p in enumerate(state)]
        if len(self._plan_states) != n:
            base = self.config.seed if self._random_seed is None else self._random_seed  # (set_random_seed)
            seeds = [(base + i) % 2**64 for i in range(n)]  # a torch seed has 64 bits
            self._plan_states = [self.planner.initial_state(seed) for seed in seeds]
        return list(self._plan_states)

    @staticmethod
    def _check_episode_start(episode_start: Any, n: int) -> np.ndarray:
        if episode_start is None:
            return np.zeros(n, dtype=bool)
        starts = real_array(episode_start, "episode_start").reshape(-1)
        if starts.shape != (n,):
            raise ValueError(f"episode_start must have shape ({n},) like the observation batch, got {starts.shape}")
        if not np.all((starts == 0) | (starts == 1)):
            raise ValueError(f"episode_start must hold booleans (or 0/1), got {np.asarray(episode_start)!r}")
        return starts.astype(bool)
