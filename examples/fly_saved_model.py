"""Load a saved ETS-MAPPO .zip, fly one episode on the PettingZoo env, and write it as an animated GIF.

Usage: python examples/fly_saved_model.py path/to/model.zip [out.gif]
(e.g. trained_agents/ets_mappo/METS-v1_1/METS-v1.zip, or the ets_mappo_metsv1.zip of train_ets_mappo.py)
(Loading a .zip unpickles code: load only models you trust.)
"""

import sys

import numpy as np
from PIL import Image

from sb3_mets import ETSMAPPO, parallel_env

model = ETSMAPPO.load(sys.argv[1], device="cpu")
out = sys.argv[2] if len(sys.argv) > 2 else "flight.gif"
env = parallel_env(render_mode="rgb_array", **model.env_config)  # the scenario saved with the model
obs, _ = env.reset(seed=7)
frames = [env.render()]
while env.agents:
    # each UAV decides from its own observation with the shared actor
    actions = {agent: int(model.predict(obs[agent]["obs"], deterministic=True)[0]) for agent in env.agents}
    obs, rewards, terminations, truncations, infos = env.step(actions)
    frames.append(env.render())
print(infos["uav_0"])
images = [Image.fromarray(np.asarray(f)) for f in frames]
images[0].save(out, save_all=True, append_images=images[1:], duration=200, loop=0)
print("wrote", out)
