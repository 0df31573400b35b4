# Walker2d-v5 with unseen stairs ahead (soppi_gym/Walker2dStairs-v0, built with MjSpec): the reference gait
# and the learned model never saw them; the planners roll out on the stairs model.
name: walker2d_stairs
id: soppi_gym/Walker2dStairs-v0
kwargs: null            # step_height (0.05 m), step_depth (0.5 m), num_steps (6), stairs_start (2 m)
metrics: walker
