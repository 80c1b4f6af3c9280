"""MAPPO (Yu et al. 2022) on SB3, and the paper's variants (SPEC §5, §3.3, Algorithm 1).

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

import os
from concurrent.futures import ThreadPoolExecutor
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

from sb3_mets.common.buffers import ChunkedDictRolloutBuffer
from sb3_mets.common.extractors import StateMLPExtractor, STEEExtractor
from sb3_mets.common.mets_model import METSModelMixin
from sb3_mets.mappo.policies import MAPPOPolicy

__all__ = ["MAPPO", "STEEMAPPO", "GCLAMAPPO", "ETSMAPPO"]

SelfMAPPO = TypeVar("SelfMAPPO", bound="MAPPO")


_CRITIC_THREADS: dict[int, ThreadPoolExecutor] = {}


def _critic_thread() -> ThreadPoolExecutor:
    """One worker thread, on one torch thread, shared by the models of this process (not a model attribute:
    nothing to exclude from saving or copying). Keyed by process id: a forked child has no copy of the
    parent's thread, and gets its own."""
    pid = os.getpid()
    if pid not in _CRITIC_THREADS:
        _CRITIC_THREADS[pid] = ThreadPoolExecutor(
            1, thread_name_prefix="mappo-critic-update", initializer=th.set_num_threads, initargs=(1,)
        )
    return _CRITIC_THREADS[pid]


