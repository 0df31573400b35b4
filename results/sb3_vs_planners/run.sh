#!/usr/bin/env bash
# SB3 beside the planners on the cart-pole swing-up (results/sb3_vs_planners/README.md): the commands, in order.
#   bash results/sb3_vs_planners/run.sh            # everything: train (PPO ~26 CPU-min, SAC ~25), sweep (~25 min), report
#   bash results/sb3_vs_planners/run.sh sweep      # one part: train | sweep | report | pendulum
# The SAC rows are the shipped policy (soppi_gym/assets/sb3/cartpole_swingup/, made by the `train` part's second
# command into logs/train_sb3/sac/cartpole_swingup_clip); the sweep skips finished runs, so a rerun resumes.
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
  # the planners at the task's values (K=500, H=80) and the shipped SAC policy (sampled actions), in one sweep
  $PY -m soppi_gym -m agent=mppi,soppi,sb3 "${common[@]}"
  # the same SAC policy, deterministic (ten identical episodes: the start is always the same)
  $PY -m soppi_gym -m agent=sb3 agents.sb3.deterministic=true 'agents.sb3.label="SB3 SAC (deterministic)"' \
    "${common[@]}"
  # PPO, sampled actions and deterministic
  ppo=agents.sb3.path=logs/train_sb3/ppo/cartpole_swingup_2M
  $PY -m soppi_gym -m agent=sb3 $ppo "${common[@]}"
  $PY -m soppi_gym -m agent=sb3 $ppo agents.sb3.deterministic=true 'agents.sb3.label="SB3 PPO (deterministic)"' \
    "${common[@]}"
fi

if want report; then
  sac="SB3 SAC (sampled actions)"; ppo="SB3 PPO (sampled actions)"; mppi="MPPI H=80, K=500, update=noise"
  $PY -m soppi_gym.report $RUNS --out $OUT --compare "$sac" "$mppi" --compare "$mppi" "$sac" \
    --compare "$ppo" "$mppi" --compare "$mppi" "$ppo" --compare "SOPPI H=80, K=500, update=noise" "$mppi"
  $PY -m soppi_gym.experiments.learning_curves logs/train_sb3/ppo/cartpole_swingup_2M \
    logs/train_sb3/sac/cartpole_swingup_clip --out $OUT/learning_curves.png \
    --title "SB3 on the cart-pole swing-up: evaluation return"
fi

if want pendulum; then
  # InvertedPendulum-v5: PPO at rl-zoo3's tuned values (100k steps, ~2 min) against MPPI at the task's values,
  # seeds 0-4 (Gymnasium's reset noise makes them differ), 1000 steps
  $PY -m soppi_gym.train_sb3 algo=ppo env=inverted_pendulum seed=0 eval_freq=10000 progress=false
  p=(env=inverted_pendulum hydra.sweep.dir=$OUT/pendulum_runs progress=false 'seed=range(5)')
  $PY -m soppi_gym -m agent=sb3 agents.sb3.path=logs/train_sb3/ppo/inverted_pendulum_0 "${p[@]}"
  $PY -m soppi_gym -m agent=mppi "${p[@]}"
  $PY -m soppi_gym.report $OUT/pendulum_runs --out $OUT/pendulum --no-figures
fi
