#!/usr/bin/env bash
# MPPI and SOPPI with both update rules at K=500, 10 paired seeds, H=80, 8 s.
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
PY=${PY:-.venv/bin/python}
$PY -m soppi_gym +experiment=update_rules hydra.sweep.dir=results/update_rules/runs
# the experiment's four comparisons, plus the confound: SOPPI with Algorithm 1's update vs MPPI averaging samples
$PY -m soppi_gym.report results/update_rules/runs --out results/update_rules \
  --compare "MPPI H=80, K=500, update=noise" "MPPI H=80, K=500, update=samples" \
  --compare "SOPPI H=80, K=500, update=noise" "SOPPI H=80, K=500, update=samples" \
  --compare "SOPPI H=80, K=500, update=noise" "MPPI H=80, K=500, update=noise" \
  --compare "SOPPI H=80, K=500, update=samples" "MPPI H=80, K=500, update=samples" \
  --compare "SOPPI H=80, K=500, update=noise" "MPPI H=80, K=500, update=samples"
