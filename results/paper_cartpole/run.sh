#!/usr/bin/env bash
# The paper's Table I sweep as run for results/paper_cartpole/report.md (2 CPU cores, ~1 h):
# 4 planners x K in {500, 1000} x 10 seeds, H=80, 8 s episodes; the gradient baselines with model
# gradients (autograd, Adam at the paper's learning rate 0.05) but 10 instead of 100 iterations per step.
# Rerunning skips finished runs. Then the report and figures.
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
PY=${PY:-.venv/bin/python}
$PY -m soppi_gym +experiment=paper_cartpole hydra/launcher=joblib hydra.launcher.n_jobs=2 \
  hydra.sweep.dir=results/paper_cartpole/runs
# the SB3 row: the shipped SAC policy (results/sb3_vs_planners/README.md), sampled actions seeded by the run's seed
$PY -m soppi_gym -m agent=sb3 'seed=range(10)' episode_steps=400 progress=false name=paper_cartpole \
  hydra.sweep.dir=results/paper_cartpole/runs
$PY -m soppi_gym.report results/paper_cartpole/runs --out results/paper_cartpole
