"""The team's global state image from a UAV's agent-specific one (docs/environment.md, "Observation and state"; the planes of
:mod:`sb3_mets.envs.layout`)."""

from __future__ import annotations

import torch as th

from sb3_mets.envs.layout import STATE_PLANES

__all__ = ["team_state", "team_state_shape"]

_THIS_UAV, _OTHER_UAVS = STATE_PLANES.index("this_uav"), STATE_PLANES.index("other_uavs")
assert _OTHER_UAVS == _THIS_UAV + 1  # merged into one plane where "this UAV" stands (TEAM_PLANES)


def team_state_shape(state_shape: tuple[int, ...]) -> tuple[int, ...]:
    """The shape (C', H, W) of :func:`team_state` for an agent-specific image of shape (C, H, W)."""
    c, h, w = state_shape
    return (c - 1, h, w)


def team_state(state_obs: th.Tensor) -> th.Tensor:
    """(..., C, H, W) agent-specific image -> (..., C - 1, H, W): the planes ``this_uav`` and ``other_uavs``
    merged into one ``uavs`` plane, the same for every UAV of a team (what a team critic or a mixer reads;
    the planes of ``StateLayout.of(config, team=True)``)."""
    state_obs = state_obs.float()
    uavs = (state_obs[..., _THIS_UAV : _THIS_UAV + 1, :, :] + state_obs[..., _OTHER_UAVS : _OTHER_UAVS + 1, :, :]).clamp(
        max=1.0
    )
    return th.cat([state_obs[..., :_THIS_UAV, :, :], uavs, state_obs[..., _OTHER_UAVS + 1 :, :, :]], dim=-3)
