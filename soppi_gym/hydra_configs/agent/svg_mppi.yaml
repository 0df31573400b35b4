# SVG-MPPI (Honda et al. 2024). null means the task's tuned value
# (soppi_gym/envs/defaults/<task>.py) or the planner's default.
name: svg_mppi
label: null
num_samples: null       # K of the final MPPI step
horizon: null
noise_sigma: null       # σ of the action noise, a number or one per action dim (null: the task's, else sigma_fraction × the action box's half-range)
sigma_fraction: null    # with noise_sigma null: σ as a fraction of the half-range (null: 0.5; setting it drops the task's σ)
temperature: null       # λ, fixed (null: the task's tuned λ, else adaptive: λ chosen each step from the costs)
target_ess: null        # the adaptive λ's target ESS as a fraction of the samples (null: 0.02; setting it drops the task's fixed λ)
action_low: null
action_high: null
device: cpu
dtype: float32
seed: ${seed}
update: null
grad_mode: null         # "score" (sampled, the original) or "autograd" (through the dynamics)
gradient_noise_std: null  # std of Gaussian noise added to the gradients (grad_mode=autograd only)
guide_samples: null     # samples per guide iteration (score mode)
guide_iterations: null  # L (null: 10 score / 100 autograd)
guide_step_size: null   # η (null: σ²/2 score / 0.05 autograd)
optimizer: null         # "sgd" or "adam" (null: sgd score / adam autograd)
guide_noise_sigma: null
sigma_range: null       # [lo, hi] × σ clamp of the fitted sampling std
prior_weight: null      # α of the nominal prior term
gradient_model: null         # "autograd" | "finite_difference" | "learned" (null: autograd if the model is differentiable, else finite differences)
gradient_weights: null  # the learned model's weights file (gradient_model=learned)
nthread: null           # MuJoCo rollout threads (null: the CPU cores)
reference: null         # reference policy the plan tracks: a pickle-free export folder (train_sb3's run folder), an SB3 .zip with trust_pickle=true, or false (null: the task's; walker: the shipped PPO)
reference_weight: null  # R of the tracking term (null: the task's, else 0.1)
trust_pickle: false     # true lets reference= load SB3's pickled .zip/.pkl, which runs code if crafted: only files you trust
