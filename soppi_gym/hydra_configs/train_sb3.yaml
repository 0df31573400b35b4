# `python -m soppi_gym.train_sb3 algo=sac env=cartpole_swingup`: train a Stable-Baselines3
# policy on one of the app's envs with rl-zoo's conventions, into logs/train_sb3/<algo>/<env>_<seed>/:
# the pickle-free export (policy.json, policy.pt, vecnormalize.npz) for `python -m soppi_gym agent=sb3
# agent.path=<run folder>` (and best/ for the best evaluation), SB3's own model.zip / model_vecnormalize.pkl
# (pickled: they load only with trust_pickle=true), checkpoints/, monitor/ (Monitor CSVs), eval/
# (EvalCallback's evaluations.npz), tensorboard/, learning_curve.csv and train_result.json.
defaults:
  - env: cartpole_swingup
  - _self_

algo: sac               # a2c, ddpg, ppo, sac, td3 (files in sb3_hyperparams/: ppo, sac)
hyperparams: null       # null: the entry for env.name in hydra_configs/sb3_hyperparams/<algo>.yaml (rl-zoo's layout);
                        # or a whole entry here (n_timesteps, n_envs, normalize, env_wrapper, policy, algorithm args)
algo_kwargs: null       # overrides of the entry's algorithm arguments (e.g. {learning_rate: 3e-4, batch_size: 128})
total_timesteps: null   # env steps to train (null: the entry's n_timesteps)
n_envs: null            # parallel training envs (null: the entry's)
normalize: null         # VecNormalize: true/false or {norm_obs: .., norm_reward: ..} (null: the entry's)
vec_env: dummy          # dummy (one process) or subproc (one process per env)
seed: 0
device: cpu
torch_threads: 1        # torch threads of the learner (null: torch's default)
eval_freq: 10000        # env steps between evaluations on a separate env (EvalCallback; 0: none)
eval_episodes: 1        # episodes per evaluation
eval_deterministic: true
checkpoint_freq: 50000  # env steps between checkpoints (0: none)
tensorboard: true       # TensorBoard logs in tensorboard/ (tensorboard --logdir logs/train_sb3)
final_eval_episodes: 5  # episodes of the exported policy after training, reported in train_result.json
progress: true          # SB3's progress bar

hydra:
  run:
    dir: logs/train_sb3/${algo}/${env.name}_${seed}
  job:
    chdir: false
