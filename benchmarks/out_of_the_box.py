"""Planners out of the box on stock Gymnasium MuJoCo envs (issue 19): choose and check the library defaults.

"Out of the box" is ``MPPIAgent(gym.make(env_id), cost=cost)`` with nothing else set: K = 256, H = 32, σ =
``DEFAULT_SIGMA_FRACTION`` × each action dim's half-range, and an adaptive λ whose weights' effective sample
size is ``DEFAULT_TARGET_ESS`` · K. The costs are the examples' (``examples/own_env_costs.py``), for envs
the library ships no cost for. Phases (each resumable: one JSON per (env, planner, setting, seed) run
under ``--out``, written atomically and skipped when present with the same effective settings):

* ``sweep``: MPPI on the tuning seeds (100, 101, …): σ fractions at a fixed target ESS, then target ESS
  values at the chosen fraction; writes ``choice.json`` (the two constants and the table).
* ``grid``: the "tuned" reference when the tuning helper's ``tuned.json`` is not available: MPPI with a
  fixed σ fraction × fixed λ grid on the tuning seeds (λ in multiples of the adaptive λ the defaults chose
  there); writes ``grid_best.json``.
* ``eval``: MPPI and SOPPI (finite-difference gradients), default vs tuned, on the paired evaluation
  seeds 0 … n−1.
* ``cartpole``: ``MPPIAgent(gym.make("soppi_gym/CartPoleSwingUp-v0"), target_ess=E)`` (adaptive λ, the
  task's tuned K, H, σ) vs the task's tuned fixed λ = 10, paired seeds, metric ``mse_theta``.
* ``report``: ``results/out_of_the_box/README.md`` from the records.

Example (from the repository root)::

    nice -n 5 .venv/bin/python benchmarks/out_of_the_box.py sweep
    nice -n 5 .venv/bin/python benchmarks/out_of_the_box.py grid
    nice -n 5 .venv/bin/python benchmarks/out_of_the_box.py eval --seeds 6 --soppi-seeds 3
    nice -n 5 .venv/bin/python benchmarks/out_of_the_box.py cartpole --seeds 10
    .venv/bin/python benchmarks/out_of_the_box.py report
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # ``examples`` is a folder of the repository, not of the package
    sys.path.insert(0, str(ROOT))

OUT = ROOT / "results" / "out_of_the_box"
STEPS = {"reacher": 50, "half_cheetah": 80, "inverted_double_pendulum": 80}
"""Env steps per episode: Reacher's whole episode (its TimeLimit is 50 steps, 1 s); 80 steps (4 s) for the
others, so that an MPPI episode takes ≲ 25 s on one thread of this CPU."""
FRACTIONS = (0.1, 0.2, 0.3, 0.5)
ESS_VALUES = (0.02, 0.05, 0.1, 0.2)
SWEEP_ESS = 0.1
"""The target ESS the σ-fraction sweep holds fixed (then the ESS sweep runs at the chosen fraction)."""
GRID_FRACTIONS = (0.1, 0.2, 0.3, 0.5)
GRID_LAMBDA_MULTIPLIERS = (0.3, 1.0, 3.0)
"""The fixed-λ grid: multiples of the median adaptive λ the chosen defaults used on the tuning seeds."""
TUNING_SEEDS = (100, 101)
WITHIN = 0.25
"""Defaults count as fine when they are within 25 % of tuned (on the headline metric)."""


# -- helpers ----------------------------------------------------------------------------------------
def write_json(path: Path, data: Any) -> None:
    """Write ``data`` as JSON to ``path`` atomically (a temporary file in the same folder, then renamed)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(data, f, indent=1, sort_keys=True)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def read_json(path: Path) -> Any:
    """The JSON in ``path``, or None when it is missing or unreadable."""
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None


