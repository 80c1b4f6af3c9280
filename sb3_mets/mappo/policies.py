"""MAPPO policies: a decentralized actor on each UAV's own observation and a centralized critic on the
agent-specific global state (docs/environment.md, "Observation and state", "Learners")."""

from __future__ import annotations

from functools import partial
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.distributions import CategoricalDistribution, make_proba_distribution
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import Schedule
from torch import nn

from sb3_mets.common.learners.policies import ObsActorMixin, obs_part
from sb3_mets.common.nets.extractors import StateMLPExtractor, STEEExtractor
from sb3_mets.common.nets.lsfv_conv import LSFVConvActorNet
from sb3_mets.common.nets.mlp import mlp
from sb3_mets.common.nets.noisy import reset_noise
from sb3_mets.common.nets.team_state import team_state, team_state_shape
from sb3_mets.common.nets.value_norm import ValueNorm

__all__ = [
    "MAPPOPolicy",
    "MultiInputPolicy",
    "CRITIC_EXTRACTORS",
    "PlanPriorActor",
    "add_plan_prior",
    "mask_logits",
    "sample_categorical",
]

#: critic extractors by name, for YAML files: ``policy_kwargs: "dict(critic_extractor_class='stee')"``
CRITIC_EXTRACTORS = {"mlp": StateMLPExtractor, "stee": STEEExtractor}


def mask_logits(logits: th.Tensor, action_masks: th.Tensor | None) -> th.Tensor:
    """The logits with the moves that ``action_masks`` forbids (False) set to -1e8, as sb3-contrib's
    ``MaskableCategorical`` does: they get probability 0 and add nothing to the entropy (``mask_known_obstacles``).
    ``action_masks`` None: the logits unchanged."""
    if action_masks is None:
        return logits
    return logits.masked_fill(~action_masks.bool(), -1e8)


def add_plan_prior(logits: th.Tensor, obs: th.Tensor, prior: float, window: tuple[int, int]) -> th.Tensor:
    """The logits (N, 9) with ``prior`` added to the team plan's move, the one-hot ``obs[:, start:stop]``
    (docs/algorithms.md, "EGO-MAPPO"): the actor's network learns a residual over the plan, whose move it takes
    with its own logits at zero, so PPO departs from the plan only where its logits outweigh ``prior``."""
    start, stop = window
    return logits + prior * obs[:, start:stop]


class PlanPriorActor(nn.Module):
    """An actor (observation -> logits) followed by :func:`add_plan_prior` (what ONNX export records)."""

    def __init__(self, actor: nn.Module, prior: float, window: tuple[int, int]) -> None:
        super().__init__()
        self.actor, self.prior, self.window = actor, float(prior), tuple(window)

    def forward(self, obs: th.Tensor) -> th.Tensor:
        return add_plan_prior(self.actor(obs), obs, self.prior, self.window)


