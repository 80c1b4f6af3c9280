"""METS-v1 as a native SB3 VecEnv over the batched core (:class:`~sb3_mets.envs.batch_env.METSBatchEnv`,
with SB3's ``VecEnv`` as base class, so that SB3's learners, wrappers and helpers take it as theirs)."""

from __future__ import annotations

from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from sb3_mets.envs.batch_env import METSBatchEnv

__all__ = ["METSVecEnv"]


class METSVecEnv(METSBatchEnv, VecEnv):
    """``n_copies`` METS-v1 envs as one SB3 VecEnv of ``n_copies * n_uavs`` slots (parameter sharing).

    Time-limit ends are reported as SB3 expects (``done`` with ``info["TimeLimit.truncated"] = True`` and
    ``info["terminal_observation"]``), the copy is reset at once, and the done slots' infos carry the
    episode metrics (docs/environment.md, "Reward and metrics"). ``get_attr``/``env_method`` act on per-copy views
    (:class:`~sb3_mets.envs.core.CopyView`: ``belief_map``, ``metrics()``, ``config``, ...), one per slot.
    Everything is :class:`METSBatchEnv`'s; this class adds SB3's base (``unwrapped``, ``has_attr``, ...).

    :param n_copies: env copies
    :param seed: seed of the first reset (copy i gets ``seed + i``); None: fresh entropy
    :param render_mode: None or ``"rgb_array"`` (``render()`` draws copy 0, as SuperSuit's does)
    :param config: a :class:`METSConfig`, or give its values as keyword arguments
    """

    def __init__(self, *args, **kwargs) -> None:
        METSBatchEnv.__init__(self, *args, **kwargs)
        VecEnv.__init__(self, self.num_envs, self.observation_space, self.action_space)  # reads render_mode
