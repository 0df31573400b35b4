#!/usr/bin/env bash
# The tuned reference of results/out_of_the_box: σ (as a fraction of the action box) and a fixed λ tuned by the
# library's helper, the same budget for every planner and env: 12 trials × tuning seeds 100, 101 × the
# evaluation's episode length (Reacher 50 steps, the others 80), objective the env's return (maximised).
# Resumable (rerun: finished trials are skipped). From the repository root: bash results/out_of_the_box/tune.sh
# SOPPI on HalfCheetah was not tuned in this session: at ~3 s per step with finite-difference gradients its
# budget (12 × 2 × 80 steps) is ~1.5 h of one core; `ENVS_SOPPI="reacher half_cheetah inverted_double_pendulum"`
# runs it.
set -euo pipefail
PY=${PY:-.venv/bin/python}
ENVS_MPPI=${ENVS_MPPI:-"reacher half_cheetah inverted_double_pendulum"}
ENVS_SOPPI=${ENVS_SOPPI:-"reacher inverted_double_pendulum"}
for agent in mppi soppi; do
  extra=()
  envs=$ENVS_MPPI
  if [ "$agent" = soppi ]; then extra=(agent.gradient_model=finite_difference); envs=$ENVS_SOPPI; fi
  for env in $envs; do
    steps=80; if [ "$env" = reacher ]; then steps=50; fi
    OMP_NUM_THREADS=1 nice -n 5 "$PY" -m soppi_gym.tune --config-dir examples/conf agent=$agent env=$env budget=12 \
      'seeds=[100,101]' episode_steps=$steps agent.nthread=1 progress=false "${extra[@]}" \
      out=results/out_of_the_box/tune/$agent/$env
  done
done
