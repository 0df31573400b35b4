# A 2-D point mass at 2.5 m/s heading straight for a circle on the line to its goal: two mirror-image routes
# (above, below), whose average drives into the circle (soppi_gym/PointMassObstacle-v0, 80 steps of 0.1 s).
name: point_mass_obstacle
id: soppi_gym/PointMassObstacle-v0
kwargs: null            # constructor arguments, e.g. env.kwargs={start_noise:0.1}
metrics: obstacle       # success, collided, time_to_goal, path_length, min_clearance, return, length, ms_per_step
cost: null              # the planning cost: 'package.module:attribute' or a _target_ node naming a Cost, a function
                        # cost(x_next [N, nx], u [N, nu]) -> [N] or a factory (null: the task's own cost)
