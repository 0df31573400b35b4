# Posterior SOPPI: AN EXTENSION, not the paper's SOPPI (agent=soppi is Algorithm 1). MPPI whose K sampled
# sequences are moved by M SVGD iterations towards the MPPI posterior exp(-S/λ)·N(U, σ²), every timestep at
# once (soppi_gym/core/posterior_soppi.py, docs/soppi.md). null means the task's tuned value
# (soppi_gym/envs/defaults/<task>.py) or the planner's default.
name: posterior_soppi
label: null             # the row name in reports (null: "Posterior SOPPI (ext.) H=…, K=…, …")
num_samples: null       # K
horizon: null           # H
noise_sigma: null       # σ of the action noise, a number or one per action dim (null: the task's, else sigma_fraction × the action box's half-range)
sigma_fraction: null    # with noise_sigma null: σ as a fraction of the half-range (null: 0.5; setting it drops the task's σ)
temperature: null       # λ, fixed (null: the task's tuned λ, else adaptive: λ chosen each step from the costs); also the score's 1/λ
target_ess: null        # the adaptive λ's target ESS as a fraction of the samples (null: 0.02; setting it drops the task's fixed λ)
action_low: null        # bounds (null: the env's action space)
action_high: null
device: cpu
dtype: float32
seed: ${seed}
update: null            # "noise" (u* = U + Σ w (ε + Δ), Δ the SVGD displacement) or "samples" (u* = Σ w v)
compile: null           # torch.compile the final rollout and costs (MPPI's program); the gradient and kernel stay eager
svgd_steps: null        # M, SVGD iterations per control step (each one forward + adjoint pass over the horizon)
svgd_step_size: null    # ε, dimensionless: v ← v + ε σ² φ
bandwidth: null         # RBF bandwidth h of the per-timestep kernel (null: median heuristic per timestep)
median_subsample: null  # particles the median heuristic looks at
repulsion: null         # weight of SVGD's repulsive term (null: 1, SVGD; 0: the kernel-smoothed score alone, an ablation)
gradient_noise_std: null  # std of Gaussian noise added to every gradient ∇S (the paper's noisy trials)
kernel: null            # "exact" ([B, K, K] blocks) or "binned" (1-D actions, O(H (K + bins)))
kernel_bins: null       # grid points of the binned kernel
kernel_elements: null   # the exact kernel's buffer in elements: B = kernel_elements // K² timesteps per batch
gradient_model: null    # "autograd" | "finite_difference" | "learned" (null: autograd if the model is differentiable, else finite differences)
gradient_weights: null  # the learned model's weights file (gradient_model=learned)
nthread: null           # MuJoCo rollout threads (null: the CPU cores)
reference: null         # reference policy the plan tracks: a pickle-free export folder (train_sb3's run folder), an SB3 .zip with trust_pickle=true, or false (null: the task's; walker: the shipped PPO)
reference_weight: null  # R of the tracking term (null: the task's, else 0.1)
trust_pickle: false     # true lets reference= load SB3's pickled .zip/.pkl, which runs code if crafted: only files you trust
