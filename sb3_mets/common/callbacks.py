"""SB3 callbacks for METS runs."""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from sb3_mets.envs.core import METRIC_KEYS

__all__ = ["METSMetricsCallback"]

_LOGGED = tuple(k for k in METRIC_KEYS if k not in ("episode_reward", "length"))  # SB3 logs r and l itself


class METSMetricsCallback(BaseCallback):
    """Logs the METS episode metrics (SPEC §4) beside SB3's ``rollout/ep_rew_mean``, and the budget in env
    steps and episodes (SB3 counts agent-steps: one per UAV slot, SPEC §6).

    Reads ``model.ep_info_buffer``, which :class:`~sb3_mets.envs.vec_env.METSVecMonitor` fills with the
    metrics; records ``rollout/ep_<metric>_mean``, ``time/env_steps`` and ``time/episodes``.
    """

    def __init__(self, n_uavs: int, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.n_uavs = n_uavs
        self.episodes = 0

    def _on_step(self) -> bool:
        dones = self.locals.get("dones")
        if dones is not None:
            self.episodes += int(np.asarray(dones)[:: self.n_uavs].sum())
        return True

    def _on_rollout_end(self) -> None:
        buffer = [ep for ep in self.model.ep_info_buffer if all(k in ep for k in _LOGGED)]
        if buffer:
            for key in _LOGGED:
                self.logger.record(f"rollout/ep_{key}_mean", float(np.mean([ep[key] for ep in buffer])))
        self.logger.record("time/env_steps", self.model.num_timesteps // self.n_uavs)
        self.logger.record("time/episodes", self.episodes)
