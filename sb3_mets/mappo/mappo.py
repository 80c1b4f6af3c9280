"""MAPPO (Yu et al. 2022) on SB3, and the paper's variants (docs/environment.md, "Learners"; §3.3, Algorithm 1).

One actor shared by the UAVs (parameter sharing: every VecEnv slot is a UAV) acts on its own observation;
a centralized critic values the agent-specific global state. The recipe of the official MAPPO code, and
where it differs from SB3's PPO (which this does not subclass, to keep the loss readable in one place):

- two Adam optimizers, actor and critic, each with its own learning rate (PPO: one optimizer, one loss);
- value normalization: the critic learns returns normalized by running statistics (:class:`ValueNorm`),
  updated on each minibatch's returns;
- the value loss is the Huber loss (delta ``huber_delta``), clipped in its max form
  max(L(V), L(V_old + clip(V - V_old))) (PPO: MSE, optional clipping);
- advantages are normalized once over the whole rollout (PPO: per minibatch);
- gradient-norm clipping per network (10), entropy bonus, orthogonal initialisation, GAE.

With a recurrent critic (the STEE network) the critic state is carried step to step through the rollout,
zeroed at episode starts, stored at every chunk start, and training unrolls chunks of ``chunk_length``
(Y = 10) steps from the stored state: back-propagation through time (Algorithm 1, lines 15–20).
"""

from __future__ import annotations

from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.type_aliases import GymEnv, Schedule
from stable_baselines3.common.utils import FloatSchedule, explained_variance, obs_as_tensor, update_learning_rate
from stable_baselines3.common.vec_env import VecEnv
from torch.nn import functional as F

from sb3_mets.common.buffers.rollout import ChunkedDictRolloutBuffer, ChunkSamples
from sb3_mets.common.learners.mets_model import METSModelMixin
from sb3_mets.common.nets.extractors import StateMLPExtractor, STEEExtractor
from sb3_mets.common.nets.lsfv_conv import lsfv_window
from sb3_mets.envs.ego import EgoLayout
from sb3_mets.mappo.imitation import dagger, planned_moves, smoothed_cross_entropy
from sb3_mets.mappo.policies import MAPPOPolicy

__all__ = [
    "MAPPO",
    "STEEMAPPO",
    "GCLAMAPPO",
    "ETSMAPPO",
    "STEEMAPPOMasked",
    "ETSMAPPOMasked",
    "ETSMAPPOConv",
    "EgoMAPPO",
    "actor_loss",
    "critic_loss",
    "approx_kl",
]

SelfMAPPO = TypeVar("SelfMAPPO", bound="MAPPO")


def actor_loss(
    log_prob: th.Tensor, old_log_prob: th.Tensor, advantages: th.Tensor, entropy: th.Tensor, clip_range: float, ent_coef: float
) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
    """Eq. 17, as a loss to minimise: -(E[min(r A, clip(r, 1 - ε, 1 + ε) A)] + σ E[S]), with r = π / π_old.

    Returns (loss, policy loss -E[min(...)], entropy loss -E[S]); the loss is the policy loss plus σ times the
    entropy loss.
    """
    ratio = th.exp(log_prob - old_log_prob)
    policy_loss = -th.min(ratio * advantages, th.clamp(ratio, 1 - clip_range, 1 + clip_range) * advantages).mean()
    entropy_loss = -entropy.mean()
    return policy_loss + ent_coef * entropy_loss, policy_loss, entropy_loss


def critic_loss(
    values_norm: th.Tensor,
    old_values_norm: th.Tensor,
    returns_norm: th.Tensor,
    clip_range_vf: float | None,
    huber_delta: float,
) -> th.Tensor:
    """Eq. 20 with the Huber loss H (official MAPPO) for the square, on normalized values and returns:
    E[max(H(R - V), H(R - (V_old + clip(V - V_old, -ε, ε))))]; E[H(R - V)] when ``clip_range_vf`` is None."""

    def huber(error: th.Tensor) -> th.Tensor:
        return F.huber_loss(error, th.zeros_like(error), reduction="none", delta=huber_delta)

    loss = huber(returns_norm - values_norm)
    if clip_range_vf is not None:
        clipped = old_values_norm + th.clamp(values_norm - old_values_norm, -clip_range_vf, clip_range_vf)
        loss = th.max(loss, huber(returns_norm - clipped))
    return loss.mean()


def approx_kl(log_prob: th.Tensor, old_log_prob: th.Tensor) -> float:
    """The approximate KL(π_old ‖ π) of a minibatch, E[(r - 1) - log r] (Schulman's k3 estimator, as SB3's PPO)."""
    with th.no_grad():
        log_ratio = log_prob - old_log_prob
        return th.mean(th.exp(log_ratio) - 1 - log_ratio).item()


