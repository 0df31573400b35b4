# The shipped PPO reference gait (python -m soppi_gym.train_reference env=walker2d) as the SB3 row.
path: ${soppi_asset:reference/walker2d}  # the pickle-free export folder (policy.json, policy.pt, vecnormalize.npz)
label: SB3 PPO (the reference gait)
