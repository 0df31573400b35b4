#!/usr/bin/env bash
# The walker at 10-s episodes (issue: "the walker, where a hint was"): flat ground and the unseen stairs, paired
# seeds 0-11, SOPPI and Posterior SOPPI (an extension) against MPPI at equal K (64) and at about their wall-clock
# per step (MPPI K = 192), H = 50, the shipped PPO reference gait and learned gradients, the task's tuned values
# (soppi_gym/envs/defaults/walker2d.py). 1250 steps (10 s) each: Walker2d-v5's own limit is 1000 steps, so
# env.kwargs raises it. This is CPU-hours (~70 CPU-min per seed and terrain on this machine's cores); the app skips
# finished runs, so any part resumes where it stopped:
#   bash results/walker_10s/run.sh tune               # Posterior SOPPI's ε on the tuning seed (the budget MPPI's σ and SOPPI's ε had)
#   bash results/walker_10s/run.sh sweep 0 2 4 6 8 10 # seeds, in this order: seed by seed, stairs then flat,
#   bash results/walker_10s/run.sh sweep 1 3 5 7 9 11 #   so a partial sweep has every row paired (two of these use two cores)
#   ROWS=equal_k bash results/walker_10s/run.sh sweep 1 2 3  # only the equal-K rows (ROWS=equal_time: MPPI K = 192)
#   bash results/walker_10s/run.sh report             # the reports from whatever has finished
# Records go to $RUNS (default results/walker_10s/runs, git-ignored: ~0.75 MB each, and gone on a fresh checkout).
# Each finished run also joins finished_runs.jsonl (ledger.py: its metrics and identity, one line, committed), and
# the sweep skips a run that file holds with the identity it would have, so the sweep spans sessions and machines.
source "$(dirname "$0")/../run_common.sh"
export RUNS=${RUNS:-results/walker_10s/runs}  # ledger.py reads it too
OUT=results/walker_10s
PART=${1:-report}
shift || true
common=(+experiment=paper_walker episode_steps=1250 'env.kwargs={max_episode_steps:1250}' hydra.launcher.n_jobs=1)

if [[ $PART == tune ]]; then
  # the same budget as MPPI's σ and SOPPI's ε had (3 values, tuning seed 100, 300 steps, K = 64; results/paper_walker/run.sh)
  $RUN -m soppi_gym +experiment=tune_walker agent=posterior_soppi 'agent.svgd_step_size=0.1,0.3,1.0' \
    hydra.launcher.n_jobs=1 hydra.sweep.dir=$OUT/tune_runs  # not under $RUNS: its seed-100 runs are no sweep row's
fi

# one app run (terrain seed agent K), unless the ledger holds it; its record then joins the ledger
run_once() {
  local overrides=("${common[@]}" env=$1 seed=$2 agent=$3 agent.num_samples=$4) held=0
  $PY $OUT/ledger.py has "${overrides[@]}" || held=$?
  if [[ $held == 0 ]]; then return; fi
  if [[ $held != 1 ]]; then exit "$held"; fi  # 2: the ledger is unreadable
  $RUN -m soppi_gym "${overrides[@]}" hydra.sweep.dir=$RUNS/$1
  $PY $OUT/ledger.py update
}

if [[ $PART == sweep ]]; then
  ROWS=${ROWS:-all}  # all | equal_k (MPPI, SOPPI, Posterior SOPPI at K = 64) | equal_time (MPPI at K = 192)
  for seed in "$@"; do
    for terrain in walker2d_stairs walker2d; do
      if [[ $ROWS == all || $ROWS == equal_k ]]; then
        for agent in mppi soppi posterior_soppi; do run_once $terrain "$seed" $agent 64; done
      fi
      if [[ $ROWS == all || $ROWS == equal_time ]]; then
        run_once $terrain "$seed" mppi 192
      fi
    done
  done
fi

if [[ $PART == report ]]; then
  $PY $OUT/ledger.py update  # the records under $RUNS join the ledger (summary.md's source)
  # the full reports (report.md, figures) read the records themselves: only those on this machine's disk
  # the reports' default comparisons (SOPPI against each other row); summary.py pairs the rows this page compares
  # and leaves out those not run yet
  for terrain in walker2d_stairs walker2d; do
    if compgen -G "$RUNS/$terrain/*/result.json" > /dev/null; then
      $PY -m soppi_gym.report $RUNS/$terrain --out $OUT/$terrain
    fi
  done
  RUNS=$RUNS $PY $OUT/summary.py > $OUT/summary.md   # the README's table: seeds done, MDD, falls by sign test
fi
