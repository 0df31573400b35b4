# `python -m soppi_gym.train_dynamics env=walker2d num_steps=50000`: record simulator transitions,
# train the recurrent one-step model used for gradients (gradient_model=learned), report its held-out
# one-step error against the zero-change baseline, and save dynamics.pt + train_result.json.
defaults:
  - env: inverted_pendulum
  - _self_

num_steps: 20000        # transitions recorded with `policy`
policy: random          # "random" (smoothed uniform actions), or a saved SB3 policy: a pickle-free export folder (train_sb3's run folder), or an SB3 .zip with trust_pickle=true
trust_pickle: false     # true lets policy= be SB3's pickled .zip/.pkl, which runs code if crafted: only files you trust
policy_noise: 0.1       # std of Gaussian noise added to a policy's actions (in action-range units)
random_steps: 0         # extra transitions with random actions (to mix random and policy data)
action_smoothing: 0.8   # s of the random actions a_t = s a_{t-1} + sqrt(1-s²) ξ
history: 4              # longest (x, u) history the GRU is trained on (windows of 1..history)
hidden_size: 128
num_layers: 1
cell: gru               # gru or lstm
epochs: 30
batch_size: 256
learning_rate: 0.001
held_out: 0.2           # fraction of episodes kept out of training for the reported error
seed: 0
workers: 1              # processes collecting the data in parallel (each with its own env and seeds)
out: null               # the weights file (null: dynamics.pt in the run folder)
progress: true

hydra:
  run:
    dir: logs/train_dynamics/${env.name}_${seed}
  job:
    chdir: false
