# svg_mppi with Gaussian noise on every gradient it computes (the paper's noisy pushing trials); the std is the
# top-level key gradient_noise (config.yaml: 1.0), e.g. agent=svg_mppi_noisy gradient_noise=0.5
defaults:
  - svg_mppi_autograd
  - _self_

gradient_noise_std: ${gradient_noise}
