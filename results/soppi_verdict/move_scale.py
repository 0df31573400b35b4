"""How far SOPPI's SVGD step moves the samples on the cart-pole, against σ, and what its score is made of.

Runs the real :class:`soppi_gym.SOPPIAgent` on ``soppi_gym/CartPoleSwingUp-v0`` at the task's values (K = 500,
H = 80, σ = 3 N, λ = 10, M = 1, ε = 0.5, α = 1, median bandwidth, update ``noise``) for a few seeds and
reads, per control step:

* ``agent.last_diagnostics.extras["driving_step"]`` and ``["repulsive_step"]``: the mean absolute action
  change per SVGD step from each term of φ (ε |φ_driving|, ε |φ_repulsive|, in N);
* the move: ``samples − clamp(U + ε)`` from the diagnostics (the moved samples against the drawn ones; SOPPI
  records no ``"move"`` extra, Posterior SOPPI does), its mean and its largest entry;
* the score ``g = ∇_v L(f(x_t, v), v)`` the planner computed (its gradient source is wrapped, not
  replaced), split into the action penalty ``2 r v`` and the rest (the state terms through the dynamics),
  the state part checked against autograd of the same cost with r = 0; and the one-step Jacobian of the
  next state in the force, whose x and θ rows are zero under explicit Euler.

Then, at probe steps of each trajectory, the same plan state is planned again by SOPPI variants that
scale the move up (ε, α, a fixed bandwidth 2σ², M = 100 × ε = 0.05) and by MPPI (the same planner with
ε = 0, which reproduces MPPI bit for bit, so every variant sees the same noise). For each variant:
the move, the first action's distance from MPPI's under both update rules, and how far the weights are
from MPPI's (total variation; Spearman correlation of the moved samples' costs with the unmoved ones').

    nice -n 19 env OMP_NUM_THREADS=1 .venv/bin/python results/soppi_verdict/move_scale.py \
        > results/soppi_verdict/move_scale.md        # run.sh move

writes the JSON to ``--out`` (default /work/runs/verdict/move_scale.json, not committed) and prints the
markdown tables of results/soppi_verdict/README.md (``--tables`` prints them again from the JSON). About
5 CPU-minutes on one thread; the "ms" columns are wall times on a shared machine (and include the
recorder's checks).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import soppi_gym
from soppi_gym import SOPPIAgent
from soppi_gym.core.gradients import AutogradGradient
from soppi_gym.core.sampling import clamp_actions
from soppi_gym.core.soppi import SOPPIPlanner
from soppi_gym.costs.quadratic import QuadraticCost

SETTINGS: dict[str, dict] = {
    "MPPI (the same noise, ε=0)": {"svgd_step_size": 0.0},
    "default (M=1, ε=0.5, α=1, median h)": {},
    "ε=2": {"svgd_step_size": 2.0},
    "ε=8": {"svgd_step_size": 8.0},
    "ε=50": {"svgd_step_size": 50.0},
    "ε=200": {"svgd_step_size": 200.0},
    "α=300 (εα=150)": {"likelihood_scale": 300.0},
    "h=2σ²=18": {"bandwidth": 18.0},
    "h=2σ²=18, ε=50": {"bandwidth": 18.0, "svgd_step_size": 50.0},
    "M=100, ε=0.05": {"svgd_steps": 100, "svgd_step_size": 0.05},
}
"""The probe variants, laid over the task's SOPPI config."""


