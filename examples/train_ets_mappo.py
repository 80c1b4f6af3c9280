"""Train ETS-MAPPO from Python in a few lines, save it, and evaluate it over team episodes."""

from sb3_mets.common.callbacks import METSMetricsCallback
from sb3_mets.common.runs import evaluate_team, summarize
from sb3_mets.envs import make_vec_env
from sb3_mets.mappo import ETSMAPPO

venv = make_vec_env(8, seed=1, obs_type="dict", gcla=True, agent_id=True)  # 8 copies x 3 UAVs
model = ETSMAPPO("MAPPOPolicy", venv, batch_size=1200, seed=1, verbose=1)
model.learn(150_000, callback=METSMetricsCallback(n_uavs=3))  # agent-steps: 50,000 env steps
model.save("ets_mappo_metsv1.zip")

eval_env = make_vec_env(1, obs_type="dict", gcla=True, agent_id=True)
episodes = evaluate_team(model, eval_env, n_episodes=10, n_agents=3, seed=1000)
for key, (mean, std) in summarize(episodes).items():
    print(f"{key:15s} {mean:8.3f} ± {std:.3f}")
