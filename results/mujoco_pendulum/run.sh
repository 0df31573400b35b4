#!/usr/bin/env bash
# MPPI vs SOPPI on Gymnasium's InvertedPendulum-v5 with MuJoCo rollouts, as run for
# results/mujoco_pendulum/report.md (2 CPU cores, ~25 min): K=256, H=30, σ=0.3, λ=0.1 (the env's tuned
# defaults), SOPPI with finite-difference gradients of the simulator (ε=0.005, M=1), 1000 steps, seeds 0-4.
# Rerunning skips finished runs. Then the report.
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
PY=${PY:-.venv/bin/python}
$PY -m soppi_gym +experiment=mujoco_pendulum agent.nthread=1 hydra/launcher=joblib hydra.launcher.n_jobs=2 \
  hydra.sweep.dir=results/mujoco_pendulum/runs
$PY -m soppi_gym.report results/mujoco_pendulum/runs --out results/mujoco_pendulum
