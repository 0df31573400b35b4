# @package _global_
# The paper's Table I: four planners at H=80 and K ∈ {500, 1000}, 10 seeds each, from θ = π.
# The gradient baselines run with model gradients (autograd) at the paper's learning rate 0.05, but
# with 10 instead of 100 iterations per control step (100 cost ~2.5 s per step on one core: ~20 min
# per episode); set gradient_iterations=100 for the paper's count.
name: paper_cartpole
episode_steps: 400          # 8 s (the paper's slowest settling time is 6.8 s)
gradient_iterations: 10
progress: false
hydra:
  mode: MULTIRUN
  sweeper:
    params:  # seed first: the jobs run seed by seed, so a partial sweep has every row
      seed: range(10)
      agent: mppi,soppi,stein_mpc_autograd,svg_mppi_autograd
      agent.num_samples: 500,1000
