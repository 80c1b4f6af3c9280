"""The base of the off-policy multi-agent learners (QMIX, IQL, MADDPG, MATD3) on SB3's ``OffPolicyAlgorithm``.

SB3 collects the rollouts (``collect_rollouts``: steps, callbacks, terminal observations, logging); what
is multi-agent lives here:

- the replay stores joint transitions (:class:`~sb3_mets.common.buffers.joint.JointReplayBuffer`): each env
  copy's UAVs (consecutive VecEnv slots) regrouped, the team reward, and the global state;
- exploration is ε-greedy per UAV slot, with a linear annealing (SB3's DQN flips one coin for all slots at
  once, which would make the whole team random or greedy together); during ``learning_starts`` every
  slot acts at random;
- ``train`` runs ``gradient_steps`` updates of the subclass's ``_train_step`` and refreshes the target
  networks every ``target_update_interval`` updates (``tau`` = 1: a hard copy).

Budgets follow SB3: ``total_timesteps`` and ``learning_starts`` count agent-steps (VecEnv slots); batches
and the buffer count joint transitions (one per env copy and env step).
"""

from __future__ import annotations

import os
from typing import Any, ClassVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.type_aliases import GymEnv, Schedule
from stable_baselines3.common.utils import LinearSchedule

from sb3_mets.common.buffers.joint import JointReplayBuffer, JointSamples
from sb3_mets.common.learners.mets_model import METSModelMixin

__all__ = ["JointOffPolicyAlgorithm"]


