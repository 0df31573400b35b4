# Sourced by the results/<page>/run.sh scripts: strict mode, the repository root as the working folder, one
# thread per process (the sweeps run one job per core), the Python ($PY, default .venv/bin/python) and $RUN, the
# same Python at the lowest priority (long sweeps yield the cores to interactive work).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
export OMP_NUM_THREADS=1
PY=${PY:-.venv/bin/python}
RUN="nice -n 19 $PY"