class MAPPO(METSModelMixin, OnPolicyAlgorithm):
    """Multi-agent PPO with a centralized critic (``mappo``: MLP critic, GCLA off).

    :param policy: ``"MAPPOPolicy"`` (alias ``"MultiInputPolicy"``) or a policy class
    :param env: a parameter-shared METS VecEnv with Dict observations (``make_vec_env(..., obs_type="dict")``)
    :param learning_rate: actor learning rate or schedule (Table 1: 5e-4)
    :param critic_learning_rate: critic learning rate or schedule (Table 1: 5e-4; default: ``learning_rate``)
    :param n_steps: steps per env slot per rollout (a multiple of ``chunk_length``)
    :param batch_size: minibatch size in agent-steps (None: the whole rollout, official MAPPO's one minibatch)
    :param n_epochs: passes over each rollout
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
    :param parallel_updates: on each minibatch, run the critic's update in a second thread beside the
        actor's (they share no parameters), each on one torch thread, when torch has 2+ threads and there
        is no ``target_kl``. None (default): for a feed-forward critic only, where it cuts ``mappo``'s
        update time by ≈ 13% on 2 cores; a recurrent critic (STEE) costs several times the actor, and on one
        thread it loses more than the overlap gains (docs/PERFORMANCE.md). The same seed gives the same run
        either way, though not the same bits as the other setting (a matrix product on 1 thread vs 2).
    :param n_agents: UAVs per env copy (consecutive VecEnv slots); None: read from the METS env's config.
        A team critic (``policy_kwargs={"team_critic": True}``, the default) runs once per copy.
    """

    policy_aliases: ClassVar[dict[str, type]] = {"MAPPOPolicy": MAPPOPolicy, "MultiInputPolicy": MAPPOPolicy}
    #: default critic features extractor of this variant
    default_critic: ClassVar[type] = StateMLPExtractor
    #: the env's ``gcla`` this variant stands for (None: any)
    gcla: ClassVar[bool | None] = False

    def __init__(
        self,
        policy: str | type[MAPPOPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 5e-4,
        critic_learning_rate: float | Schedule | None = None,
        n_steps: int = 200,
        batch_size: int | None = None,
        n_epochs: int = 5,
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
        parallel_updates: bool | None = None,
        n_agents: int | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        policy_kwargs = dict(policy_kwargs or {})
        policy_kwargs.setdefault("critic_extractor_class", self.default_critic)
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
        self.clip_range = clip_range
        self.clip_range_vf = clip_range_vf
        self.huber_delta = huber_delta
        self.use_value_norm = use_value_norm
        self.chunk_length = chunk_length
        self.noisy_rollouts = noisy_rollouts
        self.target_kl = target_kl
        self.parallel_updates = parallel_updates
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
        if self.parallel_updates not in (None, True, False):
            problems.append(f"parallel_updates={self.parallel_updates!r} must be True, False or None (automatic)")
        if problems:
            raise ValueError(f"{type(self).__name__}: " + "; ".join(problems) + ".")
        if self.env is not None:
            self._check_env_variant(self.env)

    def _check_env_variant(self, env: VecEnv) -> None:
        """The GCLA rows of SPEC §5 name the env's mechanism: refuse a mismatch rather than mislabel a run."""
        gcla = getattr(self._mets_config(), "gcla", None)
        if self.gcla is not None and gcla is not None and gcla != self.gcla:
            others = {
                (False, False): "mappo",
                (False, True): "stee_mappo",
                (True, False): "gcla_mappo",
                (True, True): "ets_mappo",
            }
            stee = self.default_critic is STEEExtractor
            raise ValueError(
                f"{type(self).__name__} runs with the env's gcla={self.gcla}, but the env has gcla={gcla}; make the env "
                f"with gcla={self.gcla}, or use {others[(gcla, stee)]} for this env."
            )

    def _setup_model(self) -> None:
        self._setup_lr_schedule()
        self.critic_lr_schedule = FloatSchedule(self.critic_learning_rate)
        self.set_random_seed(self.seed)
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
            self.critic_group = self.n_agents
        else:
            self.critic_group = 1
        # the buffer keeps the critic's input (the team's image, once per copy): computed in the rollout, not
        # again in every epoch, and a sixth smaller than the agent-specific image
        buffer_space = spaces.Dict({**self.observation_space.spaces, "state": self.policy.critic_input_space})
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
            with th.inference_mode():
                obs_tensor = obs_as_tensor(self._last_obs, self.device)
                actions, log_probs = self.policy(obs_tensor)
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

            # time-limit ends: bootstrap with V(terminal state), the critic state running on (no reset)
            G = self.critic_group
            truncated = [
                i
                for i in range(0, len(dones), G)
                if dones[i] and infos[i].get("TimeLimit.truncated", False) and "terminal_observation" in infos[i]
            ]
            if truncated:
                groups = [i // G for i in truncated]
                terminal = th.as_tensor(
                    np.stack([infos[i]["terminal_observation"]["state"] for i in truncated]), device=self.device
                )
                state = None if self._critic_state is None else self._critic_state[groups]
                with th.inference_mode():
                    v_norm, _ = self.policy.critic_values(terminal, state, th.zeros(len(groups), device=self.device))
                v_term = denormalize(v_norm).cpu().numpy()
                for j, i in enumerate(truncated):
                    rewards[i : i + G] += self.gamma * v_term[j]

            rollout_buffer.add(
                {**self._last_obs, "state": critic_in.cpu().numpy()},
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

    # ------------------------------------------------------------------ training
    def _update_learning_rate(self, optimizers) -> None:
        actor_lr = self.lr_schedule(self._current_progress_remaining)
        critic_lr = self.critic_lr_schedule(self._current_progress_remaining)
        self.logger.record("train/learning_rate", actor_lr)
        self.logger.record("train/critic_learning_rate", critic_lr)
        update_learning_rate(self.policy.actor_optimizer, actor_lr)
        update_learning_rate(self.policy.critic_optimizer, critic_lr)

    def _huber(self, error: th.Tensor) -> th.Tensor:
        return F.huber_loss(error, th.zeros_like(error), reduction="none", delta=self.huber_delta)

    def _actor_update(self, batch, clip_range: float) -> tuple[float, float, float, float]:
        """One step of the actor on a minibatch: the clipped surrogate (Eq. 17) with an entropy bonus.
        Returns (policy loss, entropy loss, clip fraction, approximate KL)."""
        obs = batch.observations
        flat_obs = obs["obs"].flatten(0, 2)
        actions = batch.actions.long().flatten()
        log_prob, entropy = self.policy.evaluate_actions(flat_obs, actions)
        old_log_prob = batch.old_log_prob.flatten()
        advantages = batch.advantages.flatten()
        log_ratio = log_prob - old_log_prob
        ratio = th.exp(log_ratio)
        policy_loss = -th.min(advantages * ratio, advantages * th.clamp(ratio, 1 - clip_range, 1 + clip_range)).mean()
        entropy_loss = -entropy.mean()
        with th.no_grad():
            approx_kl = th.mean((ratio - 1) - log_ratio).item()
            clip_fraction = th.mean((th.abs(ratio - 1) > clip_range).float()).item()
        if not self._kl_stops(approx_kl):  # (no step when training stops here)
            self.policy.actor_optimizer.zero_grad()
            (policy_loss + self.ent_coef * entropy_loss).backward()
            th.nn.utils.clip_grad_norm_(self.policy.actor_parameters, self.max_grad_norm)
            self.policy.actor_optimizer.step()
        return policy_loss.item(), entropy_loss.item(), clip_fraction, approx_kl

    def _kl_stops(self, approx_kl: float) -> bool:
        """Whether the approximate KL of a minibatch ends this rollout's training (``target_kl``)."""
        return self.target_kl is not None and approx_kl > 1.5 * self.target_kl

    def _critic_update(self, batch, clip_range_vf: float | None) -> float:
        """One step of the critic on a minibatch: Huber loss on normalized returns, clipped in the max form
        (Eq. 20); one critic per slot group, on its first slot's state, returns and old values (T, N)."""
        obs = batch.observations
        value_norm = self.policy.value_norm
        values_norm, _ = self.policy.critic_values_of_input(
            obs["state"][:, :, 0], batch.critic_states, batch.episode_starts[:, :, 0]
        )
        values_norm = values_norm.flatten()
        returns = batch.returns[:, :, 0].flatten()
        if self.use_value_norm:
            value_norm.update(returns)
            returns = value_norm.normalize(returns)
        loss_unclipped = self._huber(returns - values_norm)
        if clip_range_vf is not None:
            old = batch.old_values_norm[:, :, 0].flatten()
            clipped = old + th.clamp(values_norm - old, -clip_range_vf, clip_range_vf)
            value_loss = th.max(loss_unclipped, self._huber(returns - clipped)).mean()
        else:
            value_loss = loss_unclipped.mean()
        self.policy.critic_optimizer.zero_grad()
        (self.vf_coef * value_loss).backward()
        th.nn.utils.clip_grad_norm_(self.policy.critic_parameters, self.max_grad_norm)
        self.policy.critic_optimizer.step()
        return value_loss.item()

    def _update_pool(self):
        """The thread for the critic's updates when they run beside the actor's (see ``parallel_updates``),
        else None."""
        wanted = not self.recurrent_critic if self.parallel_updates is None else self.parallel_updates
        if not wanted or self.target_kl is not None or th.get_num_threads() < 2:
            return None
        return _critic_thread()

    def train(self) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate(None)
        clip_range = self.clip_range(self._current_progress_remaining)
        clip_range_vf = None if self.clip_range_vf is None else self.clip_range_vf(self._current_progress_remaining)
        buffer: ChunkedDictRolloutBuffer = self.rollout_buffer
        buffer.normalize_advantages()
        value_norm = self.policy.value_norm

        pg_losses, value_losses, entropy_losses, clip_fractions, approx_kls = [], [], [], [], []
        continue_training = True
        pool = self._update_pool()
        n_threads = th.get_num_threads()
        if pool:  # one thread each: the actor's here, the critic's in the pool (2 each would oversubscribe)
            th.set_num_threads(1)
        try:
            for _epoch in range(self.n_epochs):
                for batch in buffer.get_chunks(self.batch_size, chunked=self.recurrent_critic):
                    self.policy.reset_noise()
                    # the critic's update reads nothing the actor's changes: on 2+ cores it runs beside it
                    critic_done = pool.submit(self._critic_update, batch, clip_range_vf) if pool else None
                    policy_loss, entropy_loss, clip_fraction, approx_kl = self._actor_update(batch, clip_range)
                    approx_kls.append(approx_kl)
                    if self._kl_stops(approx_kl):  # (no pool with a target_kl)
                        continue_training = False
                        if self.verbose >= 1:
                            print(f"Early stopping at epoch {_epoch} because of reaching max kl: {approx_kl:.2f}")
                        break
                    value_loss = critic_done.result() if critic_done else self._critic_update(batch, clip_range_vf)
                    pg_losses.append(policy_loss)
                    value_losses.append(value_loss)
                    entropy_losses.append(entropy_loss)
                    clip_fractions.append(clip_fraction)
                self._n_updates += 1
                if not continue_training:
                    break
        finally:
            th.set_num_threads(n_threads)

        explained_var = explained_variance(buffer.values.flatten(), buffer.returns.flatten())
        mean, var = value_norm.mean_var()
        self.logger.record("train/entropy_loss", np.mean(entropy_losses))
        self.logger.record("train/policy_gradient_loss", np.mean(pg_losses))
        self.logger.record("train/value_loss", np.mean(value_losses))
        self.logger.record("train/approx_kl", np.mean(approx_kls))
        self.logger.record("train/clip_fraction", np.mean(clip_fractions))
        self.logger.record("train/explained_variance", explained_var)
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
    gcla = False


class GCLAMAPPO(MAPPO):
    """``gcla_mappo``: MAPPO (MLP critic) on the env with the GCLA mechanism (§3.2.2)."""

    default_critic = StateMLPExtractor
    gcla = True


class ETSMAPPO(MAPPO):
    """``ets_mappo``: the paper's method (§3.3) — the STEE critic and the GCLA mechanism."""

    default_critic = STEEExtractor
    gcla = True
