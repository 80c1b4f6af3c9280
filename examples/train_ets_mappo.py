"""Train ETS-MAPPO from Python in a few lines, save it, and evaluate it over team episodes.

Usage: python examples/train_ets_mappo.py   (SB3_METS_EXAMPLE_STEPS=N: train N agent-steps instead of 150,000)
"""

import os

from sb3_mets import ETSMAPPO, METSMetricsCallback, evaluate_team, make_vec_env, summarize

steps = int(os.environ.get("SB3_METS_EXAMPLE_STEPS", 150_000))  # agent-steps: 3 per env step
venv = make_vec_env(8, seed=1, algo="ets_mappo", agent_id=True)  # 8 copies x 3 UAVs, the VecEnv ETS-MAPPO reads
model = ETSMAPPO("MAPPOPolicy", venv, batch_size=1200, seed=1, verbose=1)
model.learn(steps, callback=METSMetricsCallback(n_uavs=3))
model.save("ets_mappo_metsv1.zip")

eval_env = make_vec_env(1, algo="ets_mappo", agent_id=True)
episodes = evaluate_team(model, eval_env, n_episodes=10, n_agents=3, seed=1000)
for key, (mean, std) in summarize(episodes).items():
    print(f"{key:15s} {mean:8.3f} ± {std:.3f}")
