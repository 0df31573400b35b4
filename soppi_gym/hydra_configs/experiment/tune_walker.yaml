# @package _global_
# The walker's tuning budget, on a tuning seed (100) distinct from the evaluation seeds (0-7), 300 steps
# (2.4 s), K=64, H=50: run once per planner family, e.g.
#   python -m soppi_gym +experiment=tune_walker agent=mppi 'agent.noise_sigma=0.2,0.3,0.5'
#   python -m soppi_gym +experiment=tune_walker agent=soppi 'agent.svgd_step_size=0.5,2'
defaults:
  - override /env: walker2d
  - override /hydra/launcher: joblib
name: tune_walker
episode_steps: 300
progress: false
agent:
  num_samples: 64
  horizon: 50
  nthread: 1
hydra:
  mode: MULTIRUN
  launcher:
    n_jobs: 2
  sweeper:
    params:
      seed: "100"          # the tuning seed (the evaluation uses 0-7)
