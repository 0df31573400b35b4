# Tuned for the pushing task (+experiment=tune_push: seeds 100-103, 20 pushes, mean end distance error):
# guide_step_size 0.01 -> 8.5 mm, 0.05 (the default) -> 5.4 mm, 0.2 -> 3.6 mm. The shared σ, λ, K and H
# come from the task (soppi_gym/envs/panda_push.py: PANDA_PUSH_HYPERPARAMETERS).
guide_step_size: 0.2