def sample_categorical(logits: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """One draw per row of the logits (N, K), and its log-probability: the draw of SB3's
    ``CategoricalDistribution`` (``proba_distribution(logits).get_actions()``) from the same random numbers,
    leaving the generator in the same state, and its ``log_prob`` up to rounding.

    Why: at rollout batch sizes (24 observations per VecEnv step) building and validating the
    ``torch.distributions.Categorical`` object costs more than the 64-64 actor itself. The draw is what
    ``torch.multinomial(probs, 1)`` computes on the CPU for one sample (the probabilities divided by
    exponential draws, then the argmax; ``tests/test_mappo.py`` checks the equality).
    """
    log_probs = th.log_softmax(logits, dim=-1)
    probs = log_probs.exp()
    actions = (probs / th.empty_like(probs).exponential_()).argmax(dim=-1)
    return actions, log_probs.gather(-1, actions.unsqueeze(-1)).squeeze(-1)


class MAPPOPolicy(ObsActorMixin, BasePolicy):
    """Actor on ``obs["obs"]``, critic on ``obs["state"]``, each with its own Adam optimizer.

    :param observation_space: Dict with ``"obs"`` (flat Box) and ``"state"`` (C × N_x × N_y Box)
    :param action_space: Discrete(9)
    :param lr_schedule: the actor's learning-rate schedule
    :param critic_lr_schedule: the critic's (default: the actor's)
    :param net_arch: actor hidden layers (Table 1's hidden size 64: [64, 64])
    :param activation_fn: hidden activation (official MAPPO: ReLU)
    :param critic_extractor_class: features extractor over the state (``StateMLPExtractor`` for MAPPO,
        ``STEEExtractor`` for STEE-/ETS-MAPPO); a recurrent one carries its state (see
        :mod:`sb3_mets.common.nets.extractors`)
    :param critic_extractor_kwargs: its keyword arguments
    :param team_critic: one critic per env copy on the team's state: the agent-specific planes "this UAV" and
        "the other UAVs" are merged into one "UAVs" plane, so the UAVs of a copy (which share the reward of
        Eq. 10) share one value and the critic runs once per copy, not once per UAV
    :param ortho_init: orthogonal initialisation (gains sqrt(2) hidden, 0.01 policy head, 1 value head)
    :param feature_norm: LayerNorm on the actor's input (official MAPPO's feature normalization)
    :param lsfv_conv_channels: 0: the actor is the plain MLP (§3.3: fully connected); N > 0: the MLP reads, beside the
        observation, N-channel convolutional features of the LSFV window (:class:`LSFVConvActorNet`, ours)
    :param lsfv_window: (start, side) of the LSFV in the flat observation (needed with ``lsfv_conv_channels``;
        the MAPPO learner fills it in from its env)
    :param plan_prior: α ≥ 0: α added to the logit of the team plan's move, read from the observation's one-hot
        ``plan_window`` (``ego_plan``): the actor is a residual over the plan (:func:`add_plan_prior`); 0: none
    :param plan_window: (start, stop) of the plan's move one-hot in the flat observation (needed with
        ``plan_prior``; EGO-MAPPO fills it in from its env)
    :param optimizer_class: optimizer of both networks
    :param optimizer_kwargs: its keyword arguments (default eps=1e-5, as official MAPPO, and foreach=True)
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Discrete,
        lr_schedule: Schedule,
        critic_lr_schedule: Schedule | None = None,
        net_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        critic_extractor_class: type = StateMLPExtractor,
        critic_extractor_kwargs: dict[str, Any] | None = None,
        team_critic: bool = True,
        ortho_init: bool = True,
        feature_norm: bool = True,
        lsfv_conv_channels: int = 0,
        lsfv_window: tuple[int, int] | None = None,
        plan_prior: float = 0.0,
        plan_window: tuple[int, int] | None = None,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        use_sde: bool = False,
    ) -> None:
        if not (isinstance(observation_space, spaces.Dict) and {"obs", "state"} <= set(observation_space.spaces)):
            raise ValueError(
                f"MAPPO needs a Dict observation with 'obs' and 'state' keys, got {observation_space}; "
                "make the env with obs_type='dict'."
            )
        if use_sde:
            raise ValueError("use_sde is not supported by MAPPO (discrete actions).")
        # eps as official MAPPO; foreach: one batched update over the parameters (faster on CPU)
        optimizer_kwargs = {"eps": 1e-5, "foreach": True} if optimizer_kwargs is None else optimizer_kwargs
        super().__init__(
            observation_space,
            action_space,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            normalize_images=False,
        )
        self.net_arch = [64, 64] if net_arch is None else list(net_arch)
        self.activation_fn = activation_fn
        self.critic_extractor_class = critic_extractor_class
        self.critic_extractor_kwargs = critic_extractor_kwargs or {}
        self.team_critic = team_critic
        self.ortho_init = ortho_init
        self.feature_norm = feature_norm
        self.lsfv_conv_channels = int(lsfv_conv_channels)
        self.lsfv_window = None if lsfv_window is None else tuple(int(v) for v in lsfv_window)
        self.plan_prior = float(plan_prior)
        self.plan_window = None if plan_window is None else tuple(int(v) for v in plan_window)
        if self.plan_prior < 0:
            raise ValueError(f"plan_prior={plan_prior} is invalid; allowed: a float >= 0 (0: no prior).")
        if self.plan_prior and (self.plan_window is None or self.plan_window[1] - self.plan_window[0] != 9):
            raise ValueError(
                f"plan_prior={plan_prior} needs plan_window=(start, start + 9), the plan's move one-hot in the "
                f"observation (got {plan_window}); EGO-MAPPO fills it in from an env with ego_plan=True."
            )
        self.critic_lr_schedule = critic_lr_schedule or lr_schedule
        self._build(lr_schedule)

    def _build(self, lr_schedule: Schedule) -> None:
        obs_dim = int(np.prod(self.observation_space["obs"].shape))
        if self.lsfv_conv_channels:  # the convolutional body normalizes the observation itself
            if self.lsfv_window is None:
                raise ValueError(
                    f"lsfv_conv_channels={self.lsfv_conv_channels} needs lsfv_window=(start, side), the LSFV's place in "
                    "the observation (sb3_mets.common.nets.lsfv_conv.lsfv_window(config)); the MAPPO learners fill it in."
                )
            self.actor_norm = nn.Identity()
            self.actor_net = LSFVConvActorNet(
                obs_dim, self.lsfv_window, self.lsfv_conv_channels, self.net_arch, self.activation_fn, self.feature_norm
            )
        else:
            self.actor_norm = nn.LayerNorm(obs_dim) if self.feature_norm else nn.Identity()
            self.actor_net = mlp(obs_dim, self.net_arch, None, activation_fn=self.activation_fn)
        latent = self.net_arch[-1] if self.net_arch else obs_dim
        self.action_dist = make_proba_distribution(self.action_space)
        if not isinstance(self.action_dist, CategoricalDistribution):
            raise ValueError(f"MAPPO supports Discrete actions, got {self.action_space}.")
        self.action_net = self.action_dist.proba_distribution_net(latent)
        if isinstance(self.critic_extractor_class, str):  # "mlp" / "stee" from a YAML file
            if self.critic_extractor_class not in CRITIC_EXTRACTORS:
                raise ValueError(
                    f"critic_extractor_class={self.critic_extractor_class!r} is invalid; allowed: a features-extractor "
                    f"class or one of {sorted(CRITIC_EXTRACTORS)}."
                )
            self.critic_extractor_class = CRITIC_EXTRACTORS[self.critic_extractor_class]
        state_space = self.observation_space["state"]
        if self.team_critic:  # "this UAV" + "other UAVs" -> "UAVs" (see critic_input)
            state_space = spaces.Box(0.0, 1.0, team_state_shape(state_space.shape), dtype=np.float32)
        #: what the critic reads (see critic_input); the rollout buffer keeps these images
        self.critic_input_space = state_space
        self.critic_extractor = self.critic_extractor_class(state_space, **self.critic_extractor_kwargs)
        self.value_net = nn.Linear(self.critic_extractor.features_dim, 1)
        self.value_norm = ValueNorm()
        if self.ortho_init:
            for module, gain in ((self.actor_net, np.sqrt(2)), (self.action_net, 0.01), (self.value_net, 1.0)):
                module.apply(partial(self.init_weights, gain=gain))
            if isinstance(self.critic_extractor, StateMLPExtractor):
                self.critic_extractor.apply(partial(self.init_weights, gain=np.sqrt(2)))
        self.actor_parameters = [*self.actor_norm.parameters(), *self.actor_net.parameters(), *self.action_net.parameters()]
        self.critic_parameters = [*self.critic_extractor.parameters(), *self.value_net.parameters()]
        self.actor_optimizer = self.optimizer_class(self.actor_parameters, lr=lr_schedule(1), **self.optimizer_kwargs)
        self.critic_optimizer = self.optimizer_class(
            self.critic_parameters, lr=self.critic_lr_schedule(1), **self.optimizer_kwargs
        )

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            net_arch=self.net_arch,
            activation_fn=self.activation_fn,
            critic_extractor_class=self.critic_extractor_class,
            critic_extractor_kwargs=self.critic_extractor_kwargs,
            team_critic=self.team_critic,
            ortho_init=self.ortho_init,
            feature_norm=self.feature_norm,
            lsfv_conv_channels=self.lsfv_conv_channels,
            lsfv_window=self.lsfv_window,
            plan_prior=self.plan_prior,
            plan_window=self.plan_window,
            lr_schedule=self._dummy_schedule,
            critic_lr_schedule=self._dummy_schedule,
        )
        return data

    # ------------------------------------------------------------------ actor
    def action_distribution(self, obs: th.Tensor, action_masks: th.Tensor | None = None) -> CategoricalDistribution:
        """π(·|o) from the flat observation batch (N, obs_size); with ``action_masks`` (N, 9), over the allowed moves."""
        return self.action_dist.proba_distribution(action_logits=self.action_logits(obs, action_masks))

    def evaluate_actions(
        self, obs: th.Tensor, actions: th.Tensor, action_masks: th.Tensor | None = None
    ) -> tuple[th.Tensor, th.Tensor]:
        """Log-probability and entropy of ``actions`` under the current actor (masked by ``action_masks``)."""
        distribution = self.action_distribution(obs, action_masks)
        return distribution.log_prob(actions), distribution.entropy()

    #: what :meth:`actor_module` outputs (the ONNX export records it)
    actor_output = "logits"

    def actor_module(self) -> nn.Module:
        """The decentralized actor alone, flat observation (n, obs_size) -> logits of the 9 moves (n, 9)."""
        actor = nn.Sequential(self.actor_norm, self.actor_net, self.action_net)
        return PlanPriorActor(actor, self.plan_prior, self.plan_window) if self.plan_prior else actor

    def action_logits(self, obs: th.Tensor, action_masks: th.Tensor | None = None) -> th.Tensor:
        """Unnormalized log-probabilities of the 9 moves, (N, 9) (the masked moves' at -1e8: :func:`mask_logits`)."""
        obs = obs.float()
        logits = self.action_net(self.actor_net(self.actor_norm(obs)))
        if self.plan_prior:
            logits = add_plan_prior(logits, obs, self.plan_prior, self.plan_window)
        return mask_logits(logits, action_masks)

    def _predict(
        self, observation: dict[str, th.Tensor] | th.Tensor, deterministic: bool = False, action_masks: th.Tensor | None = None
    ) -> th.Tensor:
        """The actions of a batch, over the moves ``action_masks`` allows when given (MaskablePPO's ``_predict``)."""
        obs = obs_part(observation)
        if deterministic:  # the mode, without building a distribution object
            return self.action_logits(obs, action_masks).argmax(dim=-1)
        return self.action_distribution(obs, action_masks).get_actions(deterministic=False)

    def forward(
        self, obs: dict[str, th.Tensor], deterministic: bool = False, action_masks: th.Tensor | None = None
    ) -> tuple[th.Tensor, th.Tensor]:
        """Actions and their log-probabilities (the critic runs separately, with its state), over the moves
        ``action_masks`` allows when given; drawn by :func:`sample_categorical`, the
        action distribution's draw at less cost."""
        logits = self.action_logits(obs["obs"], action_masks)
        if not deterministic:
            return sample_categorical(logits)
        distribution = self.action_dist.proba_distribution(action_logits=logits)
        actions = distribution.get_actions(deterministic=True)
        return actions, distribution.log_prob(actions)

    # ------------------------------------------------------------------ critic
    @property
    def critic_state_shape(self) -> tuple[int, ...] | None:
        """Per-sample shape of the critic's recurrent state (None for a feed-forward critic)."""
        return self.critic_extractor.state_shape

    def initial_critic_state(self, n: int) -> th.Tensor | None:
        return self.critic_extractor.initial_state(n, device=self.device)

    def critic_input(self, state_obs: th.Tensor) -> th.Tensor:
        """The critic's image from an agent-specific state image (..., C, H, W): unchanged, or with a team
        critic, the planes "this UAV" and "the other UAVs" merged into one "UAVs" plane (:func:`team_state`)."""
        return team_state(state_obs) if self.team_critic else state_obs.float()

    def critic_values(self, state_obs: th.Tensor, critic_state: th.Tensor | None, episode_starts: th.Tensor | None):
        """Normalized values V(s) for (N, C, H, W) or a sequence (T, N, C, H, W) of agent-specific state images
        (one per critic: with a team critic, one UAV's image per env copy); returns (values, new state).
        ``episode_starts`` may be None for a feed-forward critic."""
        return self.critic_values_of_input(self.critic_input(state_obs), critic_state, episode_starts)

    def critic_values_of_input(self, critic_in: th.Tensor, critic_state: th.Tensor | None, episode_starts):
        """``critic_values`` from images already through :meth:`critic_input` (what the rollout buffer keeps)."""
        features, new_state = self.critic_extractor(critic_in, critic_state, episode_starts)
        return self.value_net(features).squeeze(-1), new_state

    def reset_noise(self, n_envs: int = 1) -> None:
        """Resample the critic's NoisyNet noise (a no-op without noisy layers)."""
        reset_noise(self.critic_extractor)


MultiInputPolicy = MAPPOPolicy
