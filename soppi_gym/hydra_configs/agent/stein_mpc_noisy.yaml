# stein_mpc with Gaussian noise on every gradient it computes (the paper's noisy pushing trials); the std is the
# top-level key gradient_noise (config.yaml: 1.0), e.g. agent=stein_mpc_noisy gradient_noise=0.5
defaults:
  - stein_mpc_autograd
  - _self_

gradient_noise_std: ${gradient_noise}
