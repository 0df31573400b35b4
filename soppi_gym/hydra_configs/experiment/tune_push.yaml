# @package _global_
# The pushing task's tuning budget, on tuning seeds (100-103) distinct from the evaluation seeds (0-19),
# at the paper's K=1000 and H=10, e.g.
#   python -m soppi_gym +experiment=tune_push agent=mppi 'agent.noise_sigma=[0.3,0.3,0.2],[0.5,0.5,0.3],[0.8,0.8,0.5]'
#   python -m soppi_gym +experiment=tune_push agent=soppi 'agent.svgd_step_size=0.01,0.05,0.2'
defaults:
  - override /env: panda_push
  - override /hydra/launcher: joblib
name: tune_push
episode_steps: null
gradient_iterations: null
progress: false
agent:
  num_samples: 1000
  horizon: 10
hydra:
  mode: MULTIRUN
  launcher:
    n_jobs: 2
  sweeper:
    params:
      seed: 100,101,102,103   # the tuning seeds (the evaluation uses 0-19)
