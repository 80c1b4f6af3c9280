"""SB3 PPO with one policy shared by the UAVs, on the SuperSuit VecEnv; compares it with the planners."""

import numpy as np
from stable_baselines3 import PPO

from sb3_mets.common.callbacks import METSMetricsCallback
from sb3_mets.envs import make_vec_env
from sb3_mets.heuristics import GreedyEntropy, RandomPolicy


def evaluate(policy, episodes: int = 10, seed: int = 100) -> float:
    venv = make_vec_env(1, seed=seed)
    obs, covered = venv.reset(), []
    while len(covered) < episodes:
        actions, _ = policy.predict(obs, deterministic=True)
        obs, _, dones, infos = venv.step(actions)
        if dones[0]:
            covered.append(infos[0]["coverage_rate"])
    return float(np.mean(covered))


venv = make_vec_env(8, seed=1)
model = PPO("MlpPolicy", venv, n_steps=128, batch_size=256, seed=1, verbose=1)
model.learn(50_000, callback=METSMetricsCallback(n_uavs=3))
print(
    "coverage  PPO", evaluate(model), " random", evaluate(RandomPolicy(venv, seed=0)), " greedy", evaluate(GreedyEntropy(venv))
)
