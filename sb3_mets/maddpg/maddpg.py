"""MADDPG (Lowe et al. 2017) and MATD3 (Ackermann et al. 2019) on discrete moves (docs/environment.md, "Learners").

Each UAV's actor (one network, shared) gives logits of the 9 moves; training differentiates through
straight-through Gumbel-softmax samples (one-hot forward, relaxed gradient). A centralized critic
Q(s, a_1..a_U) reads the global state and the joint one-hot action:

- critic: ``(r + γ Q_target(s', a'_1..a'_U) - Q(s, a))²`` with a'_i ~ Gumbel-softmax of the target actor on o'_i;
- actor: for each UAV i, maximize Q(s, a_1..π_i(o_i)..a_U), the other UAVs' actions from the replay (as in
  the MADDPG paper), plus a small penalty on the squared logits (as the reference code);
- target networks by Polyak averaging (``tau``).

MATD3 adds twin critics (the target is the smaller value), target policy smoothing (clipped Gaussian noise on
the target actor's logits before sampling: the discrete analogue of TD3's noise on the action), and delayed
actor and target updates (every ``policy_delay`` critic updates).

Rollouts sample the actor's softmax, with ε-greedy on top (annealed from ``exploration_initial_eps``).
"""

from __future__ import annotations

from typing import ClassVar

import torch as th
from torch.nn import functional as F

from sb3_mets.common.buffers.joint import JointSamples
from sb3_mets.common.learners.joint_off_policy import JointOffPolicyAlgorithm
from sb3_mets.common.nets.team_state import team_state
from sb3_mets.maddpg.policies import MADDPGPolicy, gumbel_softmax_actions

__all__ = ["MADDPG", "MATD3"]


class MADDPG(JointOffPolicyAlgorithm):
    """MADDPG on discrete actions (``maddpg``).

    Parameters: :class:`JointOffPolicyAlgorithm`'s (here ``tau`` is the Polyak coefficient, and
    ``target_update_interval`` counts critic updates), and:

    :param policy_delay: critic updates per actor update (MADDPG: 1)
    :param gumbel_temperature: temperature of the Gumbel-softmax relaxation
    :param logit_reg: weight of the squared-logit penalty of the actor loss
    :param target_noise: std of the Gaussian noise on the target actor's logits (MADDPG: 0)
    :param target_noise_clip: the noise's clip
    """

    policy_aliases: ClassVar[dict[str, type]] = {"MADDPGPolicy": MADDPGPolicy, "MultiInputPolicy": MADDPGPolicy}
    algo_name = "maddpg"
    label = "MADDPG"
    search_space = "maddpg"
    #: critics per policy (MATD3: 2)
    n_critics: ClassVar[int] = 1

    def __init__(
        self,
        policy="MADDPGPolicy",
        env=None,
        *args,
        tau: float = 0.01,
        target_update_interval: int | None = None,
        policy_delay: int = 1,
        gumbel_temperature: float = 1.0,
        logit_reg: float = 1e-3,
        target_noise: float = 0.0,
        target_noise_clip: float = 0.5,
        exploration_initial_eps: float = 0.3,
        exploration_final_eps: float = 0.02,
        policy_kwargs: dict | None = None,
        **kwargs,
    ) -> None:
        if policy_delay < 1:
            raise ValueError(f"{type(self).__name__}: policy_delay={policy_delay} must be >= 1.")
        if gumbel_temperature <= 0:
            raise ValueError(f"{type(self).__name__}: gumbel_temperature={gumbel_temperature} must be > 0.")
        self.policy_delay = policy_delay
        self.gumbel_temperature = gumbel_temperature
        self.logit_reg = logit_reg
        self.target_noise = target_noise
        self.target_noise_clip = target_noise_clip
        policy_kwargs = {"n_critics": self.n_critics, **(policy_kwargs or {})}
        super().__init__(
            policy,
            env,
            *args,
            tau=tau,
            target_update_interval=policy_delay if target_update_interval is None else target_update_interval,
            exploration_initial_eps=exploration_initial_eps,
            exploration_final_eps=exploration_final_eps,
            policy_kwargs=policy_kwargs,
            **kwargs,
        )

    def _target_actions(self, next_obs: th.Tensor) -> th.Tensor:
        logits = self.policy.logits(next_obs, target=True)
        if self.target_noise > 0:
            noise = (th.randn_like(logits) * self.target_noise).clamp(-self.target_noise_clip, self.target_noise_clip)
            logits = logits + noise
        return gumbel_softmax_actions(logits, self.gumbel_temperature)

    def _train_step(self, samples: JointSamples) -> dict[str, float]:
        policy = self.policy
        n, u = samples.actions.shape
        with th.no_grad():
            next_actions = self._target_actions(samples.next_observations)
            next_q = th.stack(policy.values(samples.next_states, next_actions, target=True)).min(dim=0).values
            targets = samples.rewards + self.gamma * (1.0 - samples.dones) * next_q
        taken = F.one_hot(samples.actions, int(self.action_space.n)).float()  # (N, U, A)
        qs = policy.values(samples.states, taken)
        critic_loss = sum(F.mse_loss(q, targets) for q in qs)
        self._clip_and_step(policy.critic_optimizer, critic_loss, policy.critics.parameters())
        logs = {"critic_loss": critic_loss.item(), "q_mean": qs[0].mean().item()}
        if (self._n_updates + 1) % self.policy_delay == 0:
            logits = policy.logits(samples.observations)
            own = gumbel_softmax_actions(logits, self.gumbel_temperature)
            # joint action i: UAV i's from its actor, the others' from the replay -> (U, N, U, A)
            eye = th.eye(u, device=self.device).view(u, 1, u, 1)
            joint = taken.unsqueeze(0) * (1.0 - eye) + own.unsqueeze(0) * eye
            critic = policy.critics[0]
            with th.no_grad():  # the state encoding does not depend on the actor
                features = critic.encoder(team_state(samples.states))
            q = critic(features.expand(u, n, -1), joint)
            actor_loss = -q.mean() + self.logit_reg * (logits**2).mean()
            self._clip_and_step(policy.actor_optimizer, actor_loss, policy.actor.parameters())
            logs["actor_loss"] = actor_loss.item()
        return logs


class MATD3(MADDPG):
    """MATD3 (``matd3``): MADDPG with twin critics, target policy smoothing and delayed actor updates."""

    algo_name = "matd3"
    label = "MATD3"
    n_critics: ClassVar[int] = 2

    def __init__(self, policy="MADDPGPolicy", env=None, *args, policy_delay: int = 2, target_noise: float = 0.2, **kwargs):
        super().__init__(policy, env, *args, policy_delay=policy_delay, target_noise=target_noise, **kwargs)
