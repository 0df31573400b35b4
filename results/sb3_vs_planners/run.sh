#!/usr/bin/env bash
# SB3 beside the planners on the cart-pole swing-up (results/sb3_vs_planners/README.md): the commands, in order.
#   bash results/sb3_vs_planners/run.sh            # everything: train (PPO ~26 CPU-min, SAC ~25), sweep (~25 min), report
#   bash results/sb3_vs_planners/run.sh sweep      # one part: train | sweep | report
# The PPO row is the shipped policy (soppi_gym/assets/sb3/cartpole_swingup/, made by the `train` part's first
# command into logs/train_sb3/ppo/cartpole_swingup_2M); the sweep skips finished runs, so a rerun resumes.
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
PY=${PY:-.venv/bin/python}
OUT=results/sb3_vs_planners
RUNS=${RUNS:-$OUT/runs}
PART=${1:-all}
want() { [[ $PART == all || $PART == "$1" ]]; }

if want train; then
  # PPO at rl-zoo3's values for its Bullet swing-up (sb3_hyperparams/ppo.yaml), 2 M env steps, 8 envs
  $PY -m soppi_gym.train_sb3 algo=ppo env=cartpole_swingup seed=0 total_timesteps=2000000 eval_freq=50000 \
    checkpoint_freq=500000 progress=false hydra.run.dir=logs/train_sb3/ppo/cartpole_swingup_2M
  # SAC (sb3_hyperparams/sac.yaml: rl-zoo3's swing-up values, reward clipped at -200 in training), 150k env steps
  $PY -m soppi_gym.train_sb3 algo=sac env=cartpole_swingup seed=0 progress=false \
    hydra.run.dir=logs/train_sb3/sac/cartpole_swingup_clip
fi

if want sweep; then
  common=(hydra.sweep.dir=$RUNS episode_steps=400 progress=false 'seed=range(10)')
  # the planners at the task's values (K=500, H=80) and the shipped PPO policy, sampled actions, in one sweep
  $PY -m soppi_gym -m agent=mppi,soppi,sb3 "${common[@]}"
  # the same PPO policy, deterministic (ten identical episodes: the start is always the same)
  $PY -m soppi_gym -m agent=sb3 agents.sb3.deterministic=true 'agents.sb3.label="SB3 PPO (deterministic)"' "${common[@]}"
  # SAC, sampled actions
  $PY -m soppi_gym -m agent=sb3 agents.sb3.path=logs/train_sb3/sac/cartpole_swingup_clip "${common[@]}"
fi

if want report; then
  $PY -m soppi_gym.report $RUNS --out $OUT
  $PY -m soppi_gym.experiments.learning_curves logs/train_sb3/ppo/cartpole_swingup_2M \
    logs/train_sb3/sac/cartpole_swingup_clip --out $OUT/learning_curves.png \
    --title "SB3 on the cart-pole swing-up: evaluation return"
fi
