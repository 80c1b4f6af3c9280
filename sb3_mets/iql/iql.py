"""IQL: independent Q-learning with one Q-network shared by the UAVs (docs/environment.md, "Learners"; the
paper's weakest baseline).

Each UAV learns Q(o_i, a_i) from its own observation and reward as if the others were part of the env:
the TD target of a UAV is its own ``r + γ max_a Q_target(o'_i, a)`` (double Q: the online network picks the
action). The loss is the Huber loss, as SB3's DQN. Joint transitions are stored (the buffer is shared with
the joint learners) but every UAV of a sample is an independent update.
"""

from __future__ import annotations

from typing import Any, ClassVar

import torch as th
from torch.nn import functional as F

from sb3_mets.common.buffers.joint import JointSamples
from sb3_mets.common.learners.joint_off_policy import JointOffPolicyAlgorithm
from sb3_mets.iql.policies import AgentQPolicy

__all__ = ["IQL"]


class IQL(JointOffPolicyAlgorithm):
    """Independent Q-learning, parameter-shared (``iql``). Parameters: :class:`JointOffPolicyAlgorithm`'s,
    and ``double_q`` (the online network picks the next action, the target network values it)."""

    policy_aliases: ClassVar[dict[str, type]] = {"AgentQPolicy": AgentQPolicy, "MlpPolicy": AgentQPolicy}
    algo_name = "iql"
    label = "IQL"
    search_space = "q"
    #: each UAV's own (flat) observation: independent learners read no global state
    env_reads: ClassVar[dict[str, Any]] = {"obs_type": "flat", "gcla": False, "reward_split": "shared"}

    def __init__(self, policy="AgentQPolicy", env=None, *args, double_q: bool = True, **kwargs) -> None:
        self.double_q = double_q
        super().__init__(policy, env, *args, **kwargs)

    def _train_step(self, samples: JointSamples) -> dict[str, float]:
        policy = self.policy
        obs, next_obs = samples.observations, samples.next_observations
        with th.no_grad():
            next_q = policy.next_values(next_obs, self.double_q)  # (N, U)
            targets = samples.rewards[:, None] + self.gamma * (1.0 - samples.dones[:, None]) * next_q
        q = policy.q_values(obs).gather(-1, samples.actions.unsqueeze(-1)).squeeze(-1)  # (N, U)
        loss = F.smooth_l1_loss(q, targets)
        self._clip_and_step(policy.optimizer, loss, policy.trainable_parameters())
        return {"loss": loss.item(), "q_mean": q.mean().item()}
