"""MuJoCo rollout throughput and control-step times on Walker2d-v5.

1. Sample-steps per second (physics steps of all samples) of :class:`MujocoRollout` for K sequences of H
   env steps (frame skip 4) from one state, with 1 and 2 threads, against a plain Python loop of
   ``mujoco.mj_step`` over the same work on one ``MjData`` (restore the state, set ``ctrl``, step), in
   the same run, interleaved. The issue's target: the 1-thread rollout reaches >= 90 % of the loop's
   throughput, and more threads scale where cores are free.
2. Planning overhead: an MPPI control step (K, H) against the bare rollout of the K sequences it sampled
   (the same actions: physics cost depends on them), on the same threads, interleaved; overhead =
   1 − rollout / step (target <= 20 %).
3. Milliseconds per SOPPI control step (M=1) with each gradient source: finite differences of the
   simulator, and a learned one-step model (trained here on a small random dataset, 2 epochs: the
   timing does not depend on its accuracy), against MPPI.

    python benchmarks/rollout.py --quick     # K=64, H=20
    python benchmarks/rollout.py             # K=256, H=50 (the issue's size)
    python benchmarks/rollout.py --num-samples 8 --horizon 4 --repeats 1     # a smoke run

Prints a table and one JSON line per measurement. Set OMP_NUM_THREADS=1 (the Makefile does).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import gymnasium as gym
import mujoco
import numpy as np
import torch

from soppi_gym import MPPIAgent, SOPPIAgent
from soppi_gym.envs.wrappers import MujocoSimulator
from soppi_gym.experiments.collect import collect_transitions
from soppi_gym.models.learned import RecurrentDynamicsModel, train_model
from soppi_gym.models.mujoco_rollout import MujocoRollout, default_thread_count

ENV_ID = "Walker2d-v5"


def _state(seed: int = 0) -> gym.Env:
    env = gym.make(ENV_ID)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    for _ in range(20):
        env.step(env.action_space.sample())
    return env


def python_loop(model: mujoco.MjModel, data: mujoco.MjData, integration: np.ndarray, actions: np.ndarray,
                frame_skip: int) -> None:
    """The peer: restore, then ``mj_step`` each physics step of each sample, on one MjData."""
    spec = int(mujoco.mjtState.mjSTATE_INTEGRATION)
    K, H, _ = actions.shape
    for k in range(K):
        mujoco.mj_setState(model, data, integration, spec)
        for t in range(H):
            data.ctrl[:] = actions[k, t]
            for _ in range(frame_skip):
                mujoco.mj_step(model, data)


def timed(function, repeats: int) -> float:
    """Median seconds of ``repeats`` calls (after one warm-up call)."""
    function()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    """Run the benchmark (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="K=64, H=20 instead of K=256, H=50")
    parser.add_argument("--num-samples", type=int, help="K (overrides --quick)")
    parser.add_argument("--horizon", type=int, help="H (overrides --quick)")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    torch.set_num_threads(1)
    K, H = (64, 20) if args.quick else (256, 50)
    K, H = args.num_samples or K, args.horizon or H
    env = _state()
    simulator = MujocoSimulator(env)
    model, fs = simulator.model, simulator.frame_skip
    physics, warmstart = simulator.physics_state()
    integration = simulator.get_state()
    actions = np.random.default_rng(0).uniform(-1, 1, (K, H, model.nu))
    work = K * H * fs
    threads = sorted({1, 2, default_thread_count()})
    print(f"Walker2d-v5, K={K}, H={H}, frame_skip={fs}: {work} physics steps per call; "
          f"{default_thread_count()} cores available, load average {os.getloadavg()[0]:.1f}")

    # 1. throughput, interleaved rounds
    rollouts = {n: MujocoRollout(model, fs, n) for n in threads}
    loop_data = mujoco.MjData(model)
    cases = {"python_loop": lambda: python_loop(model, loop_data, integration, actions, fs)}
    cases |= {f"rollout_{n}_thread": (lambda r=r: r.physics_rollout(physics, actions, warmstart))
              for n, r in rollouts.items()}
    samples: dict[str, list[float]] = {name: [] for name in cases}
    for function in cases.values():
        function()
    for _ in range(args.repeats):
        for name, function in cases.items():
            start = time.perf_counter()
            function()
            samples[name].append(time.perf_counter() - start)
    loop_rate = work / statistics.median(samples["python_loop"])
    print(f"\n{'case':<22}{'ms/call':>10}{'Msteps/s':>10}{'per thread vs loop':>20}")
    for name, values in samples.items():
        seconds = statistics.median(values)
        n = 1 if name == "python_loop" else int(name.split("_")[1])
        ratio = work / seconds / n / loop_rate
        print(f"{name:<22}{1000 * seconds:>10.1f}{work / seconds / 1e6:>10.3f}{ratio:>20.2f}")
        print(json.dumps({"case": name, "K": K, "H": H, "ms": 1000 * seconds, "steps_per_s": work / seconds,
                          "per_thread_vs_loop": ratio}))
    one = work / statistics.median(samples["rollout_1_thread"])
    print(f"target: 1-thread rollout >= 0.90 x loop throughput: {one / loop_rate:.2f}")
    for n in threads[1:]:
        print(f"scaling with {n} threads: {work / statistics.median(samples[f'rollout_{n}_thread']) / one:.2f}x")

    # 2. planning overhead of an MPPI step over the rollout of its own samples (same threads, interleaved:
    #    the physics cost depends on the actions, contacts above all, so the peer is the same K sequences)
    print()
    obs = env.unwrapped._get_obs()
    for n in threads:
        # the planner alone: reference=False leaves out the walker task's reference rollout (2 trajectories)
        agent = MPPIAgent(env, num_samples=K, horizon=H, nthread=n, noise_sigma=0.5, temperature=1.0,
                          reference=False)
        agent.predict(obs)
        steps, bares = [], []
        for _ in range(args.repeats):
            start = time.perf_counter()
            agent.predict(obs)
            steps.append(time.perf_counter() - start)
            sampled = agent.last_diagnostics.samples.double().numpy()
            start = time.perf_counter()
            rollouts[n].physics_rollout(physics, sampled, warmstart)
            bares.append(time.perf_counter() - start)
        step, bare = statistics.median(steps), statistics.median(bares)
        overhead = 1 - bare / step
        print(f"MPPI step, {n} thread(s): {1000 * step:.1f} ms, the rollout of its samples alone {1000 * bare:.1f} ms, "
              f"overhead outside the simulator {100 * overhead:.0f} % (target <= 20 %)")
        print(json.dumps({"case": f"mppi_step_{n}_thread", "ms": 1000 * step, "rollout_ms": 1000 * bare,
                          "overhead": overhead}))

    # 3. SOPPI with each gradient source
    print()
    learned = RecurrentDynamicsModel(model.nq + model.nv + model.na, model.nu, hidden_size=128, history=4,
                                     env_id=ENV_ID)
    train_model(learned, collect_transitions(gym.make(ENV_ID), 2000, seed=0), epochs=2)
    n = max(threads)
    mppi_agent = MPPIAgent(env, num_samples=K, horizon=H, nthread=n, noise_sigma=0.5, temperature=1.0,
                           reference=False)
    mppi_ms = 1000 * timed(lambda: mppi_agent.predict(obs), args.repeats)
    for source, extra in (("finite_difference", {}), ("learned", {"gradient_model": learned})):
        agent = SOPPIAgent(env, num_samples=K, horizon=H, nthread=n, noise_sigma=0.5, temperature=1.0,
                           reference=False, **({"gradient_model": "finite_difference"} | extra))
        ms = 1000 * timed(lambda agent=agent: agent.predict(obs), max(1, args.repeats // 2))
        print(f"SOPPI M=1, gradient_model={source}, {n} thread(s): {ms:.0f} ms per control step "
              f"({ms / mppi_ms:.1f}x MPPI's {mppi_ms:.0f} ms)")
        print(json.dumps({"case": f"soppi_{source}", "threads": n, "ms": ms, "vs_mppi": ms / mppi_ms}))
    for r in rollouts.values():
        r.close()


if __name__ == "__main__":
    main()
