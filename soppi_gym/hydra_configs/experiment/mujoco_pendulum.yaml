# @package _global_
# MPPI and SOPPI on Gymnasium's InvertedPendulum-v5 with MuJoCo rollouts (K=256, H=30; SOPPI's gradients
# by finite differences of the simulator), the full 1000-step episode, paired seeds 0-4.
defaults:
  - override /env: inverted_pendulum
name: mujoco_pendulum
progress: false
report:
  comparisons:
    - ["SOPPI H=30, K=256, update=noise", "MPPI H=30, K=256, update=noise"]
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      agent: mppi,soppi
      seed: range(5)
