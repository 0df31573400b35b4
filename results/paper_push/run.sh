#!/usr/bin/env bash
# The pushing task (the paper's Table II) as run for results/paper_push/report.md, at the paper's size:
# K=1000, H=10 pushes, the gradient baselines at their 100 iterations per step, 20 paired seeds, 20 pushes
# per trial, with and without Gaussian noise on the gradients (std gradient_noise, see the report).
# The tuning budget, run once before on seeds 100-103 (results in soppi_gym/envs/defaults/panda_push.py):
#   python -m soppi_gym +experiment=tune_push agent=mppi 'agent.noise_sigma=[0.15,0.15,0.1],[0.3,0.3,0.2],[0.5,0.5,0.3]' \
#     'agent.temperature=0.01,0.1,1.0'
#   python -m soppi_gym +experiment=tune_push agent=soppi 'agent.svgd_step_size=0.01,0.1,1.0'
#   python -m soppi_gym +experiment=tune_push agent=stein_mpc_autograd 'agent.step_size=0.01,0.05,0.2'
#   python -m soppi_gym +experiment=tune_push agent=svg_mppi_autograd 'agent.guide_step_size=0.01,0.05,0.2'
# The whole script takes ~15 min on 2 cores.
# Rerunning skips finished runs.
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
PY=${PY:-.venv/bin/python}
RUNS=results/paper_push/runs
$PY -m soppi_gym +experiment=paper_push hydra.sweep.dir=$RUNS
# a second, larger gradient noise (std 10) for the three gradient planners
$PY -m soppi_gym +experiment=paper_push 'agent=soppi_noisy,stein_mpc_noisy,svg_mppi_noisy' gradient_noise=10 \
  hydra.sweep.dir=$RUNS
# compute-matched rows: SOPPI with M=5 SVGD steps and MPPI with K=16000 take about the baselines' time per step
$PY -m soppi_gym +experiment=paper_push agent=soppi agent.svgd_steps=5 hydra.sweep.dir=$RUNS
$PY -m soppi_gym +experiment=paper_push agent=mppi agent.num_samples=16000 hydra.sweep.dir=$RUNS
$PY -m soppi_gym.report $RUNS --out results/paper_push
cat results/paper_push/comparison.md >> results/paper_push/report.md   # the hand-written reading
MUJOCO_GL=${MUJOCO_GL:-egl} $PY -m soppi_gym.experiments.render "$RUNS/agent=soppi,seed=0/result.json" \
  --out results/paper_push/soppi_push.png --frames 7
