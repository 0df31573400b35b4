# The shipped SB3 policy of the cart-pole swing-up (python -m soppi_gym.train_sb3 env=cartpole_swingup; the command
# and its training cost are in its train_result.json) as the SB3 row: agent=sb3 alone, or beside the planners in
# one sweep (python -m soppi_gym -m agent=mppi,soppi,sb3 'seed=range(10)'). Another policy: agents.sb3.path=<folder>.
path: ${soppi_asset:sb3/cartpole_swingup}  # the pickle-free export folder (policy.json, policy.pt, vecnormalize.npz)
deterministic: false    # sample the policy's actions (seeded by seed; the label says "sampled actions"): the start is
                        # always the same, so a deterministic policy would give ten identical seeds