class ScoreRecorder:
    """The planner's gradient source, wrapped: it returns the same gradient and sums its parts.

    ``g = ∇_v L(f(x, v), v)`` is split into the action penalty ``a = 2 r v`` (the cost's action weight r) and
    the state part ``s = g − a``; on every ``check_every``-th call ``s`` is recomputed by autograd through the
    same dynamics with a copy of the cost whose action weight is 0 (the largest deviation is kept), and the
    Jacobian of the next state in the force is taken at t = 0, H/2 and H − 1.
    """

    def __init__(self, source: AutogradGradient, cost: QuadraticCost, horizon: int, check_every: int = 10) -> None:
        self.source = source
        self.horizon = horizon
        self.r = torch.tensor(cost.action_weights, dtype=torch.float32)
        state_only = QuadraticCost(cost.state_weights, (0.0,) * len(cost.action_weights), cost.terminal_weights,
                                   cost.target, cost.angle_dims)
        self.state_source = AutogradGradient(source.dynamics, state_only, horizon)
        self.check_every = check_every
        self.calls = 0
        self.enabled = True
        self.sums = {key: 0.0 for key in ("g", "a", "s", "n", "g_T", "a_T", "s_T", "n_T")}
        self.check_error = 0.0
        self.jacobian = {"x": 0.0, "theta": 0.0, "x_dot": [], "theta_dot": []}

    def __call__(self, x: torch.Tensor, u: torch.Tensor, t: int) -> torch.Tensor:
        g = self.source(x, u, t)
        if not self.enabled:
            return g
        a = 2.0 * self.r.to(u) * u
        s = g - a
        suffix = "_T" if t == self.horizon - 1 else ""
        self.sums["g" + suffix] += float(g.abs().sum())
        self.sums["a" + suffix] += float(a.abs().sum())
        self.sums["s" + suffix] += float(s.abs().sum())
        self.sums["n" + suffix] += g.numel()
        if self.calls % self.check_every == 0:
            self.check_error = max(self.check_error, float((self.state_source(x, u, t) - s).abs().max()))
        if t in (0, self.horizon // 2, self.horizon - 1):
            self._jacobian(x, u)
        self.calls += 1
        return g

    def _jacobian(self, x: torch.Tensor, u: torch.Tensor) -> None:
        with torch.enable_grad():
            v = u.detach().requires_grad_(True)
            x_next = self.source.dynamics.step(x.detach(), v)
            rows = [torch.autograd.grad(x_next[:, i].sum(), v, retain_graph=i < 3)[0][:, 0] for i in range(4)]
        self.jacobian["x"] = max(self.jacobian["x"], float(rows[0].abs().max()))
        self.jacobian["theta"] = max(self.jacobian["theta"], float(rows[2].abs().max()))
        self.jacobian["x_dot"].append(float(rows[1].abs().mean()))
        self.jacobian["theta_dot"].append(float(rows[3].abs().mean()))


def spearman(a: torch.Tensor, b: torch.Tensor) -> float:
    """Spearman's rank correlation of two [K] tensors (finite entries)."""
    ok = torch.isfinite(a) & torch.isfinite(b)
    ra = a[ok].argsort().argsort().double()
    rb = b[ok].argsort().argsort().double()
    ra, rb = ra - ra.mean(), rb - rb.mean()
    return float((ra * rb).sum() / (ra.norm() * rb.norm()))


def step_numbers(planner: SOPPIPlanner, nominal: torch.Tensor, diagnostics) -> dict[str, float]:
    """Move, weights and both rules' first action of one control step, from its diagnostics."""
    drawn = clamp_actions(nominal + diagnostics.noise, planner.action_low, planner.action_high)
    move = (diagnostics.samples - drawn).abs()
    w = diagnostics.weights
    first_noise = clamp_actions(nominal[0] + (w[:, None] * diagnostics.noise[:, 0]).sum(0),
                                planner.action_low, planner.action_high)
    first_samples = clamp_actions((w[:, None] * diagnostics.samples[:, 0]).sum(0), planner.action_low,
                                  planner.action_high)
    extras = diagnostics.extras
    return {
        "driving_step": float(extras.get("driving_step", torch.tensor(0.0))),
        "repulsive_step": float(extras.get("repulsive_step", torch.tensor(0.0))),
        "move_mean": float(move.mean()),
        "move_max": float(move.max()),
        "ess": float(extras["ess"]),
        "u0_noise": float(first_noise[0]),
        "u0_samples": float(first_samples[0]),
    }


def run_seed(seed: int, steps: int, probe_steps: list[int], probe_ks: list[int], settings: dict[str, dict],
             slow_steps: list[int]):
    env = gym.make("soppi_gym/CartPoleSwingUp-v0")
    agent = SOPPIAgent(env, seed=seed)
    planner: SOPPIPlanner = agent.planner
    recorder = ScoreRecorder(planner.gradient_source, planner.cost, planner.config.horizon)
    planner.gradient_source = recorder
    obs, _ = env.reset(seed=seed)
    state = None
    per_step, probes = [], []
    for step in range(steps):
        nominal = (planner.nominal_plan(state[0]) if state is not None else torch.zeros(
            planner.config.horizon, planner.nu)).clone()
        if (step in probe_steps and state is not None) or (step == 0 and 0 in probe_steps):
            recorder.enabled = False
            plan_state = state[0] if state is not None else planner.initial_state(seed)
            chosen = {name: change for name, change in settings.items()
                      if change.get("svgd_steps", 1) <= 10 or step in slow_steps}
            probes += probe(planner, obs, plan_state, nominal, step, seed, probe_ks, chosen)
            recorder.enabled = True
        tic = time.perf_counter()
        action, state = agent.predict(obs, state=state, episode_start=np.array([step == 0]) if step == 0 else None)
        seconds = time.perf_counter() - tic
        numbers = step_numbers(planner, nominal, agent.last_diagnostics)
        per_step.append({"step": step, "ms": 1000 * seconds, "theta": float(obs[2]), **numbers})
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    env.close()
    score = {key: recorder.sums[key] for key in recorder.sums}
    return per_step, probes, score, recorder.check_error, recorder.jacobian


def probe(planner: SOPPIPlanner, obs, plan_state, nominal, step, seed, probe_ks, settings):
    rows = []
    x0 = torch.as_tensor(obs, dtype=torch.float32)
    for K in probe_ks:
        base = dataclasses.replace(planner.config, num_samples=K)
        mppi = SOPPIPlanner(dataclasses.replace(base, svgd_step_size=0.0), planner.dynamics, planner.cost)
        _, mppi_state = mppi.plan(x0, plan_state)
        ref = mppi_state.last
        ref_numbers = step_numbers(mppi, nominal, ref)
        for name, change in settings.items():
            if change.get("svgd_steps", 1) > 10 and K > 64:
                continue  # M = 100 at K = 500: ~100 CPU-s per plan on this machine
            variant = SOPPIPlanner(dataclasses.replace(base, **change), planner.dynamics, planner.cost)
            tic = time.perf_counter()
            _, new_state = variant.plan(x0, plan_state)
            seconds = time.perf_counter() - tic
            d = new_state.last
            numbers = step_numbers(variant, nominal, d)
            rows.append({
                "seed": seed, "step": step, "K": K, "setting": name, "ms": 1000 * seconds, **numbers,
                "du0_noise": abs(numbers["u0_noise"] - ref_numbers["u0_noise"]),
                "du0_samples": abs(numbers["u0_samples"] - ref_numbers["u0_noise"]),
                "rule_gap": abs(numbers["u0_samples"] - numbers["u0_noise"]),
                "weights_tv": float(0.5 * (d.weights - ref.weights).abs().sum()),
                "cost_spearman": spearman(d.costs, ref.costs),
                "mppi_ess": ref_numbers["ess"],
            })
    return rows


def mean(values) -> float:
    values = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.mean(values)) if values else math.nan


