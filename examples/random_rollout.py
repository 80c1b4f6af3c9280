"""One random episode on METS-v1 with the PettingZoo API; prints the metrics, saves a picture."""

import matplotlib.image

from sb3_mets import parallel_env

env = parallel_env(render_mode="rgb_array")
obs, infos = env.reset(seed=42)
while env.agents:
    actions = {agent: env.action_space(agent).sample() for agent in env.agents}
    obs, rewards, terminations, truncations, infos = env.step(actions)
print(infos["uav_0"])
matplotlib.image.imsave("random_rollout.png", env.render())
print("wrote random_rollout.png")
