# Gymnasium's Walker2d-v5 (MuJoCo), the paper's walker task: simulator rollouts, the walker cost (torso
# height, feet apart, forward progress) tracking the shipped PPO gait, gradients from the shipped learned
# one-step model. Metrics: walking time (the paper's), distance, return.
name: walker2d
id: Walker2d-v5
kwargs: null            # constructor arguments, e.g. env.kwargs={reset_noise_scale:0.01, max_episode_steps:2000}
metrics: walker         # walking_time, fell, distance, mean_speed, stairs_climbed, return, length, ms_per_step
cost: null              # the planning cost: 'package.module:attribute' or a _target_ node naming a Cost, a function
                        # cost(x_next [N, nx], u [N, nu]) -> [N] or a factory (null: the task's own cost)
