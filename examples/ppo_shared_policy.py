"""SB3 PPO with one policy shared by the UAVs, on the parameter-shared VecEnv; compares it with the planners.

Usage: python examples/ppo_shared_policy.py   (SB3_METS_EXAMPLE_STEPS=N: train N agent-steps instead of 50,000)
"""

import os

import numpy as np
from stable_baselines3 import PPO

from sb3_mets import GreedyEntropy, METSMetricsCallback, RandomPolicy, evaluate_team, make_vec_env


def coverage(policy, episodes: int = 10, seed: int = 100) -> float:
    """The mean coverage rate of ``policy`` over ``episodes`` team episodes from ``seed``."""
    results = evaluate_team(policy, make_vec_env(1, seed=seed), n_episodes=episodes, n_agents=3, seed=seed)
    return float(np.mean([r["coverage_rate"] for r in results]))


steps = int(os.environ.get("SB3_METS_EXAMPLE_STEPS", 50_000))
venv = make_vec_env(8, seed=1)  # 8 env copies x 3 UAVs = 24 slots, one policy for all
model = PPO("MlpPolicy", venv, n_steps=128, batch_size=256, seed=1, verbose=1)
model.learn(steps, callback=METSMetricsCallback(n_uavs=3))
print(
    "coverage  PPO", coverage(model), " random", coverage(RandomPolicy(venv, seed=0)), " greedy", coverage(GreedyEntropy(venv))
)
