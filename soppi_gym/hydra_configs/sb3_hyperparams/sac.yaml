# SAC hyperparameters per env config name (rl-zoo's layout: one file per algorithm, one entry per env).
# `python -m soppi_gym.train_sb3 algo=sac env=<name>` uses the entry; the command line overrides it
# (total_timesteps=, n_envs=, normalize=, algo_kwargs={...}). Every entry says where its values come from.

cartpole_swingup:
  source: >-
    ours (the env is this project's): rl-zoo3 2.9.2's SAC values for its Bullet cart-pole swing-up
    (InvertedPendulumSwingupBulletEnv-v0: learning_rate 7.3e-4, buffer 300k, batch 256, gamma 0.98, tau 0.02,
    train_freq 8, gradient_steps 8) with a [256, 256] net instead of [400, 300] and no gSDE, 2 envs, the reward
    normalised, θ given as (cos, sin) and the training reward clipped at -200 (a run-away cart's cost is
    unbounded; the evaluations and metrics see the env's own reward). Tuning budget: 3 runs of 150k env steps
    (without the clip: swings up, does not hold; with gSDE and log_std_init -3 as rl-zoo: no swing-up by 110k;
    this entry: swings up and holds by 70k). 150k env steps in 22.0 CPU-minutes (23.4 min of wall clock on 2
    shared cores). The shipped policy (soppi_gym/assets/sb3/cartpole_swingup/; results/sb3_vs_planners/README.md)
  n_timesteps: 150000
  n_envs: 2
  normalize: {norm_obs: true, norm_reward: true}
  env_wrapper: {angle_features: [2], clip_reward: {min_reward: -200.0}}
  policy: MlpPolicy
  learning_rate: 7.3e-4
  buffer_size: 300000
  batch_size: 256
  ent_coef: auto
  gamma: 0.98
  tau: 0.02
  train_freq: 8
  gradient_steps: 8
  learning_starts: 5000
  policy_kwargs: {net_arch: [256, 256]}

inverted_pendulum:
  source: >-
    rl-zoo3 2.9.2's SAC defaults for the MuJoCo envs (its mujoco-defaults: learning_starts 10000, SB3's
    defaults otherwise); rl-zoo has no SAC entry of its own for InvertedPendulum. n_timesteps cut from 1e6
    to 30k (the task is solved well before)
  n_timesteps: 30000
  n_envs: 1
  normalize: false
  policy: MlpPolicy
  learning_starts: 10000
