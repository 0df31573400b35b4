# Gymnasium's InvertedPendulum-v5 (MuJoCo): planned on simulator rollouts with the shipped cost.
name: inverted_pendulum
id: InvertedPendulum-v5
kwargs: null            # constructor arguments, e.g. env.kwargs={reset_noise_scale:0.1}
metrics: pendulum       # return, length, rms_angle, max_angle, rms_slider (rad, m), ms_per_step
