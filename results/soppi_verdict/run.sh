#!/usr/bin/env bash
# "Does SOPPI beat MPPI?" (results/soppi_verdict/README.md): every command behind its tables, in order.
#   bash results/soppi_verdict/run.sh            # everything (~35 CPU-minutes, one process at a time)
#   bash results/soppi_verdict/run.sh scaled     # one part: move | cartpole_8s | scaled | push | posterior | tables
# The new runs go to $RUNS (default results/soppi_verdict/runs, git-ignored: run records are not committed);
# the app skips finished runs, so a rerun resumes. Everything else on the page is read from committed reports
# (results/*/report.md) and records (results/out_of_the_box/runs) by tables.py; the commands that made those are
# in each folder's run.sh.
source "$(dirname "$0")/../run_common.sh"
RUNS=${RUNS:-results/soppi_verdict/runs}
OUT=results/soppi_verdict
PART=${1:-all}
want() { [[ $PART == all || $PART == "$1" ]]; }
c8=(hydra.sweep.dir=$RUNS/cartpole_8s episode_steps=400 progress=false 'seed=range(10)')  # the 8-s cart-pole sweep

if want move; then
  # SVGD's moves against σ and what the one-step score is made of: the real SOPPIAgent on the cart-pole,
  # seeds 0-2, 150 steps, probes of the variants at K = 64 and 500 (~5 CPU-min)
  $RUN $OUT/move_scale.py --out $RUNS/move_scale.json > /dev/null
  $PY $OUT/move_scale.py --out $RUNS/move_scale.json --tables > $OUT/move_scale.md
fi

if want cartpole_8s; then
  # 8-s cart-pole episodes, seeds 0-9, beside the committed particle_efficiency / soppi_investigation rows:
  # MPPI at K = 64 with σ ∈ {1.5, 3, 5, 8} N (σ = 3 reproduces the committed MPPI K = 64 row bit for bit; the
  # others give MPPI's σ a budget like the six SOPPI settings of soppi_investigation) and MPPI at K = 16384
  # (43-44 ms per step in results/benchmarks, about SOPPI's at K = 64-100 and under half of it at K = 500)
  $RUN -m soppi_gym -m agent=mppi agent.num_samples=64 agent.noise_sigma=1.5,3.0,5.0,8.0 "${c8[@]}"
  $RUN -m soppi_gym -m agent=mppi agent.num_samples=16384 "${c8[@]}"
  # Posterior SOPPI (an extension: SVGD on the MPPI posterior of whole sequences) at K = 64, paired with MPPI K = 64
  # (ε = 0.3, its config default: the first measurement; the posterior part adds the cart-pole's ε)
  $RUN -m soppi_gym -m agent=posterior_soppi agent.num_samples=64 agent.svgd_step_size=0.3 "${c8[@]}"
  $PY -m soppi_gym.report $RUNS/cartpole_8s --out $OUT/cartpole_8s --no-figures
fi

if want scaled; then
  # SVGD moves scaled up to σ (ε = 50; α = 300, i.e. εα = 150), K = 64, 4-s episodes (200 steps, to fit the
  # CPU budget), seeds 0-9, each SOPPI row paired with MPPI under the same update rule
  sc=(hydra.sweep.dir=$RUNS/scaled episode_steps=200 progress=false agent.num_samples=64 'seed=range(10)')
  $RUN -m soppi_gym -m agent=mppi agent.update=noise,samples "${sc[@]}"
  $RUN -m soppi_gym -m agent=soppi agent.svgd_step_size=50.0 agent.update=noise,samples "${sc[@]}"
  $RUN -m soppi_gym -m agent=soppi agent.likelihood_scale=300.0 agent.update=noise "${sc[@]}"
  # (the report labels a row by the settings that tell it apart: the ε = 50 `samples` row is
  # "SOPPI H=80, K=64, update=samples", the only SOPPI row with that rule)
  $PY -m soppi_gym.report $RUNS/scaled --out $OUT/scaled --no-figures \
    --compare "SOPPI H=80, K=64, update=noise, svgd_step_size=50.0" "MPPI H=80, K=64, update=noise" \
    --compare "SOPPI H=80, K=64, update=samples" "MPPI H=80, K=64, update=samples" \
    --compare "SOPPI H=80, K=64, update=noise, likelihood_scale=300.0" "MPPI H=80, K=64, update=noise" \
    --compare "SOPPI H=80, K=64, update=samples" "SOPPI H=80, K=64, update=noise, svgd_step_size=50.0" \
    --compare "MPPI H=80, K=64, update=noise" "MPPI H=80, K=64, update=samples"
