# `python -m soppi_gym.train_sb3 env=cartpole_swingup algo=ppo total_timesteps=100000`: train an SB3
# policy on one of the app's envs and save it into the run folder: the pickle-free export (policy.json,
# policy.pt, vecnormalize.npz) for `python -m soppi_gym agent=sb3 agent.path=<run folder>`, SB3's own
# model.zip / model_vecnormalize.pkl (pickled: they load only with trust_pickle=true), and train_result.json.
defaults:
  - env: cartpole_swingup
  - _self_

algo: ppo               # a2c, ddpg, dqn, ppo, sac, td3
total_timesteps: 100000
seed: 0
n_envs: 1               # parallel envs (DummyVecEnv)
normalize: true         # VecNormalize observations (the statistics are saved with the policy)
device: cpu
policy: MlpPolicy
algo_kwargs: null       # passed to the algorithm (e.g. {n_steps: 512, batch_size: 64})
eval_episodes: 5        # deterministic evaluation episodes after training
progress: true

hydra:
  run:
    dir: logs/train_sb3/${algo}/${env.name}_${seed}
  job:
    chdir: false
