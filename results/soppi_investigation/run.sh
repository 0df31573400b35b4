#!/usr/bin/env bash
# Where could SOPPI beat MPPI on the cart-pole? Paired seeds (seed s = the same noise stream for both),
# K=${K:-64}, H=80, 8 s episodes, update rule "noise" for both unless stated. Every variant runs into one
# sweep folder; the report splits rows by their settings and compares each SOPPI row with the MPPI row of
# the same task. Rerunning skips finished runs.
#   bash results/soppi_investigation/run.sh && python -m soppi_gym.report results/soppi_investigation/runs --out results/soppi_investigation
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=${PY:-.venv/bin/python}
K=${K:-64}
SEEDS=${SEEDS:-range(10)}
DIR=results/soppi_investigation/runs
common=(hydra.sweep.dir=$DIR episode_steps=400 progress=false agent.num_samples=$K "seed=$SEEDS")
export OMP_NUM_THREADS=1
# 1. the defaults (M=1, ε=0.5, α=1, median bandwidth), MPPI alongside
$PY -m soppi_gym -m agent=mppi,soppi "${common[@]}"
# 2. SVGD step size ε, steps M, driving scale α, a fixed bandwidth
$PY -m soppi_gym -m agent=soppi agent.svgd_step_size=2.0,8.0 "${common[@]}"
$PY -m soppi_gym -m agent=soppi agent.svgd_steps=3 "${common[@]}"
$PY -m soppi_gym -m agent=soppi agent.likelihood_scale=5.0 "${common[@]}"
$PY -m soppi_gym -m agent=soppi agent.bandwidth=1.0 "${common[@]}"
# 3. the integrator (semi-implicit Euler: θ' depends on F within one step) and a tighter force bound
$PY -m soppi_gym -m agent=mppi,soppi "${common[@]}" \
  '+env.kwargs.params={_target_: soppi_gym.models.cartpole.CartPoleParams, integrator: semi_implicit_euler}'
$PY -m soppi_gym -m agent=mppi,soppi "${common[@]}" \
  '+env.kwargs.params={_target_: soppi_gym.models.cartpole.CartPoleParams, force_max: 5.0}'
