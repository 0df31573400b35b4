# Walker2d-v5 with unseen stairs ahead (soppi_gym/Walker2dStairs-v0, built with MjSpec): the reference gait
# and the learned model never saw them; the planners roll out on the stairs model.
name: walker2d_stairs
id: soppi_gym/Walker2dStairs-v0
kwargs: null            # step_height (0.05 m), step_depth (0.5 m), num_steps (6), stairs_start (2 m)
metrics: walker
cost: null              # the planning cost: 'package.module:attribute' or a _target_ node naming a Cost, a function
                        # cost(x_next [N, nx], u [N, nu]) -> [N] or a factory (null: the task's own cost)
