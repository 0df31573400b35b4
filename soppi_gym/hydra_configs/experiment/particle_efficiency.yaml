# @package _global_
# The paper's particle-efficiency claim: MPPI and SOPPI at K from 16 to 1000, 10 paired seeds
# (the same seed gives both planners the same noise stream), same cost, H and update rule.
name: particle_efficiency
episode_steps: 400
progress: false
report:
  comparisons: equal_k
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      agent: mppi,soppi
      agent.num_samples: 16,32,64,128,256,500,1000
      seed: range(10)
