import sys, json, math, numpy as np, torch, gymnasium as gym
import soppi_gym
from soppi_gym.agents import make_agent
from soppi_gym.experiments import cartpole_metrics, run_episode
torch.set_num_threads(1)
extra = json.loads(sys.argv[1]); seed = int(sys.argv[2])
env = gym.make("soppi_gym/CartPoleSwingUp-v0")
agent = make_agent("svg_mppi", env, seed=seed, grad_mode="autograd", guide_iterations=10, **extra)
sig = []
class Rec:
    def predict(self, obs, state=None, episode_start=None, deterministic=False):
        out = agent.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)
        sig.append(float(agent.last_diagnostics.extras["sampling_sigma"].mean()))
        return out
ep = run_episode(Rec(), env, max_steps=400, seed=seed)
m = cartpole_metrics(ep.states, 0.02)
print(extra, seed, {k: (round(v, 3) if v else v) for k, v in m.items()}, "x@2,4,6,8", [round(float(ep.states[i, 0]), 2) for i in (100, 200, 300, 400)], "mean sigma", round(np.mean(sig), 2), round(np.mean(sig[150:]), 2), flush=True)
