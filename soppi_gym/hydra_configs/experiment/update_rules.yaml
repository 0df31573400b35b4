# @package _global_
# The update-rule confound (results/update_rules/README.md): MPPI and SOPPI with both readings of the update, u* = U + Σ w ε
# ("noise", Algorithm 1's) and u* = Σ w v ("samples", the average of the clamped/moved samples).
name: update_rules
episode_steps: 400
progress: false
report:
  comparisons:
    - ["MPPI H=80, K=500, update=noise", "MPPI H=80, K=500, update=samples"]
    - ["SOPPI H=80, K=500, update=noise", "SOPPI H=80, K=500, update=samples"]
    - ["SOPPI H=80, K=500, update=noise", "MPPI H=80, K=500, update=noise"]
    - ["SOPPI H=80, K=500, update=samples", "MPPI H=80, K=500, update=samples"]
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      agent: mppi,soppi
      agent.update: noise,samples
      agent.num_samples: 500
      seed: range(10)
