"""``python -m soppi_gym.train_dynamics env=… num_steps=…``: learn the one-step model SOPPI takes its
gradients from where the simulator is not differentiable (``gradient_model=learned``).

Records transitions of the planning state (the simulator state ``x = [qpos, qvel, act]``, or the env's own
``planning_state()``, e.g. the pushing task's block pose) with random actions and/or a saved SB3 policy
with noise (``policy=``: a pickle-free export folder, or SB3's pickled ``.zip`` only with ``trust_pickle=true``),
in ``workers`` processes in parallel; trains a
:class:`~soppi_gym.models.learned.RecurrentDynamicsModel`; and writes ``dynamics.pt`` (loads with
``torch.load(weights_only=True)``) and ``train_result.json`` (the config, the held-out one-step errors of the
model and of the zero-change baseline, seconds) into the run folder ``logs/train_dynamics/<env>_<seed>/``
(or ``out=``).
"""

from __future__ import annotations

import logging
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from soppi_gym.agents.sb3 import SB3Agent
from soppi_gym.experiments.app import make_env
from soppi_gym.experiments.collect import collect_transitions
from soppi_gym.experiments.results import write_json_atomic
from soppi_gym.models.learned import RecurrentDynamicsModel, Transitions, one_step_errors, split_episodes, train_model

__all__ = ["main", "train"]

log = logging.getLogger(__name__)


def _policy(path: str, noise: float, trust_pickle: bool = False) -> Any:
    """The data-collection policy: ``path``'s deterministic action plus Gaussian noise of std ``noise`` (in
    units of half the action range), clipped to the action space."""
    agent = SB3Agent.load(path, trust_pickle=trust_pickle)

    def act(observation: Any, rng: Any) -> Any:
        action, _ = agent.predict(observation, deterministic=True)
        low, high = agent.action_space.low, agent.action_space.high
        return (action + noise * (high - low) / 2 * rng.standard_normal(action.shape)).clip(low, high)

    return act


def _collect(env_config: dict[str, Any], num_steps: int, policy: str, policy_noise: float, seed: int,
             action_smoothing: float, progress: bool, trust_pickle: bool = False) -> Any:
    """One worker's share of the data (a separate process when ``workers > 1``)."""
    torch.set_num_threads(1)
    env = make_env(env_config)
    act = None if policy == "random" else _policy(policy, policy_noise, trust_pickle)
    try:
        return collect_transitions(env, num_steps, policy=act, seed=seed, action_smoothing=action_smoothing,
                                   progress=progress)
    finally:
        env.close()


def _collect_all(config: dict[str, Any], num_steps: int, policy: str, seed: int, progress: bool) -> Any:
    """``num_steps`` transitions, split over ``config["workers"]`` processes (worker ``i`` seeds its episodes
    from ``seed + 10000·i``, so the workers' episodes differ); one worker collects in this process."""
    workers = min(config["workers"], num_steps)
    trust = config["trust_pickle"]
    if workers == 1:
        return _collect(config["env"], num_steps, policy, config["policy_noise"], seed, config["action_smoothing"],
                        progress, trust)
    shares = [num_steps // workers + (1 if i < num_steps % workers else 0) for i in range(workers)]
    with ProcessPoolExecutor(workers) as pool:
        futures = [pool.submit(_collect, config["env"], share, policy, config["policy_noise"], seed + 10_000 * i,
                               config["action_smoothing"], progress and i == 0, trust)
                   for i, share in enumerate(shares)]
        parts = [future.result() for future in futures]
    return Transitions([s for part in parts for s in part.states], [a for part in parts for a in part.actions])


def train(cfg: Any, output_dir: str | Path) -> dict[str, Any]:
    """Collect, train, evaluate and save as ``cfg`` says (see the module docstring); returns the summary.

    Raises:
        UntrustedFileError: (a ``ValueError``) when ``policy`` is SB3's pickled ``.zip`` and ``trust_pickle`` is
            not true — before any data is collected.
    """
    config = OmegaConf.to_container(cfg, resolve=True) if OmegaConf.is_config(cfg) else dict(cfg)
    config.setdefault("trust_pickle", False)
    if not isinstance(config["trust_pickle"], bool):
        raise ValueError(f"trust_pickle must be true or false, got {config['trust_pickle']!r}")
    if config["policy"] != "random":
        _policy(config["policy"], config["policy_noise"], config["trust_pickle"])  # fails here, not in a worker
    for key in ("num_steps", "epochs", "batch_size", "history", "hidden_size"):
        if not isinstance(config[key], int) or config[key] <= 0:
            raise ValueError(f"{key} must be a positive integer, got {config[key]!r}")
    if not isinstance(config["random_steps"], int) or config["random_steps"] < 0:
        raise ValueError(f"random_steps must be an integer >= 0, got {config['random_steps']!r}")
    output_dir = Path(output_dir)
    out = Path(config["out"]) if config.get("out") else output_dir / "dynamics.pt"
    config.setdefault("workers", 1)
    if not isinstance(config["workers"], int) or config["workers"] < 1:
        raise ValueError(f"workers must be a positive integer, got {config['workers']!r}")
    env = make_env(config["env"])
    progress = bool(config.get("progress", True))
    started = time.time()
    data = _collect_all(config, config["num_steps"], config["policy"], config["seed"], progress)
    if config["random_steps"]:
        extra = _collect_all(config, config["random_steps"], "random", config["seed"] + 1_000_000, progress)
        data = Transitions(data.states + extra.states, data.actions + extra.actions)
    train_data, held_out = split_episodes(data, config["held_out"])
    collect_seconds = time.time() - started
    nx, nu = data.states[0].shape[1], data.actions[0].shape[1]
    model = RecurrentDynamicsModel(nx, nu, config["hidden_size"], config["num_layers"], config["history"],
                                   config["cell"], env_id=env.spec.id if env.spec else None)
    losses = train_model(model, train_data, epochs=config["epochs"], batch_size=config["batch_size"],
                         learning_rate=config["learning_rate"], seed=config["seed"], progress=progress,
                         log=log.info)
    errors = one_step_errors(model, held_out)
    summary = {"config": config, "weights": str(out), "num_transitions": data.num_steps,
               "held_out": errors, "train_losses": losses, "collect_seconds": collect_seconds,
               "train_seconds": time.time() - started - collect_seconds}
    model.save(out, extra={k: v for k, v in errors.items()})
    write_json_atomic(output_dir / "train_result.json", summary)
    env.close()
    return summary


@hydra.main(version_base="1.3", config_path="hydra_configs", config_name="train_dynamics")
def main(cfg: DictConfig) -> None:
    """Hydra entry point."""
    summary = train(cfg, HydraConfig.get().runtime.output_dir)
    errors = summary["held_out"]
    print(f"saved {summary['weights']}: held-out one-step MSE {errors['model_mse']:.4g} "
          f"(zero-change baseline {errors['zero_change_mse']:.4g}; per-dim units of std(Δx)), "
          f"{summary['num_transitions']} transitions, {summary['train_seconds']:.0f} s of training")


if __name__ == "__main__":
    main()
