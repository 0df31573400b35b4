# The tuning helper: `python -m soppi_gym.tune agent=mppi env=cartpole_swingup budget=30 episode_steps=300`
# (docs/tuning.md). The same agent/ and env/ groups as the experiments app (config.yaml); every trial runs one
# episode per tuning seed through that app and scores the mean of `objective`. Give every planner compared
# the same budget, seeds, episode_steps and objective (e.g. `-m agent=mppi,soppi,stein_mpc,svg_mppi`).
defaults:
  - agent: mppi
  - env: cartpole_swingup
  - optional hyperparams@agent: ${agent}/${env}
  - agent_options        # agents.<agent.name>.<key>=value, as in the app (soppi_gym/experiments/overrides.py)
  - _self_

budget: 20              # trials; each runs one episode per tuning seed (the budget: budget × seeds × episode_steps)
seeds: [100, 101]       # tuning seeds, held apart from the evaluation seeds 0-99 (refused unless allow_eval_seeds)
allow_eval_seeds: false # true: allow tuning seeds < 100 (then the tuned values have seen the evaluation seeds)
episode_steps: null     # steps of each tuning episode (null: the env's own episode length)
objective: null         # a metric of the env's (null: by env.metrics: cartpole mse_theta, return and pendulum
                        # return, walker distance, push distance_error_mm)
direction: null         # minimize | maximize (null: maximize return, length, distance, ...; minimize the rest)
# The search space: agent.<planner field>: an Optuna sweeper string, as hydra.sweeper.params takes it
# (interval(a, b), tag(log, interval(a, b)), tag(int, interval(a, b)), range(a, b), choice(x, y)) or a fixed
# value. Change one: 'params.agent.temperature="tag(log, interval(0.01, 100))"'; add one:
# '+params.agent.svgd_step_size="tag(log, interval(0.01, 5))"'; drop one: '~params.agent.sigma_fraction';
# replace all: '~params.agent' '+params.agent={svgd_step_size: "interval(0.05, 5)"}'.
params:
  agent:
    sigma_fraction: tag(log, interval(0.03, 1.0))   # σ as a fraction of the action box's half-range
    temperature: tag(log, interval(0.001, 1000.0))  # a fixed λ (cost units)
sampler: tpe            # tpe | random | grid (grid: choice() and range() dimensions only, in order)
sampler_seed: 0         # the sampler's seed (each trial's sampler is seeded from it and the trial number)
write: false            # true: write the best values into the task's soppi_gym/envs/defaults/<task>.py
write_to: null          # with write=true: rewrite this module file instead (a copy; null: the task's module)
out: tune/${hydra:runtime.choices.agent}/${env.name}  # trials, runs and tuned.json; rerun to resume
progress: true          # a progress bar over the trials

# keys the agent configs interpolate (as in config.yaml)
seed: 100               # set to each tuning seed for its episode (not a setting)
gradient_iterations: null
gradient_noise: 1.0

hydra:
  help:
    app_name: soppi-gym-tune
  run:
    dir: ${out}
  sweep:
    dir: tune
    subdir: ${hydra:runtime.choices.agent}/${env.name}
  job:
    name: tune
    chdir: false
  job_logging:
    loggers:
      soppi_gym.experiments.app:  # each episode's metrics go to the trial records, not the console
        level: WARNING