class JointOffPolicyAlgorithm(METSModelMixin, OffPolicyAlgorithm):
    """An off-policy learner over the joint transitions of a parameter-shared METS VecEnv.

    :param policy: the policy class (or its alias)
    :param env: a parameter-shared METS VecEnv (``make_vec_env``); Dict observations when the learner reads
        the global state
    :param learning_rate: learning rate or schedule (Table 1: 5e-4)
    :param buffer_size: joint transitions kept in the replay
    :param learning_starts: agent-steps of uniform random actions before learning starts
    :param batch_size: joint transitions per gradient step
    :param tau: target update coefficient (1: hard copy)
    :param gamma: discount (Table 1: 0.99)
    :param train_freq: update every ``train_freq`` VecEnv steps (or ``(n, "episode")``)
    :param gradient_steps: gradient steps per update
    :param target_update_interval: gradient steps between target updates
    :param exploration_fraction: fraction of the budget over which ε anneals
    :param exploration_initial_eps: ε at the start
    :param exploration_final_eps: ε after the annealing
    :param max_grad_norm: gradient-norm clip
    :param bootstrap_time_limit: treat the time-limit end of an episode as a truncation and bootstrap from the
        value of its last state (SB3's convention); None: only for a learner that does not read the global state.
        The state holds the fraction of time left (docs/environment.md, "Observation and state"), so for a
        value of the state the horizon is part of the task: the last state is then a true terminal state.
        Bootstrapping from it would ask the network for the value of a state it is never trained on (no
        transition starts there), an estimate nothing corrects; measured on QMIX, that let Q_tot grow without
        bound and the greedy policy collapse (docs/algorithms.md).
    :param reward_scale: the learner sees rewards multiplied by this (its values are in those units; acting
        and evaluation are unchanged)
    :param n_agents: UAVs per env copy; None: read from the METS env's config
    """

    #: the env values the learner reads: the Dict observation (its networks read the global state), GCLA off, the
    #: team's reward (its buffer keeps one reward per team step)
    env_reads: ClassVar[dict[str, Any]] = {"obs_type": "dict", "gcla": False, "reward_split": "shared"}

    @property
    def uses_state(self) -> bool:
        """Whether the learner reads the global state (the Dict observation's ``"state"``)."""
        return self.env_reads["obs_type"] == "dict"

    def __init__(
        self,
        policy: str | type,
        env: GymEnv | str,
        learning_rate: float | Schedule = 5e-4,
        buffer_size: int = 50_000,
        learning_starts: int = 30_000,
        batch_size: int = 256,
        tau: float = 1.0,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        target_update_interval: int = 200,
        exploration_fraction: float = 0.2,
        exploration_initial_eps: float = 1.0,
        exploration_final_eps: float = 0.05,
        max_grad_norm: float = 10.0,
        bootstrap_time_limit: bool | None = None,
        reward_scale: float = 1.0,
        n_agents: int | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        super().__init__(
            policy,
            env,
            learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            policy_kwargs=policy_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            seed=seed,
            support_multi_env=True,
            sde_support=False,
            supported_action_spaces=(spaces.Discrete,),
        )
        self.target_update_interval = target_update_interval
        self.exploration_fraction = exploration_fraction
        self.exploration_initial_eps = exploration_initial_eps
        self.exploration_final_eps = exploration_final_eps
        self.exploration_rate = exploration_initial_eps
        self.max_grad_norm = max_grad_norm
        self.bootstrap_time_limit = (not self.uses_state) if bootstrap_time_limit is None else bootstrap_time_limit
        self.reward_scale = reward_scale
        self._bind_mets_env(n_agents)
        problems = []
        if batch_size < 1:
            problems.append(f"batch_size={batch_size} must be >= 1")
        if target_update_interval < 1:
            problems.append(f"target_update_interval={target_update_interval} must be >= 1")
        if not 0.0 <= exploration_final_eps <= 1.0 or not 0.0 <= exploration_initial_eps <= 1.0:
            problems.append("exploration_initial_eps and exploration_final_eps must lie in [0, 1]")
        if not 0.0 < tau <= 1.0:
            problems.append(f"tau={tau} must lie in (0, 1]")
        if problems:
            raise ValueError(f"{type(self).__name__}: " + "; ".join(problems) + ".")
        if _init_setup_model:
            self._setup_model()

    # ------------------------------------------------------------------ set-up
    def _setup_model(self) -> None:
        self._setup_lr_schedule()
        self.set_random_seed(self.seed)
        self._check_team_slots("a joint replay")
        self.replay_buffer = JointReplayBuffer(
            self.buffer_size,
            self.observation_space,
            self.action_space,
            device=self.device,
            n_envs=self.n_envs,
            n_agents=self.n_agents,
            store_state=self.uses_state,
            handle_timeout_termination=self.bootstrap_time_limit,
        )
        self.policy = self.policy_class(  # type: ignore[assignment]
            self.observation_space, self.action_space, self.lr_schedule, n_agents=self.n_agents, **self.policy_kwargs
        )
        self.policy = self.policy.to(self.device)
        self._convert_train_freq()
        self.exploration_schedule = LinearSchedule(
            self.exploration_initial_eps, self.exploration_final_eps, self.exploration_fraction
        )

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "exploration_schedule"]

    def save_replay_buffer(self, path) -> None:
        """SB3's, atomically for a file path (a temporary file, then a rename)."""
        if isinstance(path, (str, os.PathLike)):
            from stable_baselines3.common.save_util import save_to_pkl

            from sb3_mets.common.records.io import atomic_open

            with atomic_open(path, "wb") as f:
                save_to_pkl(f, self.replay_buffer, self.verbose)
        else:
            super().save_replay_buffer(path)

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy", *(f"policy.{name}" for name in self.policy.optimizer_names)], []

    def load_replay_buffer(self, path, truncate_last_traj: bool = True) -> None:
        """Load a replay saved by :meth:`save_replay_buffer` (SB3's asks for its own ReplayBuffer class)."""
        from stable_baselines3.common.save_util import load_from_pkl

        buffer = load_from_pkl(path, self.verbose)
        if not isinstance(buffer, JointReplayBuffer):
            raise ValueError(f"{path} holds a {type(buffer).__name__}, not the JointReplayBuffer of {type(self).__name__}.")
        if (buffer.n_copies, buffer.n_agents) != (self.replay_buffer.n_copies, self.replay_buffer.n_agents):
            raise ValueError(
                f"{path} was filled by {buffer.n_copies} env copies of {buffer.n_agents} UAVs; this run has "
                f"{self.replay_buffer.n_copies} of {self.replay_buffer.n_agents}."
            )
        buffer.device = self.device
        self.replay_buffer = buffer

    def _optimizers(self) -> list[th.optim.Optimizer]:
        return [getattr(self.policy, name) for name in self.policy.optimizer_names]

    # ------------------------------------------------------------------ acting
    def _random_actions(self, n: int) -> np.ndarray:
        return np.random.randint(0, int(self.action_space.n), size=n)  # SB3 seeds NumPy's generator (set_random_seed)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False):
        """The policy's actions; with ``deterministic=False``, each slot is replaced at random with probability ε."""
        actions, state = self.policy.predict(observation, state, episode_start, deterministic)
        if not deterministic and self.exploration_rate > 0:
            actions = np.array(actions, copy=True)
            flat = actions.reshape(-1)
            explore = np.random.random_sample(flat.shape[0]) < self.exploration_rate
            flat[explore] = self._random_actions(int(explore.sum()))
        return actions, state

    def _sample_action(self, learning_starts: int, action_noise=None, n_envs: int = 1) -> tuple[np.ndarray, np.ndarray]:
        if self.num_timesteps < learning_starts:
            actions = self._random_actions(n_envs)
        else:
            actions, _ = self.predict(self._last_obs, deterministic=False)
        return actions, actions

    def _on_step(self) -> None:
        self.exploration_rate = self.exploration_schedule(self._current_progress_remaining)
        self.logger.record("rollout/exploration_rate", self.exploration_rate)

    # ------------------------------------------------------------------ learning
    def train(self, gradient_steps: int, batch_size: int = 256) -> None:
        # no set_training_mode: these networks have no layer whose behaviour depends on it (no dropout or
        # batch norm), and switching every module on every update costs more than a small update
        self._update_learning_rate(self._optimizers())
        logs: dict[str, list[float]] = {}
        for _ in range(gradient_steps):
            samples = self.replay_buffer.sample(batch_size)  # type: ignore[union-attr]
            if self.reward_scale != 1.0:
                samples = samples._replace(rewards=samples.rewards * self.reward_scale)
            for key, value in self._train_step(samples).items():
                logs.setdefault(key, []).append(value)
            self._n_updates += 1
            if self._n_updates % self.target_update_interval == 0:
                self.policy.update_targets(self.tau)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        for key, values in logs.items():
            self.logger.record(f"train/{key}", float(np.mean(values)))

    def _train_step(self, samples: JointSamples) -> dict[str, float]:
        """One gradient step on a batch; returns the figures to log (losses, ...)."""
        raise NotImplementedError

    def _clip_and_step(self, optimizer: th.optim.Optimizer, loss: th.Tensor, params) -> None:
        optimizer.zero_grad()
        loss.backward()
        th.nn.utils.clip_grad_norm_(params, self.max_grad_norm)
        optimizer.step()
