"""rl_zoo3's ExperimentManager for METS: each override says what differs from the RL Zoo and why (the METS VecEnvs,
env kwargs that update the config's, team-episode evaluations, resumed runs, Optuna trials on a METS metric).
rl_zoo3 looks algorithms, samplers and converters up in its module-level tables (``ALGOS``, ``HYPERPARAMS_SAMPLER``,
``HYPERPARAMS_CONVERTER``): ours are added to them when this module is imported. The rest goes through ``super()``.
"""

from __future__ import annotations

import inspect
import os
import sys
import uuid
import warnings
import zipfile
from collections import OrderedDict
from pprint import pprint
from typing import Any

from rl_zoo3.exp_manager import ExperimentManager
from rl_zoo3.hyperparams_opt import HYPERPARAMS_CONVERTER, HYPERPARAMS_SAMPLER
from rl_zoo3.utils import ALGOS as ZOO_ALGOS
from stable_baselines3.common.vec_env import VecEnv

from sb3_mets.algos import ALGOS
from sb3_mets.envs import METSConfig, build_vec_env
from sb3_mets.envs.vec_env import vec_env_slots
from sb3_mets.hpo import CONVERTERS, SAMPLERS, open_study, run_trial, write_study_report
from sb3_mets.runs.errors import RunError
from sb3_mets.runs.folders.files import default_config_path, read_zoo_entry
from sb3_mets.runs.folders.resume import shorter_path
from sb3_mets.runs.folders.values import parse_policy_kwargs
from sb3_mets.runs.training.callbacks import METSEvalCallback, METSMetricsCallback
from sb3_mets.runs.training.checks import (
    budget_overshoot,
    check_hyperparameter_keys,
    drop_unsupported_zoo_keys,
    merged_env_kwargs,
)
from sb3_mets.runs.training.session import Continuing, run_logger

__all__ = ["METSExperimentManager", "EVAL_SEED_OFFSET"]

# the additions to rl_zoo3's tables (see the module docstring); none of our names is one of rl_zoo3's
ZOO_ALGOS.update(ALGOS)
HYPERPARAMS_SAMPLER.update(SAMPLERS)
HYPERPARAMS_CONVERTER.update(CONVERTERS)

#: evaluation envs are seeded ``seed + EVAL_SEED_OFFSET``: other layouts than training's first ones
EVAL_SEED_OFFSET = 100_000


