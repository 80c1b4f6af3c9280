"""rl_zoo3's ExperimentManager, adapted to METS: env creation, the algorithms, YAML checks, METS metrics.

What differs from the RL Zoo, and why:

- envs are the parameter-shared METS VecEnvs (``make_vec_env``): ``n_envs`` counts env copies, each of
  N_u UAV slots, so frequencies given in timesteps (agent-steps) are divided by copies × UAVs;
- ``env_kwargs`` from the command line (``--env-kwargs``, or ``-params env_kwargs:dict(...)``) update the YAML's
  instead of replacing them (a GCLA row keeps its ``gcla: true``), and each algorithm's needs (``obs_type: dict``
  for the MAPPO family) are added;
- configs are read from this project's ``zoo_configs/`` and checked, with clear errors, before any log
  folder is made;
- evaluation counts team episodes and logs the METS metrics; the logger writes stdout, CSV
  (``progress.csv``) and, with ``-tb``, TensorBoard;
- a run folder can be resumed (``resume_run``): its model, timestep count, schedules and logs go on;
- Optuna trials sample our search spaces (``sb3_mets.hpo``) and maximize a METS metric (``optimize_metric``).

rl_zoo3 looks the algorithm classes up in its module-level ``rl_zoo3.utils.ALGOS`` dict (``setup_experiment``
builds ``ALGOS[algo](...)``, ``_load_pretrained_agent`` calls ``ALGOS[algo].load``) and takes no argument for
them: the sb3_mets learners are added to it here, once, when this module is imported. Nothing else of
rl_zoo3's is patched.
"""

from __future__ import annotations

import os
import time
import warnings
from typing import Any

from rl_zoo3.exp_manager import ExperimentManager
from rl_zoo3.utils import ALGOS as ZOO_ALGOS
from stable_baselines3.common.callbacks import CheckpointCallback, ProgressBarCallback
from stable_baselines3.common.logger import make_output_format
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.type_aliases import TrainFrequencyUnit
from stable_baselines3.common.utils import ConstantSchedule, configure_logger
from stable_baselines3.common.vec_env import VecEnv

from sb3_mets.algos import ALGOS, env_needs
from sb3_mets.cli import CLIError, parse_policy_kwargs
from sb3_mets.envs import METSConfig, make_vec_env
from sb3_mets.envs.config import with_required
from sb3_mets.runs.callbacks import METSEvalCallback, METSMetricsCallback
from sb3_mets.runs.files import default_config_path, read_zoo_entry
from sb3_mets.runs.progress_log import ContinuedCSVOutputFormat

__all__ = ["METSExperimentManager", "EVAL_SEED_OFFSET"]

# the one addition to rl_zoo3's tables (see the module docstring); none of our names is one of rl_zoo3's
ZOO_ALGOS.update(ALGOS)

#: evaluation envs are seeded ``seed + EVAL_SEED_OFFSET``: other layouts than training's first ones
EVAL_SEED_OFFSET = 100_000


def write_study_report(study, prefix: str, metric: str) -> list[str]:
    """``prefix``.csv (one row per trial: number, state, value, params, times) and, when trials have finished,
    ``prefix``_history.png and ``prefix``_importances.png (Optuna's matplotlib plots)."""
    import warnings

    from sb3_mets.common.io import atomic_open, write_csv

    names = sorted({k for t in study.trials for k in t.params})
    rows = [
        {
            "number": t.number,
            "state": t.state.name,
            metric: t.value,
            **{f"params_{k}": t.params.get(k) for k in names},
            "datetime_start": t.datetime_start,
            "datetime_complete": t.datetime_complete,
        }
        for t in study.trials
    ]
    fields = ["number", "state", metric, *[f"params_{k}" for k in names], "datetime_start", "datetime_complete"]
    paths = [f"{prefix}.csv"]
    write_csv(paths[0], rows, fields)
    complete = [t for t in study.trials if t.state.name == "COMPLETE"]
    with warnings.catch_warnings():  # Optuna marks its matplotlib plots experimental
        warnings.simplefilter("ignore")
        from optuna.visualization import matplotlib as optuna_plots

        plots = [("history", optuna_plots.plot_optimization_history)]
        if len(complete) >= 2 and names:
            plots.append(("importances", optuna_plots.plot_param_importances))
        for name, plot in plots if complete else []:
            try:
                ax = plot(study)
            except (ValueError, RuntimeError, ImportError) as err:  # e.g. importances of constant values
                print(f"no {name} plot: {err}")
                continue
            fig = ax.figure if hasattr(ax, "figure") else ax[0].figure
            with atomic_open(f"{prefix}_{name}.png", "wb") as f:
                fig.savefig(f, format="png", bbox_inches="tight")
            paths.append(f"{prefix}_{name}.png")
    print("Wrote " + ", ".join(paths))
    return paths


