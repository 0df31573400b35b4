# Tuned for the cart-pole swing-up (the same for every planner: equal cost and tuning budget).
num_samples: 500
horizon: 80
noise_sigma: 3.0
temperature: 10.0
update: noise