class METSExperimentManager(ExperimentManager):
    """The RL Zoo's experiment manager for sb3_mets algorithms on METS-v1.

    :param vec_env_kind: how VecEnvs are built: "native" or "supersuit" (``build_vec_env``'s ``vec_env``)
    :param resume_run: a run folder to continue (``--resume``): its model, timestep count, schedules and logs
    :param optimize_metric: what an Optuna trial maximizes: a METS metric's mean over the evaluation episodes
    Other parameters: as rl_zoo3's ``ExperimentManager`` (``config`` defaults to ``zoo_configs/ALGO.yml``).
    """

    def __init__(
        self,
        args,
        algo: str,
        env_id: str,
        *posargs,
        config: str | None = None,
        vec_env_kind: str = "native",
        resume_run: str | None = None,
        optimize_metric: str = "episode_reward",
        **kwargs,
    ) -> None:
        super().__init__(args, algo, env_id, *posargs, config=config or default_config_path(algo), **kwargs)
        self.vec_env_kind, self.resume_run, self.optimize_metric = vec_env_kind, resume_run, optimize_metric
        self._cli_env_kwargs = dict(self.env_kwargs)
        self._cli_eval_env_kwargs = None if self._eval_env_kwargs_args is None else dict(self._eval_env_kwargs_args)
        #: UAVs per env copy, read from the scenario by read_hyperparameters
        self.n_uavs: int | None = None
        self._study, self._trials_before = None, 0  # the search's study, and its trials before this worker's
        if self.resume_run is not None:
            self.save_path = self.resume_run.rstrip("/")
            self.params_path = os.path.join(self.save_path, self.env_name)
            self.trained_agent = os.path.join(self.save_path, f"{self.env_name}.zip")
            self.continue_training = True

    @classmethod
    def from_args(cls, args, **ours) -> METSExperimentManager:
        """The manager of rl_zoo3's ``train()`` for its parsed flags: each flag given to the parameter of its name,
        the few whose names differ by hand; ``ours``: this class's own parameters."""
        same = [name for name in inspect.signature(ExperimentManager.__init__).parameters if name not in ("self", "args")]
        return cls(
            args,
            **{name: getattr(args, name) for name in same if hasattr(args, name)},
            env_id=args.env,
            n_eval_episodes=args.eval_episodes,
            config=args.conf_file,
            uuid_str=f"_{uuid.uuid4()}" if args.uuid else "",
            show_progress=args.progress or sys.stdout.isatty(),
            **ours,
        )

    # ------------------------------------------------------------------ hyperparameters
    def read_hyperparameters(self) -> tuple[dict[str, Any], dict[str, Any]]:
        """The config's entry for this env, updated by an Optuna trial's values (``--trial-id``, trial 0 included),
        then ``-params``; its env kwargs are the file's, updated by ``-params env_kwargs:...``, then ``--env-kwargs``,
        then what the algorithm needs (the Zoo replaces them). Everything is checked before the hyperparameters
        are printed and before any folder exists. Read here, not by rl_zoo3's (``yaml.safe_load`` of the file),
        which cannot read a run's own ``config.yml`` (OrderedDicts, no env-id keys)."""
        entry = read_zoo_entry(self.config, self.env_name.gym_id, self.algo)  # -conf FILE, or zoo_configs/ALGO.yml
        hyperparams = dict(entry)
        if self.storage and self.study_name and self.trial_id is not None:
            hyperparams.update(self.load_trial(self.storage, self.study_name, self.trial_id))
        hyperparams.update(self.custom_hyperparams or {})
        check_hyperparameter_keys(ALGOS[self.algo], self.algo, hyperparams, self.config)
        hyperparams = drop_unsupported_zoo_keys(hyperparams, self.config)
        params_env_kwargs = (self.custom_hyperparams or {}).get("env_kwargs") or {}
        layers = (entry.get("env_kwargs") or {}, params_env_kwargs, self._cli_env_kwargs)
        eval_given = hyperparams.get("eval_env_kwargs")  # the config's evaluation scenario, under --eval-env-kwargs
        if isinstance(eval_given, str):
            eval_given = parse_policy_kwargs(eval_given, name="eval_env_kwargs")
        if eval_given is not None and not isinstance(eval_given, dict):
            raise RunError(f"eval_env_kwargs must be a mapping, e.g. eval_env_kwargs: {{max_steps: 100}}; got {eval_given!r}.")
        if eval_given or self._cli_eval_env_kwargs is not None:
            eval_given = {**(eval_given or {}), **(self._cli_eval_env_kwargs or {})}
        merged, eval_kwargs, self.n_uavs = merged_env_kwargs(self.algo, layers, eval_given)
        hyperparams["env_kwargs"] = merged
        saved = OrderedDict(sorted(hyperparams.items()))
        hyperparams.pop("eval_env_kwargs", None)  # read here; rl_zoo3 would give it to the learner
        if isinstance(hyperparams.get("policy_kwargs"), str):  # rl_zoo3 would eval() it: read literals only
            hyperparams["policy_kwargs"] = parse_policy_kwargs(hyperparams["policy_kwargs"])
        self.env_kwargs, self.eval_env_kwargs = {}, eval_kwargs  # the Zoo takes env_kwargs from the hyperparameters
        print(f"Loading hyperparameters from: {shorter_path(self.config)}")
        pprint(saved)
        return hyperparams, saved

    @staticmethod
    def _preprocess_schedules(hyperparams: dict[str, Any]) -> dict[str, Any]:
        """rl_zoo3's, and MAPPO's ``critic_learning_rate`` (a key the Zoo does not know) read as ``learning_rate``."""
        hyperparams = ExperimentManager._preprocess_schedules(hyperparams)
        if "critic_learning_rate" in hyperparams:
            critic = ExperimentManager._preprocess_schedules({"learning_rate": hyperparams["critic_learning_rate"]})
            hyperparams["critic_learning_rate"] = critic["learning_rate"]
        return hyperparams

    # ------------------------------------------------------------------ envs and callbacks
    @property
    def eval_seed(self) -> int:
        """Evaluation envs are seeded ``seed + EVAL_SEED_OFFSET``: other layouts than training's first ones."""
        return self.seed + EVAL_SEED_OFFSET

    def create_envs(self, n_envs: int, eval_env: bool = False, no_log: bool = False) -> VecEnv:
        log_dir = None if eval_env or no_log else self.save_path
        kwargs = self.eval_env_kwargs if eval_env else self.env_kwargs
        seed = self.eval_seed if eval_env else self.seed
        append = self.resume_run is not None and not eval_env
        kind = self.vec_env_kind
        return build_vec_env(n_envs, seed=seed, monitor_dir=log_dir, vec_env=kind, monitor_append=append, **kwargs)

    def create_callbacks(self) -> None:
        """rl_zoo3's progress bar and checkpoints, with ``--save-freq`` in agent-steps (rl_zoo3 divides it by the
        env copies, each of N_u slots), then the METS metrics and, instead of rl_zoo3's EvalCallback, the
        team-episode evaluation (``--eval-freq`` agent-steps; continued when the run is resumed)."""
        slots = vec_env_slots(METSConfig.from_kwargs(**self.env_kwargs), self.n_envs)  # agent-steps per VecEnv step
        if self.save_freq > 0:
            self.save_freq = max(self.save_freq * self.n_envs // slots, 1)
        eval_freq, self.eval_freq = self.eval_freq, -1
        super().create_callbacks()
        self.eval_freq = eval_freq
        self.callbacks.append(METSMetricsCallback(n_uavs=self.n_uavs))
        if self.eval_freq <= 0 or self.optimize_hyperparameters:
            return
        if self.eval_freq > self.n_timesteps:  # else no evaluation at all, and no best_model.zip
            warnings.warn(
                f"--eval-freq {self.eval_freq} is above the budget -n {self.n_timesteps} (agent-steps): evaluating "
                f"once, after {self.n_timesteps // slots * slots} agent-steps.",
                stacklevel=2,
            )
            self.eval_freq = self.n_timesteps
        self.eval_freq = max(self.eval_freq // slots, 1)
        if self.verbose > 0:
            print("Creating test environment")
        callback = METSEvalCallback(
            self.create_envs(self.n_eval_envs, eval_env=True),
            n_agents=self.n_uavs,
            seed=self.eval_seed,
            best_model_save_path=self.save_path,
            n_eval_episodes=self.n_eval_episodes,
            log_path=self.save_path,
            eval_freq=self.eval_freq,
            deterministic=True,
            verbose=self.verbose,
        )
        if self.resume_run is not None:
            callback.resume_from(os.path.join(self.save_path, "evaluations.npz"))
        self.callbacks.append(callback)

    # ------------------------------------------------------------------ hyperparameter search
    def objective(self, trial) -> float:
        self._study = trial.study  # for the report: rl_zoo3 keeps its study to itself
        return run_trial(self, trial)

    def hyperparameters_optimization(self) -> None:
        """rl_zoo3's search (``--storage``: a journal file ``*.log``, ``sqlite:///...`` or ``postgresql://...``, shared
        by the workers of one ``--study-name``). The study is opened first (workers starting together race to create
        a database's tables: :func:`~sb3_mets.hpo.open_study`), and a worker joining a study with trials seeds its
        sampler ``--seed`` + their count, not ``--seed`` (which would draw the first worker's startup trials again).
        Then the report: ``-f LOG/ALGO/report_STUDY.csv`` and its history and importances plots (PNG)."""
        self._study = open_study(self.storage, self.study_name, None, None) if self.storage else None
        self._trials_before = len(self._study.trials) if self._study is not None else 0
        try:
            super().hyperparameters_optimization()
        except ValueError as err:  # rl_zoo3 asks for the best trial of a study none of whose trials finished
            if "No trials are completed yet" not in str(err):
                raise
            print("No trial of the study finished.")
        if self._study is not None:
            prefix = os.path.join(self.log_folder, self.algo, f"report_{self._study.study_name}")
            write_study_report(self._study, prefix, self.optimize_metric)

    def _create_sampler(self, sampler_method: str):
        seed, self.seed = self.seed, self.seed + self._trials_before
        try:
            return super()._create_sampler(sampler_method)
        finally:
            self.seed = seed

    # ------------------------------------------------------------------ training
    def setup_experiment(self):
        """rl_zoo3's, then the model is given its records (:func:`~sb3_mets.common.records.provenance.record_origin`: the
        algorithm's name, the env id and the scenario, saved in every .zip it writes; SB3's own PPOs have none)."""
        from sb3_mets.common.records.provenance import record_origin

        try:
            results = super().setup_experiment()
        except ValueError as err:  # a learner (or rl_zoo3) refusing a hyperparameter value of the config or -params
            raise RunError(f"{err} (a hyperparameter of {shorter_path(self.config)} or -params)") from err
        if results is not None:
            record_origin(results[0], self.algo)
        return results

    def _load_pretrained_agent(self, hyperparams: dict[str, Any], env: VecEnv):
        """rl_zoo3's (``-i``, ``--resume``), refusing a model made by another sb3_mets algorithm first."""
        from sb3_mets.common.records.provenance import WrongModelError, check_model

        flag = f"--resume {self.resume_run}: " if self.resume_run else "-i "
        try:
            check_model(self.trained_agent, self.algo, fix="--algo {made}")
            return super()._load_pretrained_agent(hyperparams, env)
        except WrongModelError as err:
            raise RunError(f"{flag}{err}") from err
        except (ValueError, KeyError, zipfile.BadZipFile) as err:  # a zip that is not an SB3 model
            raise RunError(f"{flag}{self.trained_agent} cannot be loaded as a {self.algo} model: {err}") from err

    def _save_config(self, saved_hyperparams: dict[str, Any]) -> None:
        if self.resume_run is not None:  # the run's own config.yml and args.yml stay as they were
            print(f"Resuming {self.save_path}")
            return
        super()._save_config(saved_hyperparams)

    def learn(self, model) -> None:
        """rl_zoo3's, with ``progress.csv`` beside stdout (and TensorBoard), a line when the budget is not a whole
        number of collections, and a resumed run's timestep count continued (its schedules and logs go on)."""
        resume = self.resume_run is not None
        model.set_logger(run_logger(model, self.save_path, self.algo, self.verbose, resume))
        budget, done = self.n_timesteps, model.num_timesteps if resume else 0
        overshoot = budget_overshoot(model, budget - done, self.n_uavs, already=done)
        if overshoot:
            print(overshoot)
        if budget - done <= 0:
            print(f"{self.save_path} already has {done} of {budget} timesteps: nothing to do.")
            model.env.close()
            return
        if not resume:
            return super().learn(model)
        self.n_timesteps = budget - done  # what is left, counted on from the saved timesteps
        try:
            super().learn(Continuing(model))
        finally:
            self.n_timesteps = budget