def accepted_parameters(cls: type) -> set[str]:
    """Keyword parameters of an algorithm class's constructor, following ``**kwargs`` up its bases."""
    import inspect

    names: set[str] = set()
    for klass in cls.__mro__:
        init = klass.__dict__.get("__init__")
        if init is None:
            continue
        params = inspect.signature(init).parameters.values()
        names |= {p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}
        if not any(p.kind is p.VAR_KEYWORD for p in params):
            break
    return names - {"self", "env", "_init_setup_model"}


def budget_overshoot(model, steps: int, n_uavs: int, already: int = 0) -> str | None:
    """The line that says how far ``model.learn(steps)`` goes past ``steps`` agent-steps, or None if it stops there.

    SB3 checks the budget between whole collections: a rollout of ``n_steps`` VecEnv steps for an on-policy
    learner, ``train_freq`` VecEnv steps for an off-policy one; each VecEnv step is ``n_envs`` agent-steps.
    ``already``: the agent-steps a resumed run already has (``steps`` is then what is left of ``-n``).
    """
    if steps <= 0:
        return None
    if isinstance(model, OnPolicyAlgorithm):
        unit, what = model.n_steps * model.n_envs, f"a rollout is n_steps {model.n_steps} x {model.n_envs} slots"
    else:
        train_freq = getattr(model, "train_freq", None)
        if train_freq is None or train_freq.unit != TrainFrequencyUnit.STEP:
            return None  # collections of whole episodes: their length decides
        unit = train_freq.frequency * model.n_envs
        what = f"a collection is train_freq {train_freq.frequency} x {model.n_envs} slots"
    done = -(-steps // unit) * unit
    if done == steps:
        return None
    extra = done - steps
    budget = f"-n {steps}" if not already else f"what is left of -n {already + steps} after {already} (resumed)"
    return (
        f"Budget: {budget} agent-steps ({steps / n_uavs:g} env steps) is not a whole number of collections "
        f"({what} = {unit} agent-steps): training runs {done} agent-steps ({done / n_uavs:g} env steps), "
        f"{extra} agent-steps ({extra / n_uavs:g} env steps) past -n."
    )


class METSExperimentManager(ExperimentManager):
    """The RL Zoo's experiment manager for sb3_mets algorithms on METS-v1.

    :param vec_env_kind: how VecEnvs are built: "native" or "supersuit" (``make_vec_env``'s ``vec_env``)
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
        #: set when Ctrl-C or SIGTERM stopped the training (the model is saved all the same)
        self.interrupted = False
        if self.resume_run is not None:
            self.save_path = self.resume_run.rstrip("/")
            self.params_path = os.path.join(self.save_path, self.env_name)
            self.trained_agent = os.path.join(self.save_path, f"{self.env_name}.zip")
            self.continue_training = True

    # ------------------------------------------------------------------ hyperparameters
    def read_hyperparameters(self) -> tuple[dict[str, Any], dict[str, Any]]:
        """The config's entry for this env, updated by an Optuna trial's values (``--trial-id``, trial 0 included),
        then ``-params``; its env kwargs are the file's, updated by ``-params env_kwargs:...``, then ``--env-kwargs``,
        then what the algorithm needs (the Zoo replaces them). Everything is checked before the hyperparameters
        are printed and before any folder exists. Read here, not by rl_zoo3's (``yaml.safe_load`` of the file),
        which cannot read a run's own ``config.yml`` (OrderedDicts, no env-id keys)."""
        from collections import OrderedDict
        from pprint import pprint

        from sb3_mets.cli import shorter_path

        entry = self._config_entry()
        hyperparams = dict(entry)
        if self.storage and self.study_name and self.trial_id is not None:
            hyperparams.update(self.load_trial(self.storage, self.study_name, self.trial_id))
        hyperparams.update(self.custom_hyperparams or {})
        self._check_hyperparameter_keys(hyperparams)
        params_env_kwargs = (self.custom_hyperparams or {}).get("env_kwargs") or {}
        merged, eval_kwargs = self._merged_env_kwargs(entry.get("env_kwargs") or {}, params_env_kwargs)
        hyperparams["env_kwargs"] = merged
        saved = OrderedDict(sorted(hyperparams.items()))
        if isinstance(hyperparams.get("policy_kwargs"), str):  # rl_zoo3 would eval() it: read literals only
            hyperparams["policy_kwargs"] = parse_policy_kwargs(hyperparams["policy_kwargs"])
        self.env_kwargs, self.eval_env_kwargs = {}, eval_kwargs  # the Zoo takes env_kwargs from the hyperparameters
        print(f"Loading hyperparameters from: {shorter_path(self.config)}")
        pprint(saved)
        return hyperparams, saved

    def _config_entry(self) -> dict[str, Any]:
        """The ``-conf`` file's (or ``zoo_configs/ALGO.yml``'s) entry for this env id, else its ``default``."""
        return read_zoo_entry(self.config, self.env_name.gym_id, self.algo)

    def _merged_env_kwargs(self, yaml_env_kwargs: dict[str, Any], params_env_kwargs: Any) -> tuple[dict, dict]:
        """(training, evaluation) env kwargs: the config's, then ``-params env_kwargs:...`` (a string or a mapping),
        then ``--env-kwargs`` (and ``--eval-env-kwargs`` for evaluation), then the algorithm's needs; each checked
        by ``METSConfig`` (a ValueError naming a bad key or value)."""
        if isinstance(params_env_kwargs, str):
            params_env_kwargs = parse_policy_kwargs(params_env_kwargs, name="env_kwargs")
        if not isinstance(params_env_kwargs, dict):
            raise CLIError(
                f"-params env_kwargs must be a mapping, e.g. env_kwargs:dict(ascent_steps=4); got {params_env_kwargs!r}."
            )
        needs = env_needs(self.algo)
        merged = with_required({**yaml_env_kwargs, **params_env_kwargs, **self._cli_env_kwargs}, needs, f"--algo {self.algo}")
        eval_kwargs = {**merged, **(self._cli_eval_env_kwargs or {}), **needs}
        for kw in (merged, eval_kwargs):
            config = METSConfig.from_kwargs(**kw)  # ValueError names a bad key or value, before any folder exists
        self.n_uavs = config.n_uavs
        return merged, eval_kwargs

    #: keys of a Zoo config entry that are the Zoo's (or ours), not the algorithm's
    _ZOO_KEYS = frozenset(
        {
            "n_timesteps",
            "n_envs",
            "policy",
            "env_wrapper",
            "vec_env_wrapper",
            "callback",
            "frame_stack",
            "normalize",
            "normalize_kwargs",
            "env_kwargs",
            "eval_env_kwargs",
            "policy_kwargs",
        }
    )

    def _check_hyperparameter_keys(self, hyperparams: dict[str, Any]) -> None:
        """Name a config or -params key the algorithm does not take (its constructor would fail with a traceback)."""
        allowed = accepted_parameters(ALGOS[self.algo])
        unknown = sorted(k for k in hyperparams if k not in allowed and k not in self._ZOO_KEYS)
        if unknown:
            names = ", ".join(repr(k) for k in unknown)
            listed = ", ".join(sorted(allowed | self._ZOO_KEYS - {"env", "policy_kwargs"}))
            raise CLIError(
                f"{names}: not {'a hyperparameter' if len(unknown) == 1 else 'hyperparameters'} of {self.algo} "
                f"(from {self.config} or -params); allowed: {listed}, policy_kwargs."
            )

    @staticmethod
    def _preprocess_schedules(hyperparams: dict[str, Any]) -> dict[str, Any]:
        hyperparams = ExperimentManager._preprocess_schedules(hyperparams)
        value = hyperparams.get("critic_learning_rate")  # a MAPPO key the Zoo does not know
        if isinstance(value, str):
            hyperparams["critic_learning_rate"] = ExperimentManager._preprocess_schedules({"learning_rate": value})[
                "learning_rate"
            ]
        elif isinstance(value, (float, int)):
            hyperparams["critic_learning_rate"] = ConstantSchedule(float(value))
        return hyperparams

    # ------------------------------------------------------------------ envs and callbacks
    def create_envs(self, n_envs: int, eval_env: bool = False, no_log: bool = False) -> VecEnv:
        log_dir = None if eval_env or no_log else self.save_path
        kwargs = self.eval_env_kwargs if eval_env else self.env_kwargs
        seed = self.seed + (EVAL_SEED_OFFSET if eval_env else 0)
        append = self.resume_run is not None and not eval_env
        return make_vec_env(n_envs, seed=seed, monitor_dir=log_dir, vec_env=self.vec_env_kind, monitor_append=append, **kwargs)

    def create_callbacks(self) -> None:
        slots = self.n_envs * self.n_uavs  # agent-steps per VecEnv step
        if self.show_progress:
            self.callbacks.append(ProgressBarCallback())
        self.callbacks.append(METSMetricsCallback(n_uavs=self.n_uavs))
        if self.save_freq > 0:
            self.save_freq = max(self.save_freq // slots, 1)
            self.callbacks.append(
                CheckpointCallback(save_freq=self.save_freq, save_path=self.save_path, name_prefix="rl_model", verbose=1)
            )
        if self.eval_freq > 0 and not self.optimize_hyperparameters:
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
                seed=self.seed + EVAL_SEED_OFFSET,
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
    def load_trial(self, storage: str, study_name: str, trial_id: int | None = None, convert: bool = True) -> dict[str, Any]:
        """rl_zoo3's, converting the trial's params with our converter (``sb3_mets.hpo.CONVERTERS``; rl_zoo3's
        reads its own table, which does not know our algorithms)."""
        from sb3_mets.hpo import CONVERTERS

        params = super().load_trial(storage, study_name, trial_id, convert=False)
        return CONVERTERS[self.algo](params) if convert else params

    def objective(self, trial) -> float:
        """One Optuna trial: sampled hyperparameters (``sb3_mets.hpo``), trained for ``n_timesteps`` with
        ``n_evaluations`` team-episode evaluations, each reported to the pruner; returns the last one's metric.
        Trial k is seeded ``seed + k`` (reproducible, and different layouts for different trials)."""
        import optuna

        from sb3_mets.common.provenance import record_origin
        from sb3_mets.hpo import SAMPLERS
        from sb3_mets.runs.callbacks import METSTrialEvalCallback

        kwargs = self._hyperparams.copy()
        env = self.create_envs(self.n_envs, no_log=True)
        sampled = SAMPLERS[self.algo](trial, env.action_space.n, self.n_envs, {})
        if "policy_kwargs" in sampled:
            sampled["policy_kwargs"] = {**(kwargs.get("policy_kwargs") or {}), **sampled["policy_kwargs"]}
        kwargs.update(sampled)
        model = ALGOS[self.algo](env=env, seed=self.seed + trial.number, verbose=0, device=self.device, **kwargs)
        record_origin(model, self.algo)  # a trial's best model says what made it
        eval_env = self.create_envs(self.n_eval_envs, eval_env=True)
        slots = self.n_envs * self.n_uavs
        path = (
            None if self.optimization_log_path is None else os.path.join(self.optimization_log_path, f"trial_{trial.number}")
        )
        callback = METSTrialEvalCallback(
            eval_env,
            trial,
            n_agents=self.n_uavs,
            metric=self.optimize_metric,
            seed=self.seed + EVAL_SEED_OFFSET,
            n_eval_episodes=self.n_eval_episodes,
            eval_freq=max(int(self.n_timesteps / self.n_evaluations) // slots, 1),
            deterministic=True,
            best_model_save_path=path,
            log_path=path,
            verbose=1 if self.verbose >= 2 else 0,
        )
        try:
            model.learn(self.n_timesteps, callback=callback)
        except (AssertionError, ValueError) as err:  # sampled values that do not fit together (or NaNs)
            print(f"trial {trial.number} pruned: {err}")
            raise optuna.TrialPruned() from err
        finally:
            env.close()
            eval_env.close()
        if callback.is_pruned:
            raise optuna.TrialPruned()
        return callback.last_metric

    def hyperparameters_optimization(self) -> None:
        """The Zoo's search on shared storage (a journal file ``*.log``, ``sqlite:///...`` or ``postgresql://...``):
        workers started with the same ``--storage`` and ``--study-name`` share one study, and
        ``--max-total-trials`` bounds it over all of them. Writes the trials (CSV) and the optimization history
        and parameter importances (PNG, matplotlib) beside each other under ``-f LOG/ALGO/``."""
        import optuna
        from optuna.trial import TrialState

        storage: Any = self.storage
        if storage is not None and storage.endswith(".log"):
            os.makedirs(os.path.dirname(os.path.abspath(storage)), exist_ok=True)
            storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(storage))
        for attempt in range(5):
            try:
                study = optuna.create_study(
                    sampler=self._create_sampler(self.sampler),
                    pruner=self._create_pruner(self.pruner),
                    storage=storage,
                    study_name=self.study_name,
                    load_if_exists=True,
                    direction="maximize",
                )
                break
            except Exception as err:  # noqa: BLE001 - see below
                # workers started together on a fresh database race to create Optuna's tables: the losers get a
                # unique-key violation or a "relation ... already exists" (PostgreSQL's DuplicateTable), and find
                # the tables there when they try again
                racing = "IntegrityError" in type(err).__name__ or "already exists" in str(err)
                if attempt == 4 or not racing:
                    raise
                time.sleep(0.5 * (attempt + 1))
        if study.trials and self.seed is not None:
            # a worker joining a study that has trials (a resumed search, a second worker): its sampler seeded
            # --seed + their count, not --seed, which would draw again the first worker's startup trials
            seed, self.seed = self.seed, self.seed + len(study.trials)
            study.sampler, self.seed = self._create_sampler(self.sampler), seed
        counted = (TrialState.COMPLETE, TrialState.PRUNED, TrialState.RUNNING)
        try:
            if self.max_total_trials is not None:
                left = self.max_total_trials - len(study.get_trials(states=counted))
                if left > 0:
                    stop = optuna.study.MaxTrialsCallback(self.max_total_trials, states=counted)
                    study.optimize(self.objective, n_jobs=self.n_jobs, callbacks=[stop], gc_after_trial=True)
            else:
                study.optimize(self.objective, n_jobs=self.n_jobs, n_trials=self.n_trials, gc_after_trial=True)
        except KeyboardInterrupt:
            pass
        finished = study.get_trials(states=(TrialState.COMPLETE,))
        print(f"Number of trials in the study: {len(study.trials)} ({len(finished)} complete)")
        if finished:
            best = study.best_trial
            print(f"Best trial: {best.number}, {self.optimize_metric} = {best.value}")
            for key, value in best.params.items():
                print(f"    {key}: {value}")
        write_study_report(study, os.path.join(self.log_folder, self.algo, f"report_{study.study_name}"), self.optimize_metric)

    # ------------------------------------------------------------------ training
    def setup_experiment(self):
        """rl_zoo3's, then the model is given its records (:func:`~sb3_mets.common.provenance.record_origin`: the
        algorithm's name, the env id and the scenario, saved in every .zip it writes; SB3's own PPOs have none)."""
        from sb3_mets.common.provenance import record_origin

        results = super().setup_experiment()
        if results is not None:
            record_origin(results[0], self.algo)
        return results

    def _load_pretrained_agent(self, hyperparams: dict[str, Any], env: VecEnv):
        """rl_zoo3's (``-i``, ``--resume``), refusing a model made by another sb3_mets algorithm first."""
        import zipfile

        from sb3_mets.common.provenance import WrongModelError, check_model

        flag = f"--resume {self.resume_run}: " if self.resume_run else "-i "
        try:
            check_model(self.trained_agent, self.algo, fix="--algo {made}")
            return super()._load_pretrained_agent(hyperparams, env)
        except WrongModelError as err:
            raise CLIError(f"{flag}{err}") from err
        except (ValueError, KeyError, zipfile.BadZipFile) as err:  # a zip that is not an SB3 model
            raise CLIError(f"{flag}{self.trained_agent} cannot be loaded as a {self.algo} model: {err}") from err

    def _save_config(self, saved_hyperparams: dict[str, Any]) -> None:
        if self.resume_run is not None:  # the run's own config.yml and args.yml stay as they were
            print(f"Resuming {self.save_path}")
            return
        super()._save_config(saved_hyperparams)

    def learn(self, model) -> None:
        """The Zoo's ``learn``, continuing a resumed run's timestep count (so its schedules and logs go on) and
        noting an interruption (Ctrl-C, SIGTERM) instead of hiding it."""
        resume = self.resume_run is not None
        # stdout (and TensorBoard with -tb) as SB3 sets them up, plus progress.csv in the run folder
        logger = configure_logger(self.verbose, model.tensorboard_log, self.algo.upper(), reset_num_timesteps=not resume)
        csv_path = os.path.join(self.save_path, "progress.csv")
        logger.output_formats.append(
            ContinuedCSVOutputFormat(csv_path) if resume else make_output_format("csv", self.save_path)
        )
        model.set_logger(logger)
        kwargs: dict[str, Any] = {}
        if self.log_interval > -1:
            kwargs["log_interval"] = self.log_interval
        elif self.log_interval < -1:
            kwargs["log_interval"] = None
        if self.callbacks:
            kwargs["callback"] = self.callbacks
        steps = self.n_timesteps - model.num_timesteps if resume else self.n_timesteps
        overshoot = budget_overshoot(model, steps, self.n_uavs, already=model.num_timesteps if resume else 0)
        if overshoot:
            print(overshoot)
        try:
            if steps > 0:
                model.learn(steps, reset_num_timesteps=not resume, **kwargs)
            else:
                print(f"{self.save_path} already has {model.num_timesteps} of {self.n_timesteps} timesteps: nothing to do.")
        except KeyboardInterrupt:
            self.interrupted = True
        finally:
            if self.callbacks:
                self.callbacks[0].on_training_end()
            try:
                model.env.close()
            except EOFError:
                pass
