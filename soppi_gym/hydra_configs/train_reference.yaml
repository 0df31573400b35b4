# `python -m soppi_gym.train_reference env=walker2d`: train the SB3 PPO reference gait the walker task
# tracks and evaluate it. The run folder gets the pickle-free export (policy.json, policy.pt,
# vecnormalize.npz), SB3's model.zip/.pkl and train_result.json; use it as reference=<run folder>.
# `install=true` also copies the export and train_result.json into the package
# (soppi_gym/assets/reference/<env.name>/), replacing the shipped reference the walker agents load by default.
defaults:
  - env: walker2d
  - _self_

algo: ppo
total_timesteps: 1000000   # ~14 min on 2 CPU cores (docs/notes/walker_reference_gait.md)
seed: 0
n_envs: 1
normalize: true            # VecNormalize observations and rewards; the statistics ship with the model
device: cpu
policy: MlpPolicy
algo_kwargs: null          # SB3's PPO defaults
eval_episodes: 5
progress: true
install: false             # true: replace the package's shipped reference (assets/reference/<env.name>/) with this run's

hydra:
  run:
    dir: logs/train_reference/${env.name}_${seed}
  job:
    chdir: false
