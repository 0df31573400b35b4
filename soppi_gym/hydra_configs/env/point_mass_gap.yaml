# The harder point-mass variant: three circles across the arena leave two mirrored gaps 0.25 m wide
# (soppi_gym/PointMassGap-v0, 80 steps of 0.1 s).
name: point_mass_gap
id: soppi_gym/PointMassGap-v0
kwargs: null            # constructor arguments, e.g. env.kwargs={start_noise:0.1}
metrics: obstacle       # success, collided, time_to_goal, path_length, min_clearance, return, length, ms_per_step
cost: null              # the planning cost: 'package.module:attribute' or a _target_ node naming a Cost, a function
                        # cost(x_next [N, nx], u [N, nu]) -> [N] or a factory (null: the task's own cost)
