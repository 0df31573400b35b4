# @package _global_
# The paper's Table III: MPPI, SOPPI, Stein MPC and SVG-MPPI on Walker2d-v5 tracking the shipped PPO
# reference gait, H=50, K=1000, 8 trials (paired seeds 0-7), the full 1000-step (8 s) episode; gradients
# from the shipped learned one-step model, rollouts on MuJoCo. The gradient baselines run 10 instead of
# the paper's 100 iterations per control step (gradient_iterations=100 for its count).
# Stairs: add env=walker2d_stairs. The SB3 PPO gait alone (the fifth row) runs with
#   python -m soppi_gym -m agent=sb3 env=walker2d 'seed=range(8)' name=paper_walker
# The reduced size run on 2 CPU cores is in results/paper_walker/run.sh.
defaults:
  - override /env: walker2d
  - override /hydra/launcher: joblib
name: paper_walker
episode_steps: null
gradient_iterations: 10
progress: false
agent:
  num_samples: 1000
  horizon: 50
  nthread: 1
hydra:
  mode: MULTIRUN
  launcher:
    n_jobs: 2             # one rollout thread per job; set to the cores available
  sweeper:
    params:  # seed first: the jobs run seed by seed, so a partial sweep has every row
      seed: range(8)
      agent: mppi,soppi,stein_mpc_autograd,svg_mppi_autograd