def git_commit() -> str:
    """The repository's HEAD commit (and ``+dirty`` when soppi_gym/ has uncommitted changes)."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "soppi_gym"], cwd=ROOT, capture_output=True,
                               text=True, check=True).stdout.strip()
        return head + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def new_api() -> bool:
    """Whether the library has the issue-19 config fields (``sigma_fraction``; ``temperature=None`` adaptive)."""
    from soppi_gym.core.types import PlannerConfig

    return "sigma_fraction" in {f.name for f in dataclasses.fields(PlannerConfig)}


def library_defaults() -> tuple[float | None, float | None]:
    """``(DEFAULT_SIGMA_FRACTION, DEFAULT_TARGET_ESS)`` of the library, or Nones before the change."""
    from soppi_gym.core import types

    return getattr(types, "DEFAULT_SIGMA_FRACTION", None), getattr(types, "DEFAULT_TARGET_ESS", None)


def half_range(env: Any) -> np.ndarray:
    """Each action dim's half-range ``(high − low) / 2`` of the env's Box action space."""
    return (env.action_space.high.astype(np.float64) - env.action_space.low.astype(np.float64)) / 2


def adaptive_kwargs(env: Any, fraction: float, ess: float) -> dict[str, Any]:
    """Agent keywords for σ = fraction × half-range and an adaptive λ at target ESS ``ess`` (either API)."""
    if new_api():
        return {"sigma_fraction": fraction, "target_ess": ess}
    return {"noise_sigma": tuple(float(s) for s in fraction * half_range(env)), "temperature": 1.0, "target_ess": ess}


def fixed_kwargs(env: Any, fraction: float, temperature: float) -> dict[str, Any]:
    """Agent keywords for σ = fraction × half-range and a fixed λ (either API)."""
    if new_api():
        return {"sigma_fraction": fraction, "temperature": temperature}
    return {"noise_sigma": tuple(float(s) for s in fraction * half_range(env)), "temperature": temperature}


def default_kwargs(env: Any, fraction: float, ess: float) -> tuple[dict[str, Any], str]:
    """The keywords of the out-of-the-box agent: none when the library's defaults are the chosen values
    (``"library"``), else the chosen values spelled out (``"emulated"``)."""
    lib_fraction, lib_ess = library_defaults()
    if new_api() and lib_fraction == fraction and lib_ess == ess:
        return {}, "library"
    return adaptive_kwargs(env, fraction, ess), "emulated"


def effective(agent: Any) -> dict[str, Any]:
    """What the agent's planner runs with: K, H, σ per dim, and λ (fixed) or the target ESS (adaptive)."""
    cfg = agent.config
    sigma = [round(float(s), 10) for s in agent.planner.sigma.reshape(-1).tolist()]
    ess = getattr(cfg, "target_ess", None)
    fixed = cfg.temperature is not None and ess is None
    if not fixed and ess is None:  # the new API's adaptive default
        ess = float(getattr(cfg, "ess_fraction", 0.1))
    return {"num_samples": cfg.num_samples, "horizon": cfg.horizon, "sigma": sigma,
            "temperature": float(cfg.temperature) if fixed else None, "target_ess": None if fixed else float(ess)}


def make_agent(planner: str, env: Any, kwargs: dict[str, Any], seed: int, nthread: int, cost: Any = None) -> Any:
    """An MPPI or SOPPI agent for ``env`` with ``kwargs`` (SOPPI takes finite-difference gradients)."""
    from soppi_gym import MPPIAgent, SOPPIAgent

    extra: dict[str, Any] = {"seed": seed}
    if cost is not None:
        extra["cost"] = cost
        extra["nthread"] = nthread
    if planner == "soppi":
        return SOPPIAgent(env, gradient_model="finite_difference", **extra, **kwargs)
    return MPPIAgent(env, **extra, **kwargs)


def mujoco_state(env: Any) -> np.ndarray:
    """``[qpos, qvel]`` of the env's simulator."""
    data = env.unwrapped.data
    return np.concatenate([data.qpos, data.qvel]).astype(np.float64)


def run_path(out: Path, env_key: str, planner: str, setting: str, seed: int) -> Path:
    """Where the record of one run lives."""
    return out / "runs" / env_key / planner / setting / f"seed{seed}.json"


