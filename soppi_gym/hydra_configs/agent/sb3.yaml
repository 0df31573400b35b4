# A saved Stable-Baselines3 model (e.g. from `python -m soppi_gym.train_sb3`), run through the same
# runner and metrics as the planners.
name: sb3
label: null             # null: "SB3 <ALGO>"
path: ???               # the model .zip (required: agent.path=...)
algo: null              # ppo, sac, td3, a2c, ddpg, dqn (null: read from the zip)
vecnormalize: null      # VecNormalize statistics (null: <path without .zip>_vecnormalize.pkl if it exists)
deterministic: true
device: cpu
seed: ${seed}
