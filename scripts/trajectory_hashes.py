"""Hashes of what a user's seeded runs produce, to compare two checkouts of sb3_mets (a refactoring changes none):

    python scripts/trajectory_hashes.py

prints one line per item: the SHA-256 (first 16 hex digits) of seeded VecEnv trajectories (the flat, the Dict
with GCLA and the mixed ego VecEnv; observations, rewards and dones over 120 random steps), then of the policy
parameters after a seeded 1,200-agent-step training of mappo, stee_mappo_masked, qmix, ippo and ego_mappo. Run it
in each checkout (with that checkout first on ``PYTHONPATH``) and compare the lines.
"""

from __future__ import annotations

import hashlib

import numpy as np
import torch as th

from sb3_mets import make_vec_env
from sb3_mets.algos import ALGOS

VECENVS = ({}, {"obs_type": "dict", "gcla": True}, {"obs_type": "ego_dict", "scenario_ranges": {"n_uavs": [2, 5]}})
TRAININGS = {
    "mappo": ("MAPPOPolicy", {"n_steps": 20}, {"max_steps": 20}),
    "stee_mappo_masked": ("MAPPOPolicy", {"n_steps": 20}, {"max_steps": 20}),
    "qmix": ("QMIXPolicy", {"learning_starts": 50}, {"max_steps": 20}),
    "ippo": ("MlpPolicy", {"n_steps": 40, "batch_size": 60}, {"max_steps": 20}),
    "ego_mappo": ("MAPPOPolicy", {"n_steps": 20}, {"scenario_ranges": {"n_uavs": [2, 3], "map_side": [15, 20]}}),
}


def vec_env_hash() -> str:
    h = hashlib.sha256()
    for kwargs in VECENVS:
        venv = make_vec_env(4, seed=7, **kwargs)
        venv.reset()
        rng = np.random.default_rng(0)
        for _ in range(120):
            obs, rewards, dones, _ = venv.step(rng.integers(0, 9, venv.num_envs))
            for part in obs.values() if isinstance(obs, dict) else [obs]:
                h.update(np.ascontiguousarray(part).tobytes())
            h.update(rewards.tobytes())
            h.update(dones.tobytes())
    return h.hexdigest()[:16]


def training_hash(algo: str) -> str:
    policy, kwargs, env_kwargs = TRAININGS[algo]
    model = ALGOS[algo](policy, make_vec_env(2, seed=3, algo=algo, **env_kwargs), seed=3, **kwargs)
    model.learn(1200)
    state = model.policy.state_dict().values()
    return hashlib.sha256(b"".join(t.detach().cpu().numpy().tobytes() for t in state)).hexdigest()[:16]


def main() -> None:
    th.set_num_threads(1)
    print("vec_envs", vec_env_hash())
    for algo in TRAININGS:
        print(algo, training_hash(algo))


if __name__ == "__main__":
    main()