def tables(data: dict) -> str:
    sigma = data["sigma"]
    steps = data["per_step"]
    lines = ["**Per control step, the real SOPPIAgent (K = 500, task values), seeds "
             f"{', '.join(map(str, data['seeds']))}, {data['steps']} steps each:**", "",
             "| steps | driving_step (N) | repulsive_step (N) | mean move (N) | largest move (N) | mean move / σ | "
             "ESS of 500 | ms per step |",
             "|---|---|---|---|---|---|---|---|"]
    windows = [(0, 25, "0–24 (swing-up starts)"), (25, 100, "25–99 (swing-up)"),
               (100, 10**9, "100– (balancing)"), (0, 10**9, "all")]
    for lo, hi, label in windows:
        chunk = [s for s in steps if lo <= s["step"] < hi]
        if not chunk:
            continue
        lines.append(f"| {label} | {mean(s['driving_step'] for s in chunk):.4f} | "
                     f"{mean(s['repulsive_step'] for s in chunk):.4f} | {mean(s['move_mean'] for s in chunk):.4f} | "
                     f"{max(s['move_max'] for s in chunk):.3f} | {mean(s['move_mean'] for s in chunk) / sigma:.4f} | "
                     f"{mean(s['ess'] for s in chunk):.1f} | {mean(s['ms'] for s in chunk):.0f} |")
    sc = data["score"]
    share = sc["a"] / (sc["a"] + sc["s"])
    share_t = sc["a_T"] / (sc["a_T"] + sc["s_T"]) if sc["n_T"] else math.nan
    jac = data["jacobian"]
    lines += ["", "**What the one-step score g = ∇_v L(f(x_t, v), v) is made of** (every particle, timestep and "
              "control step above):", "",
              "| timesteps | mean \\|g\\| | mean \\|2 r v\\| (action penalty) | mean \\|g − 2 r v\\| (state terms) | "
              "action share of \\|g\\| |", "|---|---|---|---|---|",
              f"| t < H − 1 | {sc['g'] / sc['n']:.4f} | {sc['a'] / sc['n']:.4f} | {sc['s'] / sc['n']:.4f} | "
              f"{share:.0%} |",
              f"| t = H − 1 (+ terminal cost ×10) | {sc['g_T'] / sc['n_T']:.4f} | {sc['a_T'] / sc['n_T']:.4f} | "
              f"{sc['s_T'] / sc['n_T']:.4f} | {share_t:.0%} |", "",
              f"Jacobian of the next state in F (explicit Euler, dt = 0.02 s): max \\|∂x'/∂F\\| = {jac['x']:.1e}, "
              f"max \\|∂θ'/∂F\\| = {jac['theta']:.1e}, mean \\|∂ẋ'/∂F\\| = {mean(jac['x_dot']):.4f}, "
              f"mean \\|∂θ̇'/∂F\\| = {mean(jac['theta_dot']):.4f} (s/kg and rad/(s·N)). State part checked against "
              f"autograd with r = 0: largest deviation {data['check_error']:.1e}.", ""]
    probes = data["probes"]
    for K in sorted({p["K"] for p in probes}):
        lines += [f"**Variants at the same plan states, K = {K}** (probe steps "
                  f"{', '.join(map(str, data['probe_steps']))} of each seed; MPPI = the same noise with ε = 0; "
                  f"u0 distances are from MPPI's u0 under `noise`):", "",
                  "| setting | driving_step | repulsive_step | mean move / σ | largest move (N) | "
                  "\\|Δu0\\| `noise` (N) | "
                  "\\|Δu0\\| `samples` (N) | rule gap (N) | TV(w, w_MPPI) | Spearman(S, S_MPPI) | ESS | ms per plan |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for name in data["settings"]:
            rows = [p for p in probes if p["K"] == K and p["setting"] == name]
            if not rows:
                continue
            lines.append(
                f"| {name} | {mean(r['driving_step'] for r in rows):.3g} | "
                f"{mean(r['repulsive_step'] for r in rows):.3g} | "
                f"{mean(r['move_mean'] for r in rows) / sigma:.3g} | {max(r['move_max'] for r in rows):.3g} | "
                f"{mean(r['du0_noise'] for r in rows):.3g} | {mean(r['du0_samples'] for r in rows):.3g} | "
                f"{mean(r['rule_gap'] for r in rows):.3g} | "
                f"{mean(r['weights_tv'] for r in rows):.2f} | {mean(r['cost_spearman'] for r in rows):.3f} | "
                f"{mean(r['ess'] for r in rows):.1f} | "
                f"{mean(r['ms'] for r in rows):.0f} |")
        ref = [p for p in probes if p["K"] == K]
        lines += ["", f"(MPPI's ESS at these states: {mean(r['mppi_ess'] for r in ref):.1f} of {K}.)", ""]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=150, help="control steps per seed (50 per second)")
    parser.add_argument("--probe-steps", type=int, nargs="+", default=[0, 40, 80, 140])
    parser.add_argument("--probe-k", type=int, nargs="+", default=[64, 500])
    parser.add_argument("--slow-probe-steps", type=int, nargs="+", default=[0, 80],
                        help="probe steps of the M > 10 settings (only at K <= 64)")
    parser.add_argument("--settings", nargs="+", default=list(SETTINGS), help="names of SETTINGS to probe")
    parser.add_argument("--out", type=Path, default=Path("/work/runs/verdict/move_scale.json"))
    parser.add_argument("--tables", action="store_true", help="only print the tables of an existing --out")
    args = parser.parse_args()
    if args.tables:
        print(tables(json.loads(args.out.read_text())))
        return
    torch.set_num_threads(1)
    settings = {name: SETTINGS[name] for name in args.settings}
    data = {"seeds": args.seeds, "steps": args.steps, "probe_steps": args.probe_steps, "probe_k": args.probe_k,
            "slow_probe_steps": args.slow_probe_steps,
            "settings": settings, "per_step": [], "probes": [], "score": {}, "check_error": 0.0,
            "jacobian": {"x": 0.0, "theta": 0.0, "x_dot": [], "theta_dot": []},
            "torch": torch.__version__, "soppi_gym": getattr(soppi_gym, "__version__", None)}
    for seed in args.seeds:
        per_step, probes, score, check, jac = run_seed(seed, args.steps, args.probe_steps, args.probe_k, settings,
                                                       args.slow_probe_steps)
        data["per_step"] += [{"seed": seed, **s} for s in per_step]
        data["probes"] += probes
        for key, value in score.items():
            data["score"][key] = data["score"].get(key, 0.0) + value
        data["check_error"] = max(data["check_error"], check)
        data["jacobian"]["x"] = max(data["jacobian"]["x"], jac["x"])
        data["jacobian"]["theta"] = max(data["jacobian"]["theta"], jac["theta"])
        data["jacobian"]["x_dot"] += jac["x_dot"]
        data["jacobian"]["theta_dot"] += jac["theta_dot"]
        print(f"seed {seed}: {len(per_step)} steps, {len(probes)} probes", file=sys.stderr, flush=True)
    env = gym.make("soppi_gym/CartPoleSwingUp-v0")
    data["sigma"] = float(SOPPIAgent(env).planner.sigma.reshape(-1)[0])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(data, indent=1) + "\n")
    print(tables(data))


if __name__ == "__main__":
    main()