class MAPPO(METSModelMixin, OnPolicyAlgorithm):
    """Multi-agent PPO with a centralized critic (``mappo``: MLP critic, GCLA off).

    :param policy: ``"MAPPOPolicy"`` (alias ``"MultiInputPolicy"``) or a policy class
    :param env: a parameter-shared METS VecEnv with Dict observations (``make_vec_env(..., obs_type="dict")``)
    :param learning_rate: actor learning rate or schedule (Table 1: 5e-4)
    :param critic_learning_rate: critic learning rate or schedule (Table 1: 5e-4; default: ``learning_rate``)
    :param n_steps: steps per env slot per rollout (a multiple of ``chunk_length``)
    :param batch_size: minibatch size in agent-steps (None: the whole rollout, official MAPPO's one minibatch)
    :param n_epochs: passes over each rollout
    :param critic_epochs: of these passes, how many (the first) also take a critic step per minibatch (None, or
        more than ``n_epochs``: all of them). The STEE critic's ConvLSTM is most of ETS-MAPPO's training cost, so
        fewer critic passes train it faster (HARL's ``critic_epoch``; docs/PERFORMANCE.md)
    :param gamma: discount (Table 1: 0.99)
    :param gae_lambda: GAE λ
    :param clip_range: PPO ratio clip ε
    :param clip_range_vf: value clip (in normalized-value units), or None for no value clipping
    :param ent_coef: entropy coefficient σ of Eq. 17
    :param vf_coef: value loss coefficient
    :param max_grad_norm: gradient-norm clip of each network
    :param huber_delta: Huber loss delta of the value loss
    :param use_value_norm: learn normalized values
    :param chunk_length: Y, the BPTT chunk length of a recurrent critic
    :param noisy_rollouts: keep the critic's NoisyNet noise on while collecting rollouts (it is always on in
        training updates and off for deterministic prediction)
    :param target_kl: stop an epoch early when the approximate KL exceeds this (None: never)
    :param mask_known_obstacles: the actor never takes a move that the env's action masks forbid (one ending
        within ``d_safe`` of a known obstacle, ``env_method("action_masks")``, as sb3-contrib's MaskablePPO reads
        them): masked in rollouts, in training's log-probabilities and entropy, and in ``predict`` given
        ``action_masks``. None: on for the masked rows (``*_masked``), off for the paper's rows.
    :param n_agents: UAVs per env copy (consecutive VecEnv slots); None: read from the METS env's config.
        A team critic (``policy_kwargs={"team_critic": True}``, the default) runs once per copy.
    """

    policy_aliases: ClassVar[dict[str, type]] = {"MAPPOPolicy": MAPPOPolicy, "MultiInputPolicy": MAPPOPolicy}
    #: default critic features extractor of this variant
    default_critic: ClassVar[type] = StateMLPExtractor
    algo_name = "mappo"
    label = "MAPPO"
    search_space = "mappo"
    #: the Dict observation (the critic reads the global state) and the env's ``gcla`` this variant stands for
    #: (a subclass without ``gcla`` here takes any)
    env_reads: ClassVar[dict[str, Any]] = {"obs_type": "dict", "gcla": False}
    #: default ``policy_kwargs["lsfv_conv_channels"]`` (0: the plain MLP actor of docs/environment.md, "Learners")
    default_lsfv_conv_channels: ClassVar[int] = 0
    #: the masked rows (``stee_mappo_masked``, ``ets_mappo_masked``) always mask the env's forbidden moves
    masked_row: ClassVar[bool] = False
    #: this variant's ``policy_kwargs`` defaults (a config's or the caller's values go over them)
    default_policy_kwargs: ClassVar[dict[str, Any]] = {}

    def __init__(
        self,
        policy: str | type[MAPPOPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 5e-4,
        critic_learning_rate: float | Schedule | None = None,
        n_steps: int = 200,
        batch_size: int | None = None,
        n_epochs: int = 5,
        critic_epochs: int | None = None,
        gamma: float = 0.99,
        gae_lambda: float = 0.95,
        clip_range: float | Schedule = 0.2,
        clip_range_vf: float | Schedule | None = 0.2,
        ent_coef: float = 0.01,
        vf_coef: float = 1.0,
        max_grad_norm: float = 10.0,
        huber_delta: float = 10.0,
        use_value_norm: bool = True,
        chunk_length: int = 10,
        noisy_rollouts: bool = True,
        target_kl: float | None = None,
        mask_known_obstacles: bool | None = None,
        n_agents: int | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        policy_kwargs = {**self.default_policy_kwargs, **(policy_kwargs or {})}
        policy_kwargs.setdefault("critic_extractor_class", self.default_critic)
        if self.default_lsfv_conv_channels:
            policy_kwargs.setdefault("lsfv_conv_channels", self.default_lsfv_conv_channels)
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            n_steps=n_steps,
            gamma=gamma,
            gae_lambda=gae_lambda,
            ent_coef=ent_coef,
            vf_coef=vf_coef,
            max_grad_norm=max_grad_norm,
            use_sde=False,
            sde_sample_freq=-1,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            device=device,
            seed=seed,
            _init_setup_model=False,
            supported_action_spaces=(spaces.Discrete,),
        )
        self.critic_learning_rate = learning_rate if critic_learning_rate is None else critic_learning_rate
        self.batch_size = batch_size
        self.n_epochs = n_epochs
        self.critic_epochs = n_epochs if critic_epochs is None else critic_epochs
        self.clip_range = clip_range
        self.clip_range_vf = clip_range_vf
        self.huber_delta = huber_delta
        self.use_value_norm = use_value_norm
        self.chunk_length = chunk_length
        self.noisy_rollouts = noisy_rollouts
        self.target_kl = target_kl
        self.mask_known_obstacles = self.masked_row if mask_known_obstacles is None else mask_known_obstacles
        self._bind_mets_env(n_agents)
        self._check_values()
        if _init_setup_model:
            self._setup_model()

    def _check_values(self) -> None:
        problems = []
        if self.n_steps % self.chunk_length:
            problems.append(f"n_steps={self.n_steps} must be a multiple of chunk_length={self.chunk_length}")
        if self.batch_size is not None and self.batch_size < 1:
            problems.append(f"batch_size={self.batch_size} must be >= 1 or None")
        if self.n_epochs < 1:
            problems.append(f"n_epochs={self.n_epochs} must be >= 1")
        if self.critic_epochs < 1:
            problems.append(f"critic_epochs={self.critic_epochs} must be >= 1 or None")
        if self.masked_row and not self.mask_known_obstacles:
            problems.append("mask_known_obstacles=False is the unmasked row (the name without _masked)")
        if problems:
            raise ValueError(f"{type(self).__name__}: " + "; ".join(problems) + ".")
        if self.env is not None:
            self._check_env_variant(self.env)

    def _check_env_variant(self, env: VecEnv) -> None:
        """The GCLA rows of Table 5 name the env's mechanism: refuse a mismatch rather than mislabel a run."""
        gcla, mine = getattr(self._mets_config(), "gcla", None), self.env_reads.get("gcla")
        if mine is not None and gcla is not None and gcla != mine:
            twin = type(self).variant_with(gcla=gcla)
            raise ValueError(
                f"{type(self).__name__} runs with the env's gcla={mine}, but the env has gcla={gcla}; make the env "
                f"with gcla={mine}" + (f", or use {twin.algo_name} for this env." if twin else ".")
            )

    @classmethod
    def variant_with(cls, **env_values: Any) -> type[MAPPO] | None:
        """The MAPPO variant that differs from this one only in the env values it reads (e.g. ``gcla``): the same
        critic, actor and masks, found among the declared variants; None if there is none."""

        def family(c: type[MAPPO]):
            yield c
            for sub in c.__subclasses__():
                yield from family(sub)

        wanted = {**cls.env_reads, **env_values}
        for c in family(MAPPO):
            same = (c.default_critic, c.masked_row, c.default_lsfv_conv_channels, c.default_policy_kwargs) == (
                cls.default_critic,
                cls.masked_row,
                cls.default_lsfv_conv_channels,
                cls.default_policy_kwargs,
            )
            if same and dict(c.env_reads) == wanted and "algo_name" in vars(c):
                return c
        return None

    def _setup_model(self) -> None:
        self._setup_lr_schedule()
        self.critic_lr_schedule = FloatSchedule(self.critic_learning_rate)
        self.set_random_seed(self.seed)
        self._fill_lsfv_window()
        self.policy = self.policy_class(  # type: ignore[assignment]
            self.observation_space,
            self.action_space,
            self.lr_schedule,
            critic_lr_schedule=self.critic_lr_schedule,
            **self.policy_kwargs,
        )
        self.policy = self.policy.to(self.device)
        if self.policy.team_critic:
            self._check_team_slots("a team critic (policy_kwargs={'team_critic': False} runs one per slot)")
            config = self._mets_config()
            if config is not None and config.reward_split != "shared":
                raise ValueError(
                    f"{type(self).__name__}: reward_split={config.reward_split!r} gives each UAV its own reward, which "
                    "a team critic (one value per team) cannot follow; allowed: reward_split='shared', or "
                    "policy_kwargs={'team_critic': False} (a critic per slot)."
                )
            self.critic_group = self.n_agents
        else:
            self.critic_group = 1
        # the buffer keeps the critic's input (the team's image, once per copy): computed in the rollout, not
        # again in every epoch, and a sixth smaller than the agent-specific image
        buffer_space = spaces.Dict({**self.observation_space.spaces, "state": self.policy.critic_input_space})
        if self.mask_known_obstacles:  # each step's masks, for training's log-probabilities
            buffer_space["action_mask"] = spaces.Box(0, 1, (self.action_space.n,), dtype=np.float32)
        self.rollout_buffer = ChunkedDictRolloutBuffer(
            self.n_steps,
            buffer_space,
            self.action_space,
            device=self.device,
            gamma=self.gamma,
            gae_lambda=self.gae_lambda,
            n_envs=self.n_envs,
            chunk_length=self.chunk_length,
            critic_state_shape=self.policy.critic_state_shape,
            group_size=self.critic_group,
        )
        self.clip_range = FloatSchedule(self.clip_range)
        if self.clip_range_vf is not None:
            self.clip_range_vf = FloatSchedule(self.clip_range_vf)
        self._critic_state = self.policy.initial_critic_state(self.n_envs // self.critic_group)

    def _fill_lsfv_window(self) -> None:
        """A convolutional actor (``policy_kwargs["lsfv_conv_channels"]``) reads the LSFV's place in the observation
        from the env's layout; kept in ``policy_kwargs``, so a saved model loads without an env."""
        if not self.policy_kwargs.get("lsfv_conv_channels") or self.policy_kwargs.get("lsfv_window") is not None:
            return
        config = self._mets_config()
        if config is None:
            raise ValueError(
                f"{type(self).__name__}: policy_kwargs lsfv_conv_channels={self.policy_kwargs['lsfv_conv_channels']} "
                "needs a METS env (to find the LSFV in the observation) or policy_kwargs lsfv_window=(start, side)."
            )
        self.policy_kwargs["lsfv_window"] = lsfv_window(config)

    @property
    def recurrent_critic(self) -> bool:
        return self.policy.critic_state_shape is not None

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_critic_state", "critic_lr_schedule"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy", "policy.actor_optimizer", "policy.critic_optimizer"], []

    # ------------------------------------------------------------------ rollouts
    def _group_values(self, critic_in: th.Tensor, episode_starts, advance: bool) -> th.Tensor:
        """Normalized values of every slot from the critics' inputs (``_critic_inputs``): the critic runs once
        per slot group (a copy's UAVs with a team critic), from the carried state, which it advances when
        ``advance``."""
        G = self.critic_group
        starts = (  # only a recurrent critic reads them
            th.as_tensor(np.asarray(episode_starts)[::G], dtype=th.float32, device=self.device)
            if self.recurrent_critic
            else None
        )
        values_norm, new_state = self.policy.critic_values_of_input(critic_in, self._critic_state, starts)
        if advance:
            self._critic_state = new_state
        return values_norm.repeat_interleave(G)

    def _critic_inputs(self, state_obs: th.Tensor) -> th.Tensor:
        """The critics' inputs from the VecEnv's state images: each slot group's first slot, through
        ``critic_input``."""
        return self.policy.critic_input(state_obs[:: self.critic_group])

    def _denormalizer(self):
        """Normalized values -> values, with the value statistics of now (they change in ``train`` only)."""
        return self.policy.value_norm.frozen_denormalizer() if self.use_value_norm else lambda values_norm: values_norm

    def _bootstrap_time_limits(self, rewards: np.ndarray, dones: np.ndarray, infos: list[dict], denormalize) -> None:
        """At a time-limit end, add γ V(terminal state) to the reward of each slot of the group (in place): the
        episode was cut, not ended, so its return goes on (SB3's PPO does the same per slot). The critic reads
        the terminal state from its carried state, which is not reset."""
        G = self.critic_group
        truncated = [
            i
            for i in range(0, len(dones), G)
            if dones[i] and infos[i].get("TimeLimit.truncated", False) and "terminal_observation" in infos[i]
        ]
        if not truncated:
            return
        groups = [i // G for i in truncated]
        terminal = th.as_tensor(np.stack([infos[i]["terminal_observation"]["state"] for i in truncated]), device=self.device)
        state = None if self._critic_state is None else self._critic_state[groups]
        with th.inference_mode():
            v_norm, _ = self.policy.critic_values(terminal, state, th.zeros(len(groups), device=self.device))
        v_term = denormalize(v_norm).cpu().numpy()
        for j, i in enumerate(truncated):
            rewards[i : i + G] += self.gamma * v_term[j]

    def collect_rollouts(
        self, env: VecEnv, callback: BaseCallback, rollout_buffer: ChunkedDictRolloutBuffer, n_rollout_steps: int
    ) -> bool:
        assert self._last_obs is not None, "No previous observation was provided"
        self.policy.set_training_mode(False)
        self.policy.critic_extractor.train(self.noisy_rollouts)  # NoisyNet exploration in the critic
        self.policy.reset_noise()
        n_steps = 0
        rollout_buffer.reset()
        callback.on_rollout_start()
        denormalize = self._denormalizer()

        # inference_mode: no_grad without autograd's version counters (less per-operation overhead); nothing
        # made here enters a backward pass (the buffer keeps NumPy copies)
        while n_steps < n_rollout_steps:
            rollout_buffer.store_critic_state(self._critic_state)
            masks = self._action_masks(env)
            with th.inference_mode():
                obs_tensor = obs_as_tensor(self._last_obs, self.device)
                actions, log_probs = self.policy(obs_tensor, action_masks=None if masks is None else th.as_tensor(masks))
                critic_in = self._critic_inputs(obs_tensor["state"])
                values_norm = self._group_values(critic_in, self._last_episode_starts, advance=True)
                values = denormalize(values_norm)
            actions = actions.cpu().numpy()
            new_obs, rewards, dones, infos = env.step(actions)
            self.num_timesteps += env.num_envs

            callback.update_locals(locals())
            if not callback.on_step():
                return False
            self._update_info_buffer(infos, dones)
            n_steps += 1

            self._bootstrap_time_limits(rewards, dones, infos, denormalize)

            rollout_buffer.add(
                {**self._last_obs, "state": critic_in.cpu().numpy(), **({} if masks is None else {"action_mask": masks})},
                actions.reshape(-1, 1),
                rewards,
                self._last_episode_starts,
                values,
                log_probs,
                value_norm=values_norm,
            )
            self._last_obs = new_obs
            self._last_episode_starts = dones

        with th.inference_mode():  # value of the last state, without advancing the carried critic state
            critic_in = self._critic_inputs(obs_as_tensor(new_obs["state"], self.device))
            v_norm = self._group_values(critic_in, dones, advance=False)
        rollout_buffer.compute_returns_and_advantage(last_values=denormalize(v_norm), dones=dones)
        callback.update_locals(locals())
        callback.on_rollout_end()
        return True

    # ------------------------------------------------------------------ known-obstacle masks
    def _action_masks(self, env: VecEnv) -> np.ndarray | None:
        """With ``mask_known_obstacles``: the env's action masks (num_envs, 9) bool, read as sb3-contrib's
        ``get_action_masks`` reads them; else None."""
        if not self.mask_known_obstacles:
            return None
        from sb3_contrib.common.maskable.utils import get_action_masks

        return get_action_masks(env).astype(bool)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False, action_masks=None):
        """SB3's ``predict``; with ``mask_known_obstacles``, over the moves ``action_masks`` (the env's
        ``action_masks()``, which evaluation passes) allows: handed to the policy's ``predict``, as sb3-contrib's
        MaskablePPO does."""
        masks = action_masks if self.mask_known_obstacles else None
        return self.policy.predict(observation, state, episode_start, deterministic, action_masks=masks)

    # ------------------------------------------------------------------ training
    def train(self) -> None:
        """``n_epochs`` passes over the rollout in minibatches, each an actor step (Eq. 17) and, in the first
        ``critic_epochs`` passes, a critic step (Eq. 20), on advantages normalized over the whole rollout; a
        ``target_kl`` ends training early."""
        self.policy.set_training_mode(True)
        progress = self._current_progress_remaining
        self._update_learning_rates()
        clip_range = self.clip_range(progress)
        clip_range_vf = None if self.clip_range_vf is None else self.clip_range_vf(progress)
        buffer: ChunkedDictRolloutBuffer = self.rollout_buffer
        buffer.normalize_advantages()  # over the whole rollout (official MAPPO), not per minibatch (SB3's PPO)

        logs: dict[str, list[float]] = {key: [] for key in ("policy", "entropy", "value", "approx_kl", "clip_fraction")}
        for epoch in range(self.n_epochs):
            stop = False
            for batch in buffer.get_chunks(self.batch_size, chunked=self.recurrent_critic):
                self.policy.reset_noise()
                actor_logs = self._actor_step(batch, clip_range)
                logs["approx_kl"].append(actor_logs["approx_kl"])
                if actor_logs["stop"]:
                    stop = True
                    if self.verbose >= 1:
                        print(f"Early stopping at epoch {epoch} because of reaching max kl: {actor_logs['approx_kl']:.2f}")
                    break
                if epoch < self.critic_epochs:
                    logs["value"].append(self._critic_step(batch, clip_range_vf))
                for key in ("policy", "entropy", "clip_fraction"):
                    logs[key].append(actor_logs[key])
            self._n_updates += 1
            if stop:
                break
        self._log_training(logs, clip_range)

    def _actor_step(self, batch: ChunkSamples, clip_range: float) -> dict[str, Any]:
        """One actor step on a minibatch: Eq. 17 (:func:`actor_loss`) over its UAV-steps, unless its approximate
        KL ends training (``stop``)."""
        masks = None if batch.action_masks is None else batch.action_masks.flatten(0, 2)
        log_prob, entropy = self.policy.evaluate_actions(batch.obs.flatten(0, 2), batch.actions.long().flatten(), masks)
        old_log_prob, advantages = batch.old_log_prob.flatten(), batch.advantages.flatten()
        loss, policy_loss, entropy_loss = actor_loss(log_prob, old_log_prob, advantages, entropy, clip_range, self.ent_coef)
        extra = self._actor_regularizer(batch.obs.flatten(0, 2), masks)
        if extra is not None:
            loss = loss + extra
        kl = approx_kl(log_prob, old_log_prob)
        stop = self._kl_stops(kl)
        if not stop and self._trains_actor():
            self._optimizer_step(self.policy.actor_optimizer, loss, self.policy.actor_parameters)
        with th.no_grad():
            clip_fraction = th.mean((th.abs(th.exp(log_prob - old_log_prob) - 1) > clip_range).float()).item()
        return {
            "policy": policy_loss.item(),
            "entropy": entropy_loss.item(),
            "clip_fraction": clip_fraction,
            "approx_kl": kl,
            "stop": stop,
        }

    def _actor_regularizer(self, obs: th.Tensor, masks: th.Tensor | None) -> th.Tensor | None:
        """A term a subclass adds to Eq. 17's loss, from the minibatch's actor inputs and masks (none here)."""
        return None

    def _trains_actor(self) -> bool:
        """Whether this rollout's actor steps change the actor (a subclass may train the critic alone first)."""
        return True

    def _kl_stops(self, kl: float) -> bool:
        """Whether a minibatch's approximate KL ends this rollout's training (SB3's PPO: above 1.5 ``target_kl``)."""
        return self.target_kl is not None and kl > 1.5 * self.target_kl

    def _critic_step(self, batch: ChunkSamples, clip_range_vf: float | None) -> float:
        """One critic step on a minibatch: Eq. 20 (:func:`critic_loss`) over its critic-steps (one per team with a
        team critic), on returns normalized by the running statistics, which this minibatch's returns update
        first; a recurrent critic unrolls each chunk from its stored state."""
        values_norm, _ = self.policy.critic_values_of_input(batch.states, batch.critic_states, batch.episode_starts)
        returns = batch.returns.flatten()
        if self.use_value_norm:
            self.policy.value_norm.update(returns)
            returns = self.policy.value_norm.normalize(returns)
        loss = critic_loss(values_norm.flatten(), batch.old_values_norm.flatten(), returns, clip_range_vf, self.huber_delta)
        self._optimizer_step(self.policy.critic_optimizer, self.vf_coef * loss, self.policy.critic_parameters)
        return loss.item()

    def _optimizer_step(self, optimizer: th.optim.Optimizer, loss: th.Tensor, parameters: list[th.nn.Parameter]) -> None:
        """A gradient step on ``loss``, its gradient norm clipped to ``max_grad_norm``."""
        optimizer.zero_grad()
        loss.backward()
        th.nn.utils.clip_grad_norm_(parameters, self.max_grad_norm)
        optimizer.step()

    def _update_learning_rates(self) -> None:
        """The actor's and the critic's learning rates from their schedules (SB3's ``_update_learning_rate``
        knows one optimizer and one schedule)."""
        actor_lr = self.lr_schedule(self._current_progress_remaining)
        critic_lr = self.critic_lr_schedule(self._current_progress_remaining)
        self.logger.record("train/learning_rate", actor_lr)
        self.logger.record("train/critic_learning_rate", critic_lr)
        update_learning_rate(self.policy.actor_optimizer, actor_lr)
        update_learning_rate(self.policy.critic_optimizer, critic_lr)

    def _log_training(self, logs: dict[str, list[float]], clip_range: float) -> None:
        buffer = self.rollout_buffer
        mean, var = self.policy.value_norm.mean_var()
        self.logger.record("train/entropy_loss", np.mean(logs["entropy"]))
        self.logger.record("train/policy_gradient_loss", np.mean(logs["policy"]))
        self.logger.record("train/value_loss", np.mean(logs["value"]))
        self.logger.record("train/approx_kl", np.mean(logs["approx_kl"]))
        self.logger.record("train/clip_fraction", np.mean(logs["clip_fraction"]))
        self.logger.record("train/explained_variance", explained_variance(buffer.values.flatten(), buffer.returns.flatten()))
        self.logger.record("train/value_norm_mean", mean.item())
        self.logger.record("train/value_norm_std", var.sqrt().item())
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)

    def learn(
        self: SelfMAPPO,
        total_timesteps: int,
        callback=None,
        log_interval: int = 1,
        tb_log_name: str = "MAPPO",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfMAPPO:
        return super().learn(total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar)


class STEEMAPPO(MAPPO):
    """``stee_mappo``: MAPPO with the STEE critic (§3.2.1), GCLA off."""

    default_critic = STEEExtractor
    algo_name = "stee_mappo"
    label = "STEE-MAPPO"
    search_space = "stee_mappo"
    env_reads = {"obs_type": "dict", "gcla": False}


class GCLAMAPPO(MAPPO):
    """``gcla_mappo``: MAPPO (MLP critic) on the env with the GCLA mechanism (§3.2.2)."""

    default_critic = StateMLPExtractor
    algo_name = "gcla_mappo"
    label = "GCLA-MAPPO"
    env_reads = {"obs_type": "dict", "gcla": True}


class ETSMAPPO(MAPPO):
    """``ets_mappo``: the paper's method (§3.3) — the STEE critic and the GCLA mechanism."""

    default_critic = STEEExtractor
    algo_name = "ets_mappo"
    label = "ETS-MAPPO"
    search_space = "stee_mappo"
    env_reads = {"obs_type": "dict", "gcla": True}


class STEEMAPPOMasked(STEEMAPPO):
    """``stee_mappo_masked``: STEE-MAPPO whose actor never takes a move ending within ``d_safe`` of a known
    obstacle (``mask_known_obstacles``). Ours, beside the paper's rows: the env and its rules are the same."""

    algo_name = "stee_mappo_masked"
    label = "STEE-MAPPO (masked)"
    masked_row = True


class ETSMAPPOMasked(ETSMAPPO):
    """``ets_mappo_masked``: ETS-MAPPO with the known-obstacle masks of :class:`STEEMAPPOMasked`."""

    algo_name = "ets_mappo_masked"
    label = "ETS-MAPPO (masked)"
    masked_row = True


class ETSMAPPOConv(ETSMAPPO):
    """``ets_mappo_conv``: ETS-MAPPO whose actor also reads convolutional features of its LSFV window
    (:class:`~sb3_mets.common.nets.lsfv_conv.LSFVConvActorNet`, 8 channels). Ours, beside the paper's rows: the
    observation is the same, only the actor's network differs."""

    algo_name = "ets_mappo_conv"
    label = "ETS-MAPPO (conv actor)"
    default_lsfv_conv_channels = 8


class EgoMAPPO(MAPPO):
    """``ego_mappo``: MAPPO on the ego observation, for any team size and map (docs/algorithms.md, "EGO-MAPPO").
    Ours. The actor reads the UAV's ego observation (docs/environment.md, "The ego observation"); the critic, one
    per slot (not a team critic: the teams of a mixed VecEnv differ in size), reads the team map (the whole map in
    blocks, ``obs_type="ego_dict"``'s state), so neither network's weights depend on the team size or the map.
    The known-obstacle masks are on.

    Before its first rollout the actor can be warm-started by imitating the greedy planner
    (:func:`~sb3_mets.mappo.imitation.dagger`), and the critic then trained alone on the imitating actor's
    rollouts, so that PPO starts from the planner's moves with values that fit them.

    :param imitation_timesteps: agent-steps of DAgger before PPO (0: no warm start); they come on top of the
        training budget, which counts PPO's agent-steps
    :param imitation_rounds: DAgger's rounds
    :param imitation_epochs: passes over the data after each round
    :param imitation_learning_rate: the actor's learning rate while it imitates (PPO's schedule takes over after)
    :param imitation_smoothing: the share of the imitation target spread over the allowed moves, so that the
        warm-started actor still samples other moves than the planner's for PPO to weigh
    :param imitation_coef: λ of the imitation term kept beside Eq. 17 during PPO: λ times the warm start's loss
        to the team plan's moves, read from the observation's plan part (``ego_plan``; 0: PPO alone)
    :param critic_warmup_rollouts: the first rollouts of PPO that train the critic only (the actor unchanged)
    :param kwargs: MAPPO's
    """

    algo_name = "ego_mappo"
    label = "EGO-MAPPO"
    search_space = "mappo"
    env_reads = {"obs_type": "ego_dict", "gcla": False}
    masked_row = True
    default_policy_kwargs = {"team_critic": False}

    def __init__(
        self,
        policy: str | type[MAPPOPolicy],
        env: GymEnv | str,
        imitation_timesteps: int = 0,
        imitation_rounds: int = 4,
        imitation_epochs: int = 5,
        imitation_learning_rate: float = 1e-3,
        imitation_smoothing: float = 0.0,
        imitation_coef: float = 0.0,
        critic_warmup_rollouts: int = 0,
        **kwargs: Any,
    ) -> None:
        self.imitation_timesteps = int(imitation_timesteps)
        self.imitation_rounds = int(imitation_rounds)
        self.imitation_epochs = int(imitation_epochs)
        self.imitation_learning_rate = float(imitation_learning_rate)
        self.imitation_smoothing = float(imitation_smoothing)
        self.imitation_coef = float(imitation_coef)
        self.critic_warmup_rollouts = int(critic_warmup_rollouts)
        #: the warm start's rounds, once done (saved with the model: a resumed run does not imitate again)
        self.imitation_log: list[dict[str, float]] | None = None
        super().__init__(policy, env, **kwargs)

    def _check_values(self) -> None:
        if self.imitation_timesteps < 0 or self.critic_warmup_rollouts < 0:
            raise ValueError(
                f"{type(self).__name__}: imitation_timesteps={self.imitation_timesteps} and critic_warmup_rollouts="
                f"{self.critic_warmup_rollouts} must be >= 0."
            )
        if not 0.0 <= self.imitation_smoothing < 1.0:
            raise ValueError(
                f"{type(self).__name__}: imitation_smoothing={self.imitation_smoothing} is invalid; allowed: 0 <= value < 1."
            )
        if self.imitation_coef < 0:
            raise ValueError(f"{type(self).__name__}: imitation_coef={self.imitation_coef} is invalid; allowed: >= 0.")
        config = self._mets_config()
        if self.imitation_coef and config is not None and not config.ego_plan:
            raise ValueError(
                f"{type(self).__name__}: imitation_coef={self.imitation_coef} reads the team plan's moves from the "
                "observation, but the env has ego_plan=False; allowed: ego_plan=True, or imitation_coef=0."
            )
        super()._check_values()

    def _setup_model(self) -> None:
        self._fill_plan_window()
        super()._setup_model()

    def _fill_plan_window(self) -> None:
        """A plan prior (``policy_kwargs["plan_prior"]``) reads the team plan's move from the env's ego layout;
        kept in ``policy_kwargs``, so a saved model loads without an env."""
        if not self.policy_kwargs.get("plan_prior") or self.policy_kwargs.get("plan_window") is not None:
            return
        config = self._mets_config()
        if config is None or not config.ego_plan:
            raise ValueError(
                f"{type(self).__name__}: policy_kwargs plan_prior={self.policy_kwargs['plan_prior']} reads the team "
                "plan's move from the observation; allowed: an env with ego_plan=True, or plan_prior=0."
            )
        self.policy_kwargs["plan_window"] = EgoLayout.of(config).plan_move_window()

    def learn(self, total_timesteps: int, *args, **kwargs):
        if self.imitation_timesteps and self.imitation_log is None:
            update_learning_rate(self.policy.actor_optimizer, self.imitation_learning_rate)
            self.imitation_log = dagger(
                self,
                self.env,
                self.imitation_timesteps,
                self.imitation_rounds,
                self.imitation_epochs,
                seed=self.seed,
                smoothing=self.imitation_smoothing,
            )
            self._last_obs = None  # PPO starts on a fresh reset (SB3's _setup_learn makes it)
        return super().learn(total_timesteps, *args, **kwargs)

    def _actor_regularizer(self, obs: th.Tensor, masks: th.Tensor | None) -> th.Tensor | None:
        """λ (``imitation_coef``) times the warm start's loss to the team plan's moves: PPO departs from the plan
        where the advantages outweigh it."""
        if not self.imitation_coef or not self._trains_actor():
            return None
        logits = self.policy.action_logits(obs, masks)
        moves = planned_moves(obs, EgoLayout.of(self._mets_config()))
        return self.imitation_coef * smoothed_cross_entropy(logits, moves, masks, self.imitation_smoothing)

    def _trains_actor(self) -> bool:
        """Not in the critic warm-up's rollouts."""
        return self._n_updates >= self.critic_warmup_rollouts * self.n_epochs
