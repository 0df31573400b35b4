# @package _global_
# Tune SOPPI's SVGD step with Hydra's Optuna sweeper (extra `optuna`; it pins optuna<3):
#   python -m soppi_gym +experiment=tune_soppi hydra.sweeper.n_trials=30
# Each trial is one seed's episode; the objective is MSE(θ). Give every planner the same trial budget
# when comparing tuned planners.
defaults:
  - override /hydra/sweeper: optuna
  - override /agent: soppi

name: tune_soppi
objective: mse_theta
episode_steps: 300
progress: false
hydra:
  mode: MULTIRUN
  sweeper:
    direction: minimize
    n_trials: 20
    n_jobs: 1
    sampler:
      seed: 0
    params:
      agent.svgd_step_size: interval(0.05, 5.0)
      agent.svgd_steps: choice(1, 2, 3)
      agent.likelihood_scale: interval(0.1, 10.0)
