#!/usr/bin/env bash
# The reduced Table III sweep that runs on 2 CPU cores (~80 min with two processes), as run for
# results/paper_walker/report.md: the paper's H=50 and planners, but K=64 instead of 1000, 6 paired seeds
# instead of 8 (4 on the stairs), 500 steps (4 s) instead of the full 1000; the gradient baselines at 10 iterations per step; tuned values in
# soppi_gym/envs/defaults/walker2d.py (from +experiment=tune_walker on seed 100).
# Rows: the four planners, the SB3 PPO gait alone, and MPPI at K=160 (about SOPPI's time per step).
# Then the same on the unseen stairs (4 seeds). Each sweep runs one job at a time (n_jobs=1); run two of
# these commands side by side to use both cores, as we did. Rerunning skips finished runs.
# The tuning budget, run once before (seed 100, 300 steps; the results are in soppi_gym/envs/defaults/walker2d.py):
#   python -m soppi_gym +experiment=tune_walker agent=mppi 'agent.noise_sigma=0.2,0.3,0.5'
#   python -m soppi_gym +experiment=tune_walker agent=soppi 'agent.svgd_step_size=0.1,0.5,2'
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
PY=${PY:-.venv/bin/python}
FLAT=results/paper_walker/runs
STAIRS=results/paper_walker/stairs_runs
# the SB3 PPO reference gait alone (fast)
$PY -m soppi_gym -m agent=sb3 env=walker2d 'seed=range(6)' episode_steps=500 progress=false hydra.sweep.dir=$FLAT
$PY -m soppi_gym -m agent=sb3 env=walker2d_stairs 'seed=range(4)' episode_steps=500 progress=false \
  hydra.sweep.dir=$STAIRS
# the four planners, flat ground
$PY -m soppi_gym +experiment=paper_walker agent.num_samples=64 'seed=range(6)' episode_steps=500 \
  hydra.sweep.dir=$FLAT hydra.launcher.n_jobs=1
# the four planners on the stairs
$PY -m soppi_gym +experiment=paper_walker env=walker2d_stairs agent.num_samples=64 'seed=range(4)' \
  episode_steps=500 hydra.sweep.dir=$STAIRS hydra.launcher.n_jobs=1
# MPPI with about SOPPI's time per step
$PY -m soppi_gym +experiment=paper_walker agent=mppi agent.num_samples=160 'seed=range(6)' episode_steps=500 \
  hydra.sweep.dir=$FLAT hydra.launcher.n_jobs=1
$PY -m soppi_gym.report $FLAT --out results/paper_walker
$PY -m soppi_gym.report $STAIRS --out results/paper_walker/stairs
cat results/paper_walker/comparison.md >> results/paper_walker/report.md   # the hand-written reading
# the strips of SOPPI's seed 0 on each terrain
MUJOCO_GL=${MUJOCO_GL:-egl} $PY -m soppi_gym.experiments.render \
  "$FLAT/agent.num_samples=64,agent=soppi,episode_steps=500,seed=0/result.json" \
  --out results/paper_walker/soppi_walk.png --frames 7
MUJOCO_GL=${MUJOCO_GL:-egl} $PY -m soppi_gym.experiments.render \
  "$STAIRS/agent.num_samples=64,agent=soppi,env=walker2d_stairs,episode_steps=500,seed=0/result.json" \
  --out results/paper_walker/soppi_stairs.png --frames 7
