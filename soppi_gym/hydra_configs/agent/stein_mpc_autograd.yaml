# stein_mpc with model gradients, as the SOPPI paper ran it ("learning rate 0.05 over 100 iterations").
# Experiments may lower the iteration count with the top-level key gradient_iterations.
defaults:
  - stein_mpc
  - _self_

name: stein_mpc
grad_mode: autograd
iterations: ${oc.select:gradient_iterations,null}
