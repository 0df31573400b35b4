#!/usr/bin/env bash
# MPPI and SOPPI with both update rules at K=500, 10 paired seeds, H=80, 8 s.
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
PY=${PY:-.venv/bin/python}
$PY -m soppi_gym +experiment=update_rules hydra.sweep.dir=results/update_rules/runs
$PY -m soppi_gym.report results/update_rules/runs --out results/update_rules
