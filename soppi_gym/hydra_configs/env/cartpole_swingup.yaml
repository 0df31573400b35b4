# The paper's cart-pole swing-up (Florian's equations with friction, ±10 N, dt 0.02 s).
name: cartpole_swingup
id: soppi_gym/CartPoleSwingUp-v0
kwargs:
  episode_seconds: 10.0
metrics: cartpole       # mse_x, mse_theta, ts_x_0.25, ts_x_0.5, ts_theta_2/5/10, ms_per_step
