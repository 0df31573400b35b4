#!/usr/bin/env bash
# The particle-efficiency experiment: MPPI and SOPPI at K in {16, ..., 1000}, 10 paired seeds, H=80, 8 s.
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
PY=${PY:-.venv/bin/python}
$PY -m soppi_gym +experiment=particle_efficiency hydra.sweep.dir=results/particle_efficiency/runs
$PY -m soppi_gym.report results/particle_efficiency/runs --out results/particle_efficiency --equal-k
