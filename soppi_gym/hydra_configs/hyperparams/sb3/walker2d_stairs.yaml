# The shipped PPO reference gait (python -m soppi_gym.train_reference env=walker2d) as the SB3 row.
path: ${soppi_asset:reference/walker2d/model.zip}
label: SB3 PPO (the reference gait)
