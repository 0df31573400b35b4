#!/usr/bin/env bash
# The pushing task (the paper's Table II) as run for results/paper_push/report.md, at the paper's size:
# K=1000, H=10 pushes, the gradient baselines at their 100 iterations per step, 20 paired seeds, 12 pushes
# per trial, with and without Gaussian noise on the gradients (std gradient_noise, see the report).
# The tuning budget, run once before on seeds 100-103 (results in the report's notes):
#   python -m soppi_gym +experiment=tune_push agent=mppi 'agent.noise_sigma=[0.3,0.3,0.2],[0.5,0.5,0.3],[0.8,0.8,0.5]'
#   python -m soppi_gym +experiment=tune_push agent=soppi 'agent.svgd_step_size=...'
# Rerunning skips finished runs.
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
PY=${PY:-.venv/bin/python}
RUNS=results/paper_push/runs
$PY -m soppi_gym +experiment=paper_push hydra.sweep.dir=$RUNS
$PY -m soppi_gym.report $RUNS --out results/paper_push
cat results/paper_push/comparison.md >> results/paper_push/report.md   # the hand-written reading
MUJOCO_GL=${MUJOCO_GL:-egl} $PY -m soppi_gym.experiments.render "$RUNS/agent=soppi,seed=0/result.json" \
  --out results/paper_push/soppi_push.png --frames 7
