# @package _global_
# The paper's Table II: MPPI, Stein MPC, SVG-MPPI and SOPPI push the block from (0.4, 0, π/5) to (0.8, 0, 0)
# with K=1000 and H=10 pushes, planning on the shipped learned push model (rollouts and gradients), each
# gradient planner also with Gaussian noise of std gradient_noise on every gradient ("Noisy ..." rows);
# 20 paired seeds, 20 pushes per trial. The gradient baselines run the paper's 100 iterations per control
# step (their autograd default); the whole sweep takes ~10 min on 2 cores.
#   python -m soppi_gym +experiment=paper_push
#   python -m soppi_gym.report multirun/paper_push --out results/paper_push
defaults:
  - override /env: panda_push
  - override /hydra/launcher: joblib
name: paper_push
episode_steps: null
gradient_iterations: null   # null: the planners' default (100 in autograd mode)
gradient_noise: 1.0
progress: false
agent:
  num_samples: 1000
  horizon: 10
hydra:
  mode: MULTIRUN
  launcher:
    n_jobs: 2
  sweeper:
    params:  # seed first: the jobs run seed by seed, so a partial sweep has every row
      seed: range(20)
      agent: mppi,soppi,stein_mpc_autograd,svg_mppi_autograd,soppi_noisy,stein_mpc_noisy,svg_mppi_noisy
