# soppi with Gaussian noise on every gradient it computes (the paper's noisy pushing trials); the std is the
# top-level key gradient_noise (config.yaml: 1.0), e.g. agent=soppi_noisy gradient_noise=0.5
defaults:
  - soppi
  - _self_

gradient_noise_std: ${gradient_noise}
