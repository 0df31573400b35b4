# PPO hyperparameters per env config name (rl-zoo's layout: one file per algorithm, one entry per env).
# `python -m soppi_gym.train_sb3 algo=ppo env=<name>` uses the entry; the command line overrides it
# (total_timesteps=, n_envs=, normalize=, algo_kwargs={...}). Every entry says where its values come from.

cartpole_swingup:
  source: >-
    ours (the env is this project's): rl-zoo3 2.9.2's PPO values for its Bullet cart-pole swing-up
    (InvertedPendulumSwingupBulletEnv-v0: 8 envs, n_steps 2048, batch 64, gae_lambda 0.95, gamma 0.99,
    10 epochs, learning_rate 2.5e-4, clip 0.2, normalize, 2e6 env steps), θ given as (cos, sin); nothing else
    tuned. Measured here: 2 M steps in 25.7 CPU-minutes (34 min of wall clock on 2 shared cores); swings up and
    holds deterministically, sampled on 8 of 10 seeds (results/sb3_vs_planners/README.md)
  n_timesteps: 2000000
  n_envs: 8
  normalize: {norm_obs: true, norm_reward: true}
  env_wrapper: {angle_features: [2]}
  policy: MlpPolicy
  n_steps: 2048
  batch_size: 64
  gae_lambda: 0.95
  gamma: 0.99
  n_epochs: 10
  ent_coef: 0.0
  learning_rate: 2.5e-4
  clip_range: 0.2

inverted_pendulum:
  source: >-
    rl-zoo3 2.9.2's tuned PPO values for InvertedPendulum-v2 (the same task as v5); n_timesteps cut from
    1e6 to 100k
  n_timesteps: 100000
  n_envs: 1
  normalize: true
  policy: MlpPolicy
  batch_size: 64
  n_steps: 32
  gamma: 0.999
  learning_rate: 0.000222425
  ent_coef: 1.37976e-07
  clip_range: 0.4
  n_epochs: 5
  gae_lambda: 0.9
  max_grad_norm: 0.3
  vf_coef: 0.19816
