"""QMIX (Rashid et al. 2018) on SB3's off-policy base: value decomposition with a monotonic mixer
(docs/environment.md, "Learners").

Every UAV's Q(o_i, a_i) comes from one shared agent network; the mixer combines the chosen values into
Q_tot(s, a) with weights from hypernetworks on the global state (absolute values: monotonic, so each UAV's
greedy action is the team's). Trained on joint transitions with the team reward:
``(r + γ Q_tot_target(s', argmax_a Q(o'_i, a)) - Q_tot(s, a))²`` (double Q, as pymarl), gradient-norm clip,
target networks refreshed every ``target_update_interval`` updates, ε-greedy annealing, replay.
Feed-forward agents (MLP [64, 64]) rather than pymarl's GRU: the METS observation holds the whole belief map.
"""

from __future__ import annotations

from typing import ClassVar

import torch as th
from torch.nn import functional as F

from sb3_mets.common.buffers.joint import JointSamples
from sb3_mets.common.learners.joint_off_policy import JointOffPolicyAlgorithm
from sb3_mets.qmix.policies import QMIXPolicy

__all__ = ["QMIX"]


class QMIX(JointOffPolicyAlgorithm):
    """QMIX (``qmix``). Parameters: :class:`JointOffPolicyAlgorithm`'s, and

    :param double_q: the online networks pick the next actions, the target networks value them
    :param td_loss: ``"mse"`` (pymarl's) or ``"huber"`` (SB3 DQN's smooth L1, delta ``huber_delta``)
    :param huber_delta: the Huber loss's delta, in reward units after ``reward_scale``
    """

    policy_aliases: ClassVar[dict[str, type]] = {"QMIXPolicy": QMIXPolicy, "MultiInputPolicy": QMIXPolicy}
    algo_name = "qmix"
    label = "QMIX"
    search_space = "q"

    def __init__(
        self,
        policy="QMIXPolicy",
        env=None,
        *args,
        double_q: bool = True,
        td_loss: str = "mse",
        huber_delta: float = 1.0,
        **kwargs,
    ) -> None:
        if td_loss not in ("mse", "huber"):
            raise ValueError(f"QMIX: td_loss={td_loss!r} is not supported; allowed: 'mse', 'huber'.")
        if huber_delta <= 0:
            raise ValueError(f"QMIX: huber_delta={huber_delta} must be > 0.")
        self.double_q, self.td_loss, self.huber_delta = double_q, td_loss, huber_delta
        super().__init__(policy, env, *args, **kwargs)

    def _train_step(self, samples: JointSamples) -> dict[str, float]:
        policy = self.policy
        with th.no_grad():
            next_obs = samples.next_observations
            next_q = policy.next_values(next_obs, self.double_q)  # (N, U)
            next_tot = policy.q_tot(next_q, samples.next_states, target=True)
            targets = samples.rewards + self.gamma * (1.0 - samples.dones) * next_tot
        chosen = policy.q_values(samples.observations).gather(-1, samples.actions.unsqueeze(-1)).squeeze(-1)
        q_tot = policy.q_tot(chosen, samples.states)
        if self.td_loss == "huber":
            loss = F.huber_loss(q_tot, targets, delta=self.huber_delta)
        else:
            loss = F.mse_loss(q_tot, targets)
        self._clip_and_step(policy.optimizer, loss, policy.trainable_parameters())
        return {"loss": loss.item(), "q_tot_mean": q_tot.mean().item()}
