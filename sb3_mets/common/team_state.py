"""The team's global state image from a UAV's agent-specific one (SPEC §3)."""

from __future__ import annotations

import torch as th

__all__ = ["team_state"]


def team_state(state_obs: th.Tensor) -> th.Tensor:
    """(..., C, H, W) agent-specific image -> (..., C - 1, H, W): planes 3 ("this UAV") and 4 ("the other
    UAVs") merged into one "UAVs" plane, the same for every UAV of a team (what a team critic or a mixer reads)."""
    state_obs = state_obs.float()
    uavs = (state_obs[..., 3:4, :, :] + state_obs[..., 4:5, :, :]).clamp(max=1.0)
    return th.cat([state_obs[..., :3, :, :], uavs, state_obs[..., 5:, :, :]], dim=-3)
