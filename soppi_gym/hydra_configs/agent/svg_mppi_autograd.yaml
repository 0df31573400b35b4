# svg_mppi with model gradients, as the SOPPI paper ran it ("learning rate 0.05 over 100 iterations").
# Experiments may lower the iteration count with the top-level key gradient_iterations.
defaults:
  - svg_mppi
  - _self_

name: svg_mppi
grad_mode: autograd
guide_iterations: ${oc.select:gradient_iterations,null}
