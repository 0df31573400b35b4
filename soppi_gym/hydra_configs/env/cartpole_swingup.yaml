# The paper's cart-pole swing-up (Florian's equations with friction, ±10 N, dt 0.02 s).
name: cartpole_swingup
id: soppi_gym/CartPoleSwingUp-v0
kwargs:
  episode_seconds: 10.0
metrics: cartpole       # mse_x, mse_theta, ts_x_0.25, ts_x_0.5, ts_theta_2/5/10, ms_per_step
cost: null              # the planning cost: 'package.module:attribute' or a _target_ node naming a Cost, a function
                        # cost(x_next [N, nx], u [N, nu]) -> [N] or a factory (null: the task's own cost)
