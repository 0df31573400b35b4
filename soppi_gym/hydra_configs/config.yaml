# The experiments app: `python -m soppi_gym agent=soppi env=cartpole_swingup seed=0`.
# Groups: agent/ (the controller; null values are the task's tuned value or the planner's default, both
# resolved in Python: soppi_gym/envs/defaults/<task>.py), env/ (the task), hyperparams/<agent>/<env> (per-env
# settings that are not planner tuning, picked from the two choices: the SB3 row's shipped policy),
# experiment/ (whole sweeps). env= also takes a registered Gymnasium id (env=Hopper-v5, env=Reacher-v5:
# soppi_gym/experiments/env_ids.py).
defaults:
  - agent: soppi
  - env: cartpole_swingup
  - optional hyperparams@agent: ${agent}/${env}
  # agents: {} — settings of one agent only, agents.<agent.name>.<key>=value (e.g. agents.sb3.path=<export folder>),
  # merged into agent when that agent runs, so planners and SB3 share a sweep (soppi_gym/experiments/overrides.py)
  - agent_options        # stored by soppi_gym.experiments.overrides.register_agent_options (importing the app)
  - _self_

seed: 0                 # seeds the env reset and the agent's random generator
episode_steps: null     # stop after this many env steps (null: the env's own episode length)
name: default           # the sweep's folder: multirun/<name>/
overwrite: false        # rerun (and replace the record) even when the folder holds this run's result.json
progress: true          # progress bar of the episode
logger: null            # SB3 logger of each step into <run folder>/logs/: stdout, csv, tensorboard, json, log, or a
                        # list (logger=[csv,tensorboard]): env/cost, time/ms_per_step, plan/ms, plan/temperature,
                        # plan/ess and SOPPI's plan/driving_step, plan/repulsive_step, plan/move (not part of the run's identity)
gradient_iterations: null  # iterations per step of the gradient baselines (*_autograd; null: their default, 100)
gradient_noise: 1.0     # std of the Gaussian noise the *_noisy agents add to every gradient (the paper's noisy trials)
objective: null         # a metric name: each job returns it as a float (for hydra/sweeper=optuna)
report:
  # pairs [row, baseline] of run labels for the one-tailed Welch tests "row better than baseline";
  # null: SOPPI vs each other planner at equal K, and SOPPI at its smallest K vs the others at their largest
  comparisons: null

hydra:
  help:
    app_name: soppi-gym
  callbacks:
    progress:
      _target_: soppi_gym.experiments.sweep_progress.SweepProgress
  # a folder that holds the record of other settings is never reused: the run goes to <folder>_1, _2, ...
  # (soppi_gym.experiments.identity); a folder with this run's record is skipped
  run:
    dir: ${soppi_run_dir:logs/${agent.name}/${env.name}_${seed}}
  sweep:
    dir: multirun/${name}
    subdir: ${soppi_sweep_subdir:${hydra:job.override_dirname}}
  job:
    name: soppi_gym
    chdir: false
    config:
      override_dirname:
        exclude_keys: [name, overwrite, progress, logger, experiment, hydra/launcher, hydra.launcher.n_jobs]