fi

if want push; then
  # the pushing task (Table II's setting): MPPI at K = 3000, about SOPPI K = 1000's time per step by the committed
  # sweep's times (MPPI 23 ms at K = 1000 and 500 ms at K = 16000, linear in K; SOPPI 83 ms), 20 seeds
  $RUN -m soppi_gym +experiment=paper_push agent=mppi agent.num_samples=3000 hydra.launcher.n_jobs=1 \
    hydra.sweep.dir=$RUNS/push
  $PY -m soppi_gym.report $RUNS/push --out $OUT/push --no-figures
fi

if want posterior; then
  # Posterior SOPPI (an extension) with a tuning budget like SOPPI's on each task, then its rows beside MPPI's.
  # Cart-pole, 8 s, seeds 0-9 (chosen on the evaluation seeds, as MPPI's σ and SOPPI's settings were here): ε of
  # 0.03 and 0.1 beside the default 0.3 at K = 64, then the best at K = 500 paired with the Table I rows (~15 CPU-min)
  $RUN -m soppi_gym -m agent=posterior_soppi agent.num_samples=64 agent.svgd_step_size=0.03,0.1 "${c8[@]}"
  # (best: 0.03, now the cart-pole's POSTERIOR_SOPPI) at K = 500, paired with MPPI at K = 500 (Table I's K)
  $RUN -m soppi_gym -m agent=mppi,posterior_soppi agent.num_samples=500 "${c8[@]}"
  cp_post="Posterior SOPPI (ext.) H=80, K=64, update=noise"
  $PY -m soppi_gym.report $RUNS/cartpole_8s --out $OUT/cartpole_8s --no-figures \
    --compare "$cp_post, svgd_step_size=0.03" "MPPI H=80, K=64, update=noise, noise_sigma=3.0" \
    --compare "$cp_post, svgd_step_size=0.1" "MPPI H=80, K=64, update=noise, noise_sigma=3.0" \
    --compare "$cp_post, svgd_step_size=0.3" "MPPI H=80, K=64, update=noise, noise_sigma=3.0" \
    --compare "Posterior SOPPI (ext.) H=80, K=500, update=noise" "MPPI H=80, K=500, update=noise" \
    --compare "$cp_post, svgd_step_size=0.03" "MPPI H=80, K=16384, update=noise"
  # pushing: ε over 3 values on the tuning seeds 100-103 (SOPPI's budget), then the 20 evaluation seeds at the best
  $RUN -m soppi_gym +experiment=tune_push agent=posterior_soppi agent.svgd_step_size=0.03,0.1,0.3 \
    hydra.launcher.n_jobs=1 hydra.sweep.dir=$RUNS/push_tune
  $PY -m soppi_gym.report $RUNS/push_tune --out $OUT/push_tune --no-figures
  # (best: 0.03, in soppi_gym/envs/defaults/panda_push.py) the 20 pushes at K = 1000, paired with MPPI and SOPPI
  # rerun into the same folder as MPPI K = 3000 (~15 CPU-min on a loaded machine)
  $RUN -m soppi_gym +experiment=paper_push agent=mppi,soppi,posterior_soppi hydra.launcher.n_jobs=1 \
    hydra.sweep.dir=$RUNS/push
  $PY -m soppi_gym.report $RUNS/push --out $OUT/push --no-figures \
    --compare "Posterior SOPPI (ext.) H=10, K=1000, update=noise" "MPPI H=10, K=1000, update=noise" \
    --compare "SOPPI H=10, K=1000, update=noise" "MPPI H=10, K=1000, update=noise" \
    --compare "Posterior SOPPI (ext.) H=10, K=1000, update=noise" "MPPI H=10, K=3000, update=noise"
  # the moves per step against σ and the p-values the reports round to 1, from the records
  RUNS=$RUNS $PY $OUT/posterior_extras.py > $OUT/posterior_extras.md
fi

if want tables; then
  $PY $OUT/tables.py > $OUT/tables.md
fi
