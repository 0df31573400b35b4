# Gymnasium's Reacher-v5 (MuJoCo), planned on simulator rollouts with the example cost reacher_cost
# (examples/own_env_costs.py; x = [qpos, qvel]). Use with --config-dir examples/conf from the repository root.
name: reacher
id: Reacher-v5
kwargs: null            # constructor arguments, e.g. env.kwargs={reset_noise_scale:0.1}
metrics: return         # return, length, ms_per_step (the task metric is examples.own_env_costs.ENV_COSTS)
cost: examples.own_env_costs:reacher_cost
