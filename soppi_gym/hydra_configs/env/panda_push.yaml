# The paper's pushing task: a Franka Panda pushes a 0.1 m block from (0.4, 0, π/5) to (0.8, 0, 0); one
# action (p, φ, ℓ) is one push executed by the arm in MuJoCo. Planned with the shipped learned push model.
name: panda_push
id: soppi_gym/PandaPush-v0
kwargs: null            # constructor arguments, e.g. env.kwargs={start_noise:[0.01,0.01,0.05], max_episode_steps:20}
metrics: push           # distance_error_mm, lateral_error_mm, angle_error_deg, overshoot_mm, return, length
cost: null              # the planning cost: 'package.module:attribute' or a _target_ node naming a Cost, a function
                        # cost(x_next [N, nx], u [N, nu]) -> [N] or a factory (null: the task's own cost)
