# `python -m soppi_gym.train_reference env=walker2d`: train the SB3 PPO reference gait the walker task
# tracks, evaluate it, and install model.zip, model_vecnormalize.pkl and train_result.json into the package
# (soppi_gym/assets/reference/<env.name>/), where the walker agents load it by default.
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
install: true              # copy the files into soppi_gym/assets/reference/<env.name>/

hydra:
  run:
    dir: logs/train_reference/${env.name}_${seed}
  job:
    chdir: false
