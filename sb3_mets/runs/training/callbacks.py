"""SB3 callbacks for METS runs."""

from __future__ import annotations

import os

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.vec_env import sync_envs_normalization

from sb3_mets.envs.core import METRIC_KEYS

__all__ = ["METSMetricsCallback", "METSEvalCallback"]

_LOGGED = tuple(k for k in METRIC_KEYS if k not in ("episode_reward", "length"))  # SB3 logs r and l itself


class METSMetricsCallback(BaseCallback):
    """Logs the METS episode metrics (docs/environment.md, "Reward and metrics") beside SB3's
    ``rollout/ep_rew_mean``, and the budget in env steps and episodes (SB3 counts agent-steps, one per UAV
    slot: docs/environment.md, "Protocol").

    Reads ``model.ep_info_buffer``, which :class:`~sb3_mets.envs.vec_env.METSVecMonitor` fills with the
    metrics; records ``rollout/ep_<metric>_mean``, ``time/env_steps`` and ``time/episodes``.
    """

    def __init__(self, n_uavs: int, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.n_uavs = n_uavs
        self.episodes = 0

    def _on_training_start(self) -> None:
        from sb3_mets.envs.vec_env import team_starts

        self._starts = team_starts(self.training_env, self.n_uavs)

    def _on_step(self) -> bool:
        dones = self.locals.get("dones")
        if dones is not None:
            self.episodes += int(np.asarray(dones)[self._starts].sum())
        return True

    def _on_rollout_end(self) -> None:
        buffer = [ep for ep in self.model.ep_info_buffer if all(k in ep for k in _LOGGED)]
        if buffer:
            for key in _LOGGED:
                self.logger.record(f"rollout/ep_{key}_mean", float(np.mean([ep[key] for ep in buffer])))
        # team steps: a VecEnv step is one per team (env copy) and one agent-step per slot
        self.logger.record("time/env_steps", self.model.num_timesteps * len(self._starts) // self.training_env.num_envs)
        self.logger.record("time/episodes", self.episodes)


class METSEvalCallback(EvalCallback):
    """SB3's EvalCallback, counting team episodes and logging the METS metrics (``eval/<metric>``).

    Writes ``evaluations.npz`` as SB3 does (``timesteps``, ``results``, ``ep_lengths``) plus one array per
    METS metric (evaluations × episodes), and keeps ``best_model.zip`` by mean episode reward.

    :param n_agents: UAVs per env copy of ``eval_env``
    :param seed: seed of every evaluation (the same layouts each time, so that evaluations compare), or None
    Other parameters: as SB3's ``EvalCallback``.
    """

    def __init__(self, eval_env, n_agents: int, seed: int | None = None, **kwargs) -> None:
        super().__init__(eval_env, **kwargs)
        self.n_agents = n_agents
        self.eval_seed = seed
        self.evaluations_metrics: dict[str, list[list[float]]] = {k: [] for k in METRIC_KEYS}
        self._start_timesteps = 0

    def _save_evaluations(self) -> None:
        from sb3_mets.common.records.io import atomic_open

        path = self.log_path if self.log_path.endswith(".npz") else self.log_path + ".npz"
        with atomic_open(path, "wb") as f:  # a crash mid-write keeps the previous file
            np.savez(
                f,
                timesteps=self.evaluations_timesteps,
                results=self.evaluations_results,
                ep_lengths=self.evaluations_length,
                **{k: np.array(v) for k, v in self.evaluations_metrics.items()},
            )

    def resume_from(self, path: str) -> None:
        """Continue the evaluations of an interrupted run: its ``evaluations.npz`` and best mean reward."""
        if not os.path.isfile(path):
            return
        with np.load(path) as data:
            self.evaluations_timesteps = data["timesteps"].tolist()
            self.evaluations_results = data["results"].tolist()
            self.evaluations_length = data["ep_lengths"].tolist()
            for k in METRIC_KEYS:
                if k in data.files:
                    self.evaluations_metrics[k] = data[k].tolist()
        if self.evaluations_results:
            self.best_mean_reward = max(float(np.mean(r)) for r in self.evaluations_results)

    def _on_training_start(self) -> None:
        super()._on_training_start()
        self._start_timesteps = self.model.num_timesteps  # above 0 when the run is resumed
        if self._block_missed():
            self.num_timesteps = self.model.num_timesteps
            self._evaluate()

    def _block_agent_steps(self) -> int:
        """Agent-steps between evaluations: ``eval_freq`` VecEnv steps of one agent-step per slot."""
        return self.eval_freq * self.training_env.num_envs

    def _evaluation_due(self) -> bool:
        """Whether this VecEnv step ends a block of ``eval_freq`` of them, counted over the whole run.

        SB3's test is ``n_calls % eval_freq == 0``, but ``n_calls`` starts again at 0 when a run is resumed,
        which would move every later evaluation off the first command's schedule; the run's timestep count does
        not. A timestep already evaluated (an on-policy learner resumes from its last whole rollout) is not
        evaluated again.
        """
        if self.eval_freq <= 0 or self.num_timesteps % self._block_agent_steps() != 0:
            return False
        return not self.evaluations_timesteps or self.num_timesteps > self.evaluations_timesteps[-1]

    def _block_missed(self) -> bool:
        """Whether a resumed run ended a block without its evaluation (the interruption came during it): that
        block is evaluated before the training goes on, so that every block is evaluated once."""
        if self.eval_freq <= 0 or self._start_timesteps < self._block_agent_steps():
            return False
        last = self._start_timesteps // self._block_agent_steps() * self._block_agent_steps()
        return not self.evaluations_timesteps or self.evaluations_timesteps[-1] < last

    def _on_step(self) -> bool:
        return self._evaluate() if self._evaluation_due() else True

    def _evaluate(self) -> bool:
        """One evaluation of ``n_eval_episodes`` team episodes: recorded, saved, logged; the best model kept."""
        from sb3_mets.runs.evaluation.flights import evaluate_team
        from sb3_mets.runs.evaluation.stats import summarize

        if self.model.get_vec_normalize_env() is not None:
            sync_envs_normalization(self.training_env, self.eval_env)
        episodes = evaluate_team(
            self.model,
            self.eval_env,
            self.n_eval_episodes,
            self.n_agents,
            deterministic=self.deterministic,
            seed=self.eval_seed,
        )
        rewards = [e["episode_reward"] for e in episodes]
        lengths = [e["length"] for e in episodes]
        self.evaluations_timesteps.append(self.num_timesteps)
        self.evaluations_results.append(rewards)
        self.evaluations_length.append(lengths)
        for k in METRIC_KEYS:
            self.evaluations_metrics[k].append([e[k] for e in episodes])
        if self.log_path is not None:
            self._save_evaluations()
        stats = summarize(episodes)
        mean_reward, std_reward = stats["episode_reward"]
        self.last_mean_reward = mean_reward
        if self.verbose >= 1:
            from sb3_mets.envs.vec_env import team_starts

            teams = len(team_starts(self.training_env, self.n_agents))  # env steps: one per team and VecEnv step
            env_steps = self.num_timesteps * teams // self.training_env.num_envs
            print(
                f"Eval num_timesteps={self.num_timesteps} (env steps {env_steps}), "
                f"episode_reward={mean_reward:.2f} +/- {std_reward:.2f}, "
                f"coverage={stats['coverage_rate'][0]:.3f}, first_searches={stats['first_searches'][0]:.2f}, "
                f"searches_again={stats['searches_again'][0]:.2f}, collisions={stats['collisions'][0]:.2f}"
            )
        self.logger.record("eval/mean_reward", mean_reward)
        self.logger.record("eval/mean_ep_length", float(np.mean(lengths)))
        for k in METRIC_KEYS:
            if k not in ("episode_reward", "length"):
                self.logger.record(f"eval/{k}", stats[k][0])
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(self.num_timesteps)
        if mean_reward > self.best_mean_reward:
            if self.verbose >= 1:
                print("New best mean reward!")
            if self.best_model_save_path is not None:
                self.model.save(os.path.join(self.best_model_save_path, "best_model"))
            self.best_mean_reward = mean_reward
            if self.callback_on_new_best is not None:
                return self.callback_on_new_best.on_step()
        if self.callback is not None:
            return self._on_event()
        return True


class METSTrialEvalCallback(METSEvalCallback):
    """For an Optuna trial: each evaluation reports the mean of ``metric`` over its team episodes to the trial,
    and stops the training when the pruner says so (``is_pruned``)."""

    def __init__(self, eval_env, trial, n_agents: int, metric: str = "episode_reward", **kwargs) -> None:
        super().__init__(eval_env, n_agents=n_agents, **kwargs)
        if metric not in METRIC_KEYS:
            raise ValueError(f"metric={metric!r} is invalid; allowed: {', '.join(METRIC_KEYS)}.")
        self.trial, self.metric = trial, metric
        self.eval_idx, self.is_pruned, self.last_metric = 0, False, float("-inf")

    def _on_step(self) -> bool:
        evaluated = len(self.evaluations_results)
        super()._on_step()  # evaluates when the schedule says so (``_evaluation_due``)
        if len(self.evaluations_results) == evaluated:
            return True
        self.last_metric = float(np.mean(self.evaluations_metrics[self.metric][-1]))
        self.eval_idx += 1
        self.trial.report(self.last_metric, self.eval_idx)
        if self.trial.should_prune():
            self.is_pruned = True
            return False
        return True
