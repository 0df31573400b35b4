#!/bin/bash
# The commands behind results/point_mass_obstacle/ (README.md), in the order they ran; ~25 min on 2 shared cores.
# Run from the repository root: bash results/point_mass_obstacle/run.sh
set -euo pipefail
export OMP_NUM_THREADS=1
PY=".venv/bin/python"
LAUNCH="progress=false hydra/launcher=joblib hydra.launcher.n_jobs=1"
SEEDS10="seed=0,1,2,3,4,5,6,7,8,9"
TUNING_SEEDS="[100,101,102,103,104,105,106,107]"

# 1. Hand-set values first (σ = 0.5, λ = 1; SOPPI at its config default ε = 0.5), 5 seeds.
#    (They ran when these were the module's values; a user's noise_sigma displaces the tuned sigma_fraction.)
for env in point_mass_obstacle point_mass_gap; do
  $PY -m soppi_gym -m agent=mppi,stein_mpc,svg_mppi env=$env agent.num_samples=8,32,128 seed=0,1,2,3,4 \
    agent.noise_sigma=0.5 name=pmo_hand_$env $LAUNCH
  $PY -m soppi_gym -m agent=soppi env=$env agent.num_samples=8,32,128 seed=0,1,2,3,4 \
    agent.noise_sigma=0.5 agent.svgd_step_size=0.5 name=pmo_hand_$env $LAUNCH
done

# 2. SOPPI's step size ε on tuning seeds (K = 32, σ = 0.5), and MPPI on the same seeds.
for env in point_mass_obstacle point_mass_gap; do
  $PY -m soppi_gym -m agent=soppi env=$env agent.num_samples=32 agent.svgd_step_size=0.01,0.03,0.1,0.5 \
    agent.noise_sigma=0.5 seed=100,101,102,103,104,105,106,107 name=pmo_eps_$env $LAUNCH
  $PY -m soppi_gym -m agent=mppi env=$env agent.num_samples=32 agent.noise_sigma=0.5 \
    seed=100,101,102,103,104,105,106,107 name=pmo_eps_$env $LAUNCH
  # Posterior SOPPI (an extension; ε a multiple of σ²) with the same budget: 4 values, K = 32, σ = 0.5
  $PY -m soppi_gym -m agent=posterior_soppi env=$env agent.num_samples=32 agent.svgd_step_size=0.03,0.1,0.3,1.0 \
    agent.noise_sigma=0.5 seed=100,101,102,103,104,105,106,107 name=pmo_eps_$env $LAUNCH
  $PY -m soppi_gym.report multirun/pmo_eps_$env --out results/point_mass_obstacle/eps_scan_${env#point_mass_} --no-figures
done

# 3. σ per planner: a grid over sigma_fraction at K = 32 on 8 tuning seeds, objective success. (It ran with
#    write=true on the single obstacle; every planner's best was σ = 1.0, which soppi_gym/envs/defaults/
#    point_mass_obstacle.py now holds in its table, as shipped modules keep the generated block empty. The sweep
#    of step 4 ran with the generated values, sigma_fraction = 1.0: the same σ, bit-identical episodes.)
for env in point_mass_obstacle point_mass_gap; do
  $PY -m soppi_gym.tune -m agent=mppi,soppi,stein_mpc,svg_mppi env=$env agent.num_samples=32 budget=7 \
    "seeds=$TUNING_SEEDS" objective=success sampler=grid progress=false '~params.agent' \
    '+params.agent={sigma_fraction: "choice(0.1, 0.2, 0.35, 0.5, 0.7, 1.0, 1.4)"}'
  # (trials, runs and tuned.json in tune/<agent>/<env>/; results/point_mass_obstacle/tune/ keeps the obstacle's)
  # Posterior SOPPI, added later, on the same grid at its chosen ε = 0.03 (not written: its best, σ = 0.35, is in
  # the defaults module's POSTERIOR_SOPPI table)
  $PY -m soppi_gym.tune -m agent=posterior_soppi env=$env agent.num_samples=32 budget=7 \
    "seeds=$TUNING_SEEDS" objective=success sampler=grid progress=false '~params.agent' \
    '+params.agent={sigma_fraction: "choice(0.1, 0.2, 0.35, 0.5, 0.7, 1.0, 1.4)"}'
done

# 4. The comparison with the tuned σ: K = 8 … 256, 10 paired seeds, and its reports.
for env in point_mass_obstacle point_mass_gap; do
  $PY -m soppi_gym -m agent=mppi,soppi,stein_mpc,svg_mppi,posterior_soppi env=$env agent.num_samples=8,16,32,64,128,256 \
    $SEEDS10 name=$env $LAUNCH
done
$PY -m soppi_gym.report multirun/point_mass_obstacle --out results/point_mass_obstacle
$PY -m soppi_gym.report multirun/point_mass_gap --out results/point_mass_obstacle/gap

# 5. SOPPI with larger steps at small K (tuned σ): does the SVGD move help where samples are few?
for env in point_mass_obstacle point_mass_gap; do
  $PY -m soppi_gym -m agent=soppi env=$env agent.num_samples=8,16 agent.svgd_step_size=0.1,0.5 $SEEDS10 \
    name=pmo_eps2_$env $LAUNCH
done

# 6. σ or planner? Posterior SOPPI at every planner's σ = 1.0, and MPPI at Posterior SOPPI's σ = 0.35, K = 8 … 256
for env in point_mass_obstacle point_mass_gap; do
  $PY -m soppi_gym -m agent=posterior_soppi,mppi env=$env agent.num_samples=8,16,32,64,128,256 agent.noise_sigma=1.0,0.35 \
    $SEEDS10 name=pmo_sigma_$env $LAUNCH
done
# ... and the repulsion or the gradient? Posterior SOPPI without SVGD's repulsive term (repulsion=0: each sample moved
# by its neighbours' kernel-averaged score), at its own σ = 0.35, into the same folders
for env in point_mass_obstacle point_mass_gap; do
  $PY -m soppi_gym -m agent=posterior_soppi env=$env agent.num_samples=8,16,32,64,128,256 agent.repulsion=0.0 \
    $SEEDS10 name=pmo_sigma_$env $LAUNCH
done
# paired comparisons at each K: the posterior against MPPI at its σ and at MPPI's σ, and with against without repulsion
compare=()
for k in 8 16 32 64 128 256; do
  post="Posterior SOPPI (ext.) H=20, K=$k, update=noise, noise_sigma=0.35"
  compare+=(--compare "$post" "MPPI H=20, K=$k, update=noise, noise_sigma=0.35"
            --compare "$post" "MPPI H=20, K=$k, update=noise, noise_sigma=1.0"
            --compare "$post" "Posterior SOPPI (ext.) H=20, K=$k, update=noise, repulsion=0.0")
done
$PY -m soppi_gym.report multirun/pmo_sigma_point_mass_obstacle --out results/point_mass_obstacle/sigma --no-figures \
  "${compare[@]}"
$PY -m soppi_gym.report multirun/pmo_sigma_point_mass_gap --out results/point_mass_obstacle/sigma_gap --no-figures \
  "${compare[@]}"

# 7. The figure of the samples at t = 0.
$PY results/point_mass_obstacle/figure.py
