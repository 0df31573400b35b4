# MPPI (Williams et al.). null means the task's tuned value
# (soppi_gym/envs/defaults/<task>.py) or the planner's default.
name: mppi
label: null             # the row name in reports (null: "<Planner> H=…, K=…, update=…")
num_samples: null       # K
horizon: null           # H
noise_sigma: null       # σ of the action noise, a number or one per action dim (null: the task's, else sigma_fraction × the action box's half-range)
sigma_fraction: null    # with noise_sigma null: σ as a fraction of the half-range (null: 0.5; setting it drops the task's σ)
temperature: null       # λ, fixed (null: the task's tuned λ, else adaptive: λ chosen each step from the costs)
target_ess: null        # the adaptive λ's target ESS as a fraction of the samples (null: 0.02; setting it drops the task's fixed λ)
action_low: null        # bounds (null: the env's action space)
action_high: null
device: cpu
dtype: float32
seed: ${seed}
update: null            # "noise" (u* = U + Σ w ε) or "samples" (u* = Σ w v)
compile: null           # torch.compile the hot loop (MPPI: the horizon's rollout and costs; SOPPI: programs of compile_timesteps timesteps, use with kernel=binned; ~1 min per new shape)
nthread: null           # MuJoCo rollout threads (null: the CPU cores)
reference: null         # reference policy the plan tracks: a pickle-free export folder (train_sb3's run folder), an SB3 .zip with trust_pickle=true, or false (null: the task's; walker: the shipped PPO)
reference_weight: null  # R of the tracking term (null: the task's, else 0.1)
trust_pickle: false     # true lets reference= load SB3's pickled .zip/.pkl, which runs code if crafted: only files you trust
