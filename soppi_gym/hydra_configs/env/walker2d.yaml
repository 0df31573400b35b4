# Gymnasium's Walker2d-v5 (MuJoCo): planned on simulator rollouts with the shipped cost (walker2d_forward).
name: walker2d
id: Walker2d-v5
kwargs: null            # constructor arguments, e.g. env.kwargs={reset_noise_scale:0.1}
metrics: return         # return, length, ms_per_step
