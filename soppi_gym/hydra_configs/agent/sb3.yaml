# A saved Stable-Baselines3 policy (e.g. from `python -m soppi_gym.train_sb3`), run through the same
# runner and metrics as the planners. Convert a trusted SB3 .zip once: python -m soppi_gym.convert_sb3 model.zip OUT
name: sb3
label: null             # null: "SB3 <ALGO>"
path: ???               # required: a pickle-free export folder (train_sb3's run folder, policy.json inside), or an SB3 .zip with trust_pickle=true
algo: null              # ppo, sac, td3, a2c, ddpg, dqn for an SB3 .zip (null: read from the zip; an export names its own)
vecnormalize: null      # statistics: a vecnormalize.npz, or SB3's .pkl with trust_pickle=true (null: the one next to path, if any)
trust_pickle: false     # true lets path/vecnormalize be SB3's pickled .zip/.pkl, which runs code if crafted: only files you trust
deterministic: true
device: cpu
seed: ${seed}