def run_episode(out: Path, env_key: str, planner: str, setting: str, seed: int, kwargs: dict[str, Any],
                nthread: int, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run (or load) one episode of a stock MuJoCo env with the example cost, and return its record."""
    import gymnasium as gym
    import torch

    from examples.own_env_costs import ENV_COSTS

    spec = ENV_COSTS[env_key]
    path = run_path(out, env_key, planner, setting, seed)
    env = gym.make(spec.env_id)
    agent = make_agent(planner, env, kwargs, seed, nthread, cost=spec.cost)
    eff = effective(agent)
    old = read_json(path)
    if old is not None and old.get("effective") == eff and old.get("steps") == STEPS[env_key]:
        env.close()
        return old
    torch.set_num_threads(1)
    obs, _ = env.reset(seed=seed)
    states, rewards, times, lambdas, esses = [mujoco_state(env)], [], [], [], []
    terminated = False
    for _ in range(STEPS[env_key]):
        start = time.perf_counter()
        action, _ = agent.predict(obs)
        times.append(time.perf_counter() - start)
        extras = agent.last_diagnostics.extras
        if "temperature" in extras:
            lambdas.append(float(extras["temperature"]))
        if "ess" in extras:
            esses.append(float(extras["ess"]) / agent.config.num_samples)
        obs, reward, terminated, truncated, _ = env.step(action)
        states.append(mujoco_state(env))
        rewards.append(float(reward))
        if terminated or truncated:
            break
    env.close()
    metrics = spec.metric(np.array(states), np.array(rewards), terminated)
    record = {
        "env": env_key, "env_id": spec.env_id, "planner": planner, "setting": setting, "seed": seed,
        "steps": STEPS[env_key], "steps_run": len(rewards), "terminated": bool(terminated),
        "kwargs": {k: list(v) if isinstance(v, tuple) else v for k, v in kwargs.items()}, "effective": eff,
        "metrics": metrics, "primary": spec.primary, "higher_is_better": spec.higher_is_better,
        "ms_per_step": 1000 * float(np.mean(times)), "ms_per_step_median": 1000 * float(np.median(times)),
        "lambda_median": float(np.median(lambdas)) if lambdas else None,
        "ess_fraction_mean": float(np.mean(esses)) if esses else None,
        "nthread": nthread, "commit": git_commit(), **(extra or {}),
    }
    write_json(path, record)
    return record


def progress(items: list[Any], desc: str) -> Iterable[Any]:
    """``items`` with a tqdm bar (on stderr)."""
    from tqdm import tqdm

    return tqdm(items, desc=desc, dynamic_ncols=True)


def primary(record: dict[str, Any]) -> float:
    """The record's headline metric."""
    return float(record["metrics"][record["primary"]])


def label(value: float) -> str:
    """A compact number for a setting's folder name."""
    return f"{value:g}"


# -- sweep ------------------------------------------------------------------------------------------
def normalised_scores(table: dict[str, dict[str, float]], candidates: list[str]) -> dict[str, float]:
    """Per env, each candidate's mean headline metric min-max scaled to [0, 1] (1: the env's best
    candidate, in the metric's direction), averaged over the envs."""
    from examples.own_env_costs import ENV_COSTS

    scores = {c: 0.0 for c in candidates}
    for env_key, row in table.items():
        values = np.array([row[c] for c in candidates])
        if not ENV_COSTS[env_key].higher_is_better:
            values = -values
        span = values.max() - values.min()
        for c, v in zip(candidates, values, strict=True):
            scores[c] += (v - values.min()) / span if span > 0 else 1.0
    return {c: s / len(table) for c, s in scores.items()}


def sweep(args: argparse.Namespace) -> dict[str, Any]:
    """The σ-fraction sweep (at ``SWEEP_ESS``), then the target-ESS sweep at the chosen fraction (MPPI)."""
    import gymnasium as gym

    from examples.own_env_costs import ENV_COSTS

    out, seeds = Path(args.out), args.tune_seeds
    envs = {k: gym.make(ENV_COSTS[k].env_id) for k in args.envs}

    def stage(candidates: list[tuple[float, float]], name: str) -> dict[str, dict[str, float]]:
        jobs = [(e, f, s, seed) for f, s in candidates for seed in seeds for e in args.envs]
        table: dict[str, dict[str, float]] = {e: {} for e in args.envs}
        runs: dict[tuple[str, str], list[float]] = {}
        for e, f, s, seed in progress(jobs, name):
            record = run_episode(out, e, "mppi", f"adaptive_f{label(f)}_e{label(s)}", seed,
                                 adaptive_kwargs(envs[e], f, s), args.nthread, {"phase": "sweep"})
            runs.setdefault((e, f"{f:g}/{s:g}"), []).append(primary(record))
        for (e, c), values in runs.items():
            table[e][c] = float(np.mean(values))
        return table

    fraction_candidates = [(f, SWEEP_ESS) for f in FRACTIONS]
    table1 = stage(fraction_candidates, "sweep σ fraction")
    names1 = [f"{f:g}/{s:g}" for f, s in fraction_candidates]
    scores1 = normalised_scores(table1, names1)
    fraction = args.fraction if args.fraction is not None else FRACTIONS[int(np.argmax([scores1[c] for c in names1]))]
    ess_candidates = [(fraction, s) for s in ESS_VALUES]
    table2 = stage(ess_candidates, "sweep target ESS")
    names2 = [f"{f:g}/{s:g}" for f, s in ess_candidates]
    scores2 = normalised_scores(table2, names2)
    ess = args.ess if args.ess is not None else ESS_VALUES[int(np.argmax([scores2[c] for c in names2]))]
    choice = {"sigma_fraction": fraction, "target_ess": ess, "sweep_ess": SWEEP_ESS, "seeds": list(seeds),
              "steps": STEPS, "fraction_table": table1, "fraction_scores": scores1, "ess_table": table2,
              "ess_scores": scores2, "commit": git_commit()}
    write_json(out / "choice.json", choice)
    print(json.dumps({"sigma_fraction": fraction, "target_ess": ess, "fraction_scores": scores1,
                      "ess_scores": scores2}, indent=1))
    return choice


def check(args: argparse.Namespace) -> None:
    """Extra (σ fraction, target ESS) candidates on the tuning seeds after the choice (``--candidates 0.3/0.02``),
    MPPI; reported beside the sweep's, not part of its choice."""
    import gymnasium as gym

    from examples.own_env_costs import ENV_COSTS

    out = Path(args.out)
    candidates = [tuple(float(v) for v in c.split("/")) for c in args.candidates]
    jobs = [(e, f, s, seed) for f, s in candidates for seed in args.tune_seeds for e in args.envs]
    for e, f, s, seed in progress(jobs, "check"):
        env = gym.make(ENV_COSTS[e].env_id)
        run_episode(out, e, "mppi", f"adaptive_f{label(f)}_e{label(s)}", seed, adaptive_kwargs(env, f, s),
                    args.nthread, {"phase": "check"})
        env.close()


def chosen(args: argparse.Namespace) -> tuple[float, float]:
    """The chosen (σ fraction, target ESS): the command line's, else ``choice.json``'s, else the library's."""
    choice = read_json(Path(args.out) / "choice.json") or {}
    lib_fraction, lib_ess = library_defaults()
    fraction = args.fraction if args.fraction is not None else choice.get("sigma_fraction", lib_fraction or 0.3)
    ess = args.ess if args.ess is not None else choice.get("target_ess", lib_ess or 0.1)
    return float(fraction), float(ess)


# -- grid (the tuned reference) ----------------------------------------------------------------------
def grid(args: argparse.Namespace) -> dict[str, Any]:
    """Fixed σ fraction × fixed λ on the tuning seeds (MPPI); the best per env by the mean headline metric."""
    import gymnasium as gym

    from examples.own_env_costs import ENV_COSTS

    out, seeds = Path(args.out), args.tune_seeds
    fraction, ess = chosen(args)
    best: dict[str, Any] = {}
    for e in args.envs:
        env = gym.make(ENV_COSTS[e].env_id)
        # the λ scale: the median adaptive λ of the chosen defaults on the tuning seeds (runs shared with the sweep)
        lambdas = [run_episode(out, e, "mppi", f"adaptive_f{label(fraction)}_e{label(ess)}", seed,
                               adaptive_kwargs(env, fraction, ess), args.nthread, {"phase": "sweep"})["lambda_median"]
                   for seed in seeds]
        scale = float(np.median(lambdas))
        trials = [(f, float(f"{m * scale:.3g}")) for f in GRID_FRACTIONS for m in GRID_LAMBDA_MULTIPLIERS]
        results: dict[str, list[float]] = {}
        for f, lam, s in progress([(f, lam, s) for f, lam in trials for s in seeds], f"grid {e}"):
            record = run_episode(out, e, "mppi", f"fixed_f{label(f)}_l{label(lam)}", s, fixed_kwargs(env, f, lam),
                                 args.nthread, {"phase": "grid"})
            results.setdefault(f"{f:g}/{lam:g}", []).append(primary(record))
        means = {k: float(np.mean(v)) for k, v in results.items()}
        sign = 1 if ENV_COSTS[e].higher_is_better else -1
        key = max(means, key=lambda k: sign * means[k])
        f, lam = (float(v) for v in key.split("/"))
        best[e] = {"sigma_fraction": f, "temperature": lam, "lambda_scale": scale, "means": means,
                   "trials": len(trials), "seeds": list(seeds), "steps": STEPS[e]}
        env.close()
    write_json(out / "grid_best.json", best)
    print(json.dumps({e: {k: v for k, v in b.items() if k != "means"} for e, b in best.items()}, indent=1))
    return best


def load_tuned(args: argparse.Namespace) -> tuple[dict[str, dict[str, Any]], str]:
    """The tuned (σ fraction, fixed λ) per ``"planner:env"``: from ``--tuned`` files (the tuning helper's
    ``tuned.json``, one per env, optionally per planner: ``--tuned reacher=tune/mppi/reacher/tuned.json
    soppi:reacher=tune/soppi/reacher/tuned.json``; an entry without a planner serves both unless one names
    it; setting ``tuned_helper``), else the grid's best (``grid_best.json``, MPPI's for both; setting
    ``tuned``)."""
    tuned: dict[str, dict[str, Any]] = {}
    if args.tuned:
        for item in args.tuned:
            target, _, path = item.partition("=")
            planner, _, env_key = target.rpartition(":")
            data = read_json(Path(path))
            if data is None or env_key not in STEPS or planner not in ("", "mppi", "soppi"):
                raise SystemExit(f"--tuned {item}: expected [PLANNER:]ENV=PATH with ENV in {list(STEPS)}, PLANNER "
                                 "mppi or soppi, and a readable PATH")
            params = data.get("values") or (data.get("best") or {}).get("params") or data
            flat = {k.split(".")[-1]: v for k, v in params.items()}
            value = {"sigma_fraction": float(flat["sigma_fraction"]), "temperature": float(flat["temperature"]),
                     "file": path, "budget": data.get("budget"), "objective": data.get("objective"),
                     "tuned_with": data.get("planner", planner or "mppi")}
            for name in [planner] if planner else ["mppi", "soppi"]:
                if planner or f"{name}:{env_key}" not in tuned:
                    tuned[f"{name}:{env_key}"] = value
        return tuned, "tuned_helper"
    grid_best = read_json(Path(args.out) / "grid_best.json") or {}
    for env_key, values in grid_best.items():
        for name in ("mppi", "soppi"):  # tuned once, with MPPI
            tuned[f"{name}:{env_key}"] = {"sigma_fraction": values["sigma_fraction"],
                                          "temperature": values["temperature"], "tuned_with": "mppi"}
    return tuned, "tuned"


# -- evaluation -------------------------------------------------------------------------------------
def evaluate(args: argparse.Namespace) -> None:
    """Default vs tuned, MPPI then SOPPI, on the paired evaluation seeds."""
    import gymnasium as gym

    from examples.own_env_costs import ENV_COSTS

    out = Path(args.out)
    fraction, ess = chosen(args)
    tuned, source = load_tuned(args)
    planners = [("mppi", args.seeds), ("soppi", args.soppi_seeds)]
    for planner, n in [p for p in planners if p[0] in args.planners]:
        jobs = [(e, s, seed) for seed in range(n) for e in args.envs for s in ("default", source)
                if s == "default" or f"{planner}:{e}" in tuned]
        for e, setting, seed in progress(jobs, f"eval {planner}"):
            env = gym.make(ENV_COSTS[e].env_id)
            if setting == "default":
                kwargs, mode = default_kwargs(env, fraction, ess)
                extra = {"phase": "eval", "defaults": mode}
            else:
                values = tuned[f"{planner}:{e}"]
                kwargs = fixed_kwargs(env, values["sigma_fraction"], values["temperature"])
                extra = {"phase": "eval", "tuned_source": source, "tuned": values}
            env.close()
            run_episode(out, e, planner, setting, seed, kwargs, args.nthread, extra)


# -- cart-pole --------------------------------------------------------------------------------------
def cartpole_episode(out: Path, setting: str, seed: int, ess: float) -> dict[str, Any]:
    """One cart-pole swing-up episode (500 steps, the task's tuned K, H, σ), λ fixed (10) or adaptive."""
    import gymnasium as gym
    import torch

    import soppi_gym  # noqa: F401  (registers the envs)
    from soppi_gym import MPPIAgent
    from soppi_gym.experiments.metrics import cartpole_metrics

    path = out / "runs" / "cartpole" / "mppi" / setting / f"seed{seed}.json"
    env = gym.make("soppi_gym/CartPoleSwingUp-v0")
    if setting == "adaptive":
        try:
            agent = MPPIAgent(env, target_ess=ess, seed=seed)
        except ValueError:  # a config refusing a fixed λ with target_ess: ask for the adaptive λ explicitly
            agent = MPPIAgent(env, target_ess=ess, temperature=None, seed=seed)
    else:
        agent = MPPIAgent(env, seed=seed)
    eff = effective(agent)
    old = read_json(path)
    if old is not None and old.get("effective") == eff:
        return old
    torch.set_num_threads(1)
    obs, _ = env.reset(seed=seed)
    states, times, lambdas, total = [np.array(env.unwrapped.state, dtype=np.float64)], [], [], 0.0
    while True:
        start = time.perf_counter()
        action, _ = agent.predict(obs)
        times.append(time.perf_counter() - start)
        lambdas.append(float(agent.last_diagnostics.extras.get("temperature", float("nan"))))
        obs, reward, terminated, truncated, _ = env.step(action)
        states.append(np.array(env.unwrapped.state, dtype=np.float64))
        total += float(reward)
        if terminated or truncated:
            break
    metrics = cartpole_metrics(np.array(states), float(env.unwrapped.params.dt))
    record = {"env": "cartpole", "planner": "mppi", "setting": setting, "seed": seed, "effective": eff,
              "metrics": {"mse_theta": metrics["mse_theta"], "mse_x": metrics["mse_x"], "return": total},
              "primary": "mse_theta", "higher_is_better": False, "steps_run": len(times),
              "ms_per_step": 1000 * float(np.mean(times)), "lambda_median": float(np.nanmedian(lambdas)),
              "commit": git_commit()}
    write_json(path, record)
    return record


def cartpole(args: argparse.Namespace) -> None:
    """Adaptive λ (target ESS = the chosen value) vs the task's tuned λ = 10, paired seeds 0 … n−1."""
    _, ess = chosen(args)
    for setting, seed in progress([(s, i) for i in range(args.seeds) for s in ("fixed", "adaptive")], "cart-pole"):
        cartpole_episode(Path(args.out), setting, seed, ess)


# -- report -----------------------------------------------------------------------------------------
def load_runs(out: Path) -> list[dict[str, Any]]:
    """Every run record under ``out/runs``."""
    return [r for p in sorted((out / "runs").rglob("seed*.json")) if (r := read_json(p)) is not None]


def paired(a: dict[int, float], b: dict[int, float]) -> tuple[list[int], float | None]:
    """The seeds both have and the paired t-test's two-sided p-value (None below 2 pairs or no spread)."""
    from scipy import stats

    seeds = sorted(set(a) & set(b))
    if len(seeds) < 2:
        return seeds, None
    x, y = np.array([a[s] for s in seeds]), np.array([b[s] for s in seeds])
    if np.allclose(x - y, (x - y)[0]):
        return seeds, None
    return seeds, float(stats.ttest_rel(x, y).pvalue)


def fmt(values: Iterable[float], digits: int = 3) -> str:
    """``mean ± std`` (sample std) of ``values``."""
    v = np.array(list(values), dtype=np.float64)
    if v.size == 0:
        return "–"
    std = float(v.std(ddof=1)) if v.size > 1 else 0.0
    return f"{v.mean():.{digits}g} ± {std:.2g}"


def within(default: float, tuned: float, higher_is_better: bool) -> bool:
    """Whether the default's mean is within ``WITHIN`` of the tuned mean (or better)."""
    margin = WITHIN * abs(tuned)
    return default >= tuned - margin if higher_is_better else default <= tuned + margin


def comparison_rows(runs: list[dict[str, Any]], envs: list[str], tuned_label: str = "tuned",
                    metric: str | None = None) -> list[str]:
    """The default-vs-tuned table's rows (markdown), against the setting ``tuned_label``, on the headline
    metric or on ``metric`` (then higher is better, as for ``return``)."""
    rows = []
    for e in envs:
        for planner in ("mppi", "soppi"):
            by = {s: {r["seed"]: r for r in runs if r["env"] == e and r["planner"] == planner and r["setting"] == t}
                  for s, t in (("default", "default"), ("tuned", tuned_label))}
            if not by["default"] or not by["tuned"]:
                continue
            def value(r: dict[str, Any]) -> float:
                return primary(r) if metric is None else float(r["metrics"][metric])

            d = {s: value(r) for s, r in by["default"].items()}
            t = {s: value(r) for s, r in by["tuned"].items()}
            seeds, p = paired(d, t)
            some = next(iter(by["default"].values()))
            hib = some["higher_is_better"] if metric is None else True
            dm = float(np.mean([d[s] for s in seeds])) if seeds else float("nan")
            tm = float(np.mean([t[s] for s in seeds])) if seeds else float("nan")
            ratio = dm / tm if seeds and tm != 0 else float("nan")
            ok = within(dm, tm, hib) if seeds else None
            ms_d = fmt([r["ms_per_step"] for r in by["default"].values()], 3)
            ms_t = fmt([r["ms_per_step"] for r in by["tuned"].values()], 3)
            tuned_cfg = next(iter(by["tuned"].values()))["effective"] if by["tuned"] else None
            cfg = (f"σ={tuned_cfg['sigma'][0]:g}, λ={tuned_cfg['temperature']:g}" if tuned_cfg else "–")
            rows.append(
                f"| {e} | {planner.upper()} | {metric or some['primary']} ({'↑' if hib else '↓'}) | "
                f"{fmt(d[s] for s in seeds) if seeds else fmt(d.values())} | "
                f"{fmt(t[s] for s in seeds) if seeds else '–'} | {cfg} | "
                f"{ratio:.2f} | {'–' if p is None else f'{p:.2g}'} | {len(seeds)} | "
                f"{'–' if ok is None else ('yes' if ok else '**no**')} | {ms_d} | {ms_t} |"
            )
    return rows


def rows_header() -> list[str]:
    """The header lines of a default-vs-tuned table."""
    return ["| env | planner | metric | default | tuned | tuned σ, λ | default/tuned | paired t-test p | n |"
            " within 25 % | default ms/step | tuned ms/step |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]


def report(args: argparse.Namespace) -> None:
    """Write the results page from the records, ``choice.json`` and ``grid_best.json``."""
    out = Path(args.out)
    runs = load_runs(out)
    choice = read_json(out / "choice.json") or {}
    grid_best = read_json(out / "grid_best.json") or {}
    lines = [(out / "HEADER.md").read_text() if (out / "HEADER.md").is_file() else "# Planners out of the box\n"]
    if choice:
        lines += ["## The sweep for the two constants (MPPI, tuning seeds "
                  f"{', '.join(map(str, choice['seeds']))})", "",
                  f"Chosen: **DEFAULT_SIGMA_FRACTION = {choice['sigma_fraction']:g}**, "
                  f"**DEFAULT_TARGET_ESS = {choice['target_ess']:g}**. Rule (fixed in the script before the runs): "
                  "each stage takes the candidate with the highest score; first the σ fraction at a fixed target "
                  "ESS, then the target ESS at the chosen fraction (K = 256, H = 32).", ""]
        for title, table, scores in (
            (f"σ fraction at target ESS {choice['sweep_ess']:g}", choice["fraction_table"], choice["fraction_scores"]),
            (f"target ESS at σ fraction {choice['sigma_fraction']:g}", choice["ess_table"], choice["ess_scores"]),
        ):
            cands = list(scores)
            lines += [f"**{title}** (mean over the seeds of the headline metric; score: per env min-max scaled "
                      "to [0, 1] in the metric's direction, averaged over the envs):", "",
                      "| fraction/ESS | " + " | ".join(table) + " | score |",
                      "|---|" + "---|" * (len(table) + 1)]
            for c in cands:
                lines.append(f"| {c} | " + " | ".join(f"{table[e][c]:.4g}" for e in table) + f" | {scores[c]:.2f} |")
            lines.append("")
        checks = [r for r in runs if r.get("phase") == "check"]
        if checks:
            settings = sorted({r["setting"] for r in checks})
            lines += ["**Extra candidates checked after the choice** (`check` phase, same seeds; not part of the "
                      "choice; mean headline metric, with the chosen pair's sweep value for reference):", "",
                      "| setting | " + " | ".join(STEPS) + " |", "|---|" + "---|" * len(STEPS)]
            chosen_setting = f"adaptive_f{label(choice['sigma_fraction'])}_e{label(choice['target_ess'])}"
            for setting in [chosen_setting, *settings]:
                cells = []
                for e in STEPS:
                    vals = [primary(r) for r in runs if r["env"] == e and r["planner"] == "mppi"
                            and r["setting"] == setting and r["seed"] in choice["seeds"]]
                    cells.append(f"{np.mean(vals):.4g}" if vals else "–")
                lines.append(f"| {setting} | " + " | ".join(cells) + " |")
            lines.append("")
        sweep_runs = [r for r in runs if r.get("phase") == "sweep"]
        if sweep_runs:
            lines += ["Sweep runs' median adaptive λ and ms per step (MPPI, one thread):", "",
                      "| env | setting | median λ (per seed) | ms/step |", "|---|---|---|---|"]
            for r in sorted(sweep_runs, key=lambda r: (r["env"], r["setting"], r["seed"])):
                if r["seed"] == choice["seeds"][0]:
                    same = [x for x in sweep_runs if x["env"] == r["env"] and x["setting"] == r["setting"]]
                    lam = ", ".join(f"{x['lambda_median']:.3g}" for x in same)
                    lines.append(f"| {r['env']} | {r['setting']} | {lam} | {fmt(x['ms_per_step'] for x in same)} |")
            lines.append("")
    if grid_best:
        lines += ["## The tuned reference: an equal-budget grid on the tuning seeds (MPPI)", "",
                  "| env | trials (σ fraction × λ) | seeds | steps | λ scale (median adaptive λ) | best σ fraction |"
                  " best λ |", "|---|---|---|---|---|---|---|"]
        for e, b in grid_best.items():
            lines.append(f"| {e} | {b['trials']} | {len(b['seeds'])} | {b['steps']} | {b['lambda_scale']:.3g} | "
                         f"{b['sigma_fraction']:g} | {b['temperature']:g} |")
        lines += ["", "Grid means of the headline metric (σ fraction/λ):", ""]
        for e, b in grid_best.items():
            lines.append(f"- {e}: " + ", ".join(f"{k}: {v:.4g}" for k, v in b["means"].items()))
        lines.append("")
    for tuned_label, title in (("tuned", "the grid's best σ fraction and fixed λ"),
                               ("tuned_helper", "the tuning helper's tuned.json")):
        rows = comparison_rows([r for r in runs if r.get("phase") == "eval"], list(STEPS), tuned_label)
        if not rows:
            continue
        lines += [f"## Default vs tuned ({title}; evaluation seeds 0 … n−1, paired)", "",
                  "Headline metric per env; the tuned column's σ and λ were tuned with the planner named in "
                  "the records (`tuned.tuned_with`; the grid's: MPPI's for both planners). "
                  "default/tuned is the ratio of the means (for a negative return, above 1 is worse); within 25 %: "
                  "the default's mean is at most 25 % of |tuned| worse than tuned's (or better).", "",
                  "| env | planner | metric | default | tuned | tuned σ, λ | default/tuned | paired t-test p | n |"
                  " within 25 % | default ms/step | tuned ms/step |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|", *rows, ""]
        others = comparison_rows([r for r in runs if r.get("phase") == "eval"], ["reacher"], tuned_label, "return")
        if others:
            lines += ["The same on Reacher's `return` (the env's reward; the tuning helper's objective for every env, "
                      "where the headline is the final distance):", "", *rows_header(), *others, ""]
    alt = [r for r in runs if r.get("phase") == "check" and r["seed"] < 100 and r["planner"] == "mppi"]
    if alt:
        from examples.own_env_costs import ENV_COSTS

        lines += ["**An alternative default on the evaluation seeds** (MPPI; `check` phase with `--tune-seeds 0 … 9`): "
                  "the candidate against the chosen defaults and the grid-tuned values, paired by seed.", "",
                  "| env | candidate | metric | candidate | default | tuned (grid) | candidate/tuned | p vs default |"
                  " n | within 25 % of tuned |", "|---|---|---|---|---|---|---|---|---|---|"]
        for e in STEPS:
            for setting in sorted({r["setting"] for r in alt if r["env"] == e}):
                c = {r["seed"]: primary(r) for r in alt if r["env"] == e and r["setting"] == setting}
                d = {r["seed"]: primary(r) for r in runs if r.get("phase") == "eval" and r["env"] == e
                     and r["planner"] == "mppi" and r["setting"] == "default"}
                t = {r["seed"]: primary(r) for r in runs if r.get("phase") == "eval" and r["env"] == e
                     and r["planner"] == "mppi" and r["setting"] == "tuned"}
                seeds = sorted(set(c) & set(d) & set(t))
                if not seeds:
                    continue
                _, p = paired({s: c[s] for s in seeds}, {s: d[s] for s in seeds})
                hib = ENV_COSTS[e].higher_is_better
                cm, tm = float(np.mean([c[s] for s in seeds])), float(np.mean([t[s] for s in seeds]))
                lines.append(f"| {e} | {setting} | {ENV_COSTS[e].primary} | {fmt(c[s] for s in seeds)} | "
                             f"{fmt(d[s] for s in seeds)} | {fmt(t[s] for s in seeds)} | {cm / tm:.2f} | "
                             f"{'–' if p is None else f'{p:.2g}'} | {len(seeds)} | "
                             f"{'yes' if within(cm, tm, hib) else '**no**'} |")
        lines.append("")
    evals = [r for r in runs if r.get("phase") == "eval"]
    if evals:
        lines += ["All metrics of the evaluation runs (mean ± std over the seeds; ms/step: MPPI one thread):", "",
                  "| env | planner | setting | n | metrics | steps run | median λ |", "|---|---|---|---|---|---|---|"]
        for key in sorted({(r["env"], r["planner"], r["setting"]) for r in evals}):
            group = [r for r in evals if (r["env"], r["planner"], r["setting"]) == key]
            metrics = ", ".join(f"{m} {fmt(r['metrics'][m] for r in group)}" for m in group[0]["metrics"])
            lam = fmt(r["lambda_median"] for r in group) if group[0]["lambda_median"] is not None else "–"
            lines.append(f"| {key[0]} | {key[1].upper()} | {key[2]} | {len(group)} | {metrics} | "
                         f"{fmt(r['steps_run'] for r in group)} | {lam} |")
        lines.append("")
    if any(r.get("setting") == "default" for r in runs):
        modes = sorted({r.get("defaults", "") for r in runs if r.get("setting") == "default"})
        lines += [f"Default runs' keywords: {', '.join(modes)} (library: none given; emulated: the chosen "
                  "σ fraction and target ESS spelled out because the library's constants differed or were absent).",
                  ""]
    cp = [r for r in runs if r["env"] == "cartpole"]
    if cp:
        a = {r["seed"]: primary(r) for r in cp if r["setting"] == "adaptive"}
        f = {r["seed"]: primary(r) for r in cp if r["setting"] == "fixed"}
        seeds, p = paired(a, f)
        lines += ["## Cart-pole: adaptive λ vs the task's tuned λ = 10", "",
                  "| setting | MSE(θ) | λ (median per step, mean over seeds) | ms/step | n |", "|---|---|---|---|---|",
                  f"| fixed λ = 10 (task default) | {fmt(f[s] for s in seeds)} | 10 | "
                  f"{fmt(r['ms_per_step'] for r in cp if r['setting'] == 'fixed')} | {len(seeds)} |",
                  f"| adaptive, target_ess = {choice.get('target_ess', '?')} | {fmt(a[s] for s in seeds)} | "
                  f"{np.mean([r['lambda_median'] for r in cp if r['setting'] == 'adaptive']):.3g} | "
                  f"{fmt(r['ms_per_step'] for r in cp if r['setting'] == 'adaptive')} | {len(seeds)} |", "",
                  f"Paired t-test (adaptive − fixed, seeds 0 … {len(seeds) - 1}): p = "
                  f"{'–' if p is None else f'{p:.3g}'}; mean difference "
                  f"{np.mean([a[s] - f[s] for s in seeds]):+.3g}: "
                  + ("within noise (p ≥ 0.05)." if p is None or p >= 0.05
                     else "**a significant difference** (p < 0.05)."),
                  ""]
    if (out / "FOOTER.md").is_file():
        lines.append((out / "FOOTER.md").read_text())
    (out / "README.md").write_text("\n".join(lines))
    print(f"wrote {out / 'README.md'}")


def main(argv: list[str] | None = None) -> None:
    """The command line (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("phase", choices=["sweep", "check", "grid", "eval", "cartpole", "report"])
    parser.add_argument("--candidates", nargs="*", default=[], metavar="FRACTION/ESS",
                        help="check: extra candidates on the tuning seeds")
    parser.add_argument("--out", default=str(OUT), help="the results folder (runs/ and the JSON summaries)")
    parser.add_argument("--envs", nargs="+", default=list(STEPS), choices=list(STEPS))
    parser.add_argument("--tune-seeds", type=int, nargs="+", default=list(TUNING_SEEDS))
    parser.add_argument("--seeds", type=int, default=6, help="evaluation seeds 0 … n−1 (MPPI; the cart-pole)")
    parser.add_argument("--soppi-seeds", type=int, default=3, help="evaluation seeds 0 … n−1 for SOPPI")
    parser.add_argument("--fraction", type=float, default=None, help="override the chosen σ fraction")
    parser.add_argument("--ess", type=float, default=None, help="override the chosen target ESS")
    parser.add_argument("--tuned", nargs="*", default=None, metavar="[PLANNER:]ENV=PATH",
                        help="the tuning helper's tuned.json per env (instead of the grid's best)")
    parser.add_argument("--planners", nargs="+", default=["mppi", "soppi"], choices=["mppi", "soppi"])
    parser.add_argument("--nthread", type=int, default=1, help="MuJoCo rollout threads")
    args = parser.parse_args(argv)
    phases = {"sweep": sweep, "check": check, "grid": grid, "eval": evaluate, "cartpole": cartpole, "report": report}
    phases[args.phase](args)


if __name__ == "__main__":
    main()
