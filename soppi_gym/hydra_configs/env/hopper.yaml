# Gymnasium's Hopper-v5 (MuJoCo): planned on simulator rollouts with the shipped cost (hopper_forward).
name: hopper
id: Hopper-v5
kwargs: null            # constructor arguments, e.g. env.kwargs={reset_noise_scale:0.1}
metrics: return         # return, length, ms_per_step
cost: null              # the planning cost: 'package.module:attribute' or a _target_ node naming a Cost, a function
                        # cost(x_next [N, nx], u [N, nu]) -> [N] or a factory (null: the task's own cost)
