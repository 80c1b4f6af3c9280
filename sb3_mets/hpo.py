"""Hyperparameter search spaces for Optuna, in rl_zoo3's sampler and converter signatures (``METSExperimentManager``
uses them for ``-optimize`` and ``--trial-id``).

A sampler suggests raw values on the trial (``trial.params``) and returns them converted to the algorithm's
keyword arguments; the converter alone turns a stored trial's params back into them (``--trial-id``).

- MAPPO family: actor and critic learning rates, ``n_steps``, epochs, clip range, entropy coefficient, GAE λ,
  the BPTT chunk length Y, and for the STEE critic its ConvLSTM channels and the NoisyNet σ0;
- QMIX, IQL: learning rate, batch size, target update interval, exploration fraction, final ε;
- MADDPG, MATD3: learning rate, critic learning-rate scale, batch size, τ, Gumbel temperature;
- the independent PPOs (``ippo``, ``ippo_lstm``, ``ippo_masked``): the MAPPO family's PPO values (learning rate,
  ``n_steps``, epochs, clip range, entropy coefficient, GAE λ) in SB3's PPO keywords. The minibatch stays the
  config's (1,200 agent-steps, which divides every rollout of the 24 VecEnv slots). Not rl_zoo3's own PPO space:
  it is sized for one env and suggests minibatches down to 4 agent-steps: thousands of gradient steps per
  rollout of the 24 slots (docs/algorithms.md).
"""

from __future__ import annotations

import os
import time
import warnings
from typing import Any

from sb3_mets.algos import LEARNERS

__all__ = ["SAMPLERS", "CONVERTERS", "SPACES", "OPTIMIZE_METRICS", "open_study", "run_trial", "write_study_report"]

#: what a trial maximizes: the mean over the evaluation episodes of a METS metric
OPTIMIZE_METRICS = ("episode_reward", "coverage_rate", "first_searches")


def _ppo_space(trial, critic_learning_rate: bool = False) -> None:
    """What every PPO of the project tunes (MAPPO's separate critic adds its own learning rate)."""
    trial.suggest_float("learning_rate", 1e-4, 2e-3, log=True)
    if critic_learning_rate:
        trial.suggest_float("critic_learning_rate", 1e-4, 2e-3, log=True)
    trial.suggest_categorical("n_steps", [50, 100, 200, 400])  # per slot; x 24 slots, a multiple of 1,200
    trial.suggest_int("n_epochs", 2, 15)
    trial.suggest_categorical("clip_range", [0.1, 0.2, 0.3])
    trial.suggest_float("ent_coef", 1e-4, 5e-2, log=True)
    trial.suggest_categorical("gae_lambda", [0.9, 0.95, 0.98, 1.0])


def _mappo_space(trial, stee: bool) -> None:
    _ppo_space(trial, critic_learning_rate=True)
    trial.suggest_categorical("chunk_length", [5, 10, 25])  # each divides every n_steps above
    if stee:
        trial.suggest_categorical("conv_lstm_channels", [4, 8, 16])
        trial.suggest_float("sigma0", 0.1, 1.0)


def convert_mappo_params(params: dict[str, Any]) -> dict[str, Any]:
    hp = dict(params)
    channels, sigma0 = hp.pop("conv_lstm_channels", None), hp.pop("sigma0", None)
    if channels is not None or sigma0 is not None:
        extractor: dict[str, Any] = {}
        if channels is not None:
            extractor["hidden_channels"] = (int(channels), int(channels))
        if sigma0 is not None:
            extractor["sigma0"] = float(sigma0)
        hp["policy_kwargs"] = {"net_arch": [64, 64], "critic_extractor_kwargs": extractor}
    return hp


def _q_space(trial) -> None:
    trial.suggest_float("learning_rate", 1e-4, 2e-3, log=True)
    trial.suggest_categorical("batch_size", [64, 128, 256, 512])
    trial.suggest_categorical("target_update_interval", [50, 200, 1000])
    trial.suggest_float("exploration_fraction", 0.05, 0.5)
    trial.suggest_float("exploration_final_eps", 0.01, 0.1)
    trial.suggest_categorical("train_freq", [1, 2, 4, 8])  # the replay ratio (docs/algorithms.md)


def _maddpg_space(trial) -> None:
    trial.suggest_float("learning_rate", 1e-4, 2e-3, log=True)
    trial.suggest_float("critic_lr_scale", 0.5, 4.0, log=True)
    trial.suggest_categorical("batch_size", [64, 128, 256, 512])
    trial.suggest_float("tau", 0.002, 0.05, log=True)
    trial.suggest_float("gumbel_temperature", 0.5, 2.0)
    trial.suggest_categorical("train_freq", [1, 2, 4])


def convert_maddpg_params(params: dict[str, Any]) -> dict[str, Any]:
    hp = dict(params)
    hp["policy_kwargs"] = {"net_arch": [64, 64], "critic_lr_scale": float(hp.pop("critic_lr_scale"))}
    return hp


def convert_plain(params: dict[str, Any]) -> dict[str, Any]:
    return dict(params)


def _sampler(space, convert):
    def sample(trial, n_actions: int = 9, n_envs: int = 1, additional_args: dict | None = None) -> dict[str, Any]:
        space(trial)
        return convert(trial.params)

    return sample


#: the search spaces by name (a learner names its own: ``LearnerSpec.search_space``): the parameters a trial
#: samples, and how they become the learner's hyperparameters
SPACES = {
    "mappo": (lambda t: _mappo_space(t, stee=False), convert_mappo_params),
    "stee_mappo": (lambda t: _mappo_space(t, stee=True), convert_mappo_params),
    "q": (_q_space, convert_plain),
    "maddpg": (_maddpg_space, convert_maddpg_params),
    "ppo": (_ppo_space, convert_plain),
}

#: every learner's sampler and converter, as the RL Zoo's ``HYPERPARAMS_SAMPLER`` and ``HYPERPARAMS_CONVERTER`` take them
SAMPLERS = {name: _sampler(*SPACES[spec.search_space]) for name, spec in LEARNERS.items()}
CONVERTERS = {name: SPACES[spec.search_space][1] for name, spec in LEARNERS.items()}


def open_study(storage: str | None, study_name: str | None, sampler, pruner, attempts: int = 5):
    """Optuna's ``create_study(load_if_exists=True, direction="maximize")`` on a journal file ``*.log``, a database
    URL or memory (None), tried again when workers started together race to create a database's tables: the
    losers get a unique-key violation or a "relation ... already exists" (PostgreSQL's DuplicateTable) and find
    the tables there the next time."""
    import optuna

    if storage is not None and storage.endswith(".log"):
        os.makedirs(os.path.dirname(os.path.abspath(storage)), exist_ok=True)
        storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(storage))
    kwargs = {"sampler": sampler, "pruner": pruner, "study_name": study_name, "direction": "maximize"}
    tried = 0
    while True:
        try:
            return optuna.create_study(storage=storage, load_if_exists=True, **kwargs)
        except Exception as err:  # noqa: BLE001 - only the race above is tried again
            tried += 1
            racing = "IntegrityError" in type(err).__name__ or "already exists" in str(err)
            if tried == attempts or not racing:
                raise
            time.sleep(0.5 * tried)


def run_trial(manager, trial) -> float:
    """One Optuna trial of ``manager`` (a :class:`~sb3_mets.exp_manager.METSExperimentManager`): the config's
    hyperparameters updated by the sampled ones, trained for ``n_timesteps`` with ``n_evaluations`` team-episode
    evaluations, each reported to the pruner; returns the last evaluation's mean of ``optimize_metric``.

    rl_zoo3's objective builds the same but evaluates with its TrialEvalCallback (mean reward over single-env
    episodes) and leaves the trial's model unseeded; trial k here is seeded ``seed + k`` (reproducible, and
    different layouts for different trials)."""
    import optuna

    from sb3_mets.algos import ALGOS
    from sb3_mets.common.records.provenance import record_origin
    from sb3_mets.runs.training.callbacks import METSTrialEvalCallback

    kwargs = manager._hyperparams.copy()
    env = manager.create_envs(manager.n_envs, no_log=True)
    sampled = SAMPLERS[manager.algo](trial, env.action_space.n, manager.n_envs, {})
    if "policy_kwargs" in sampled:
        sampled["policy_kwargs"] = {**(kwargs.get("policy_kwargs") or {}), **sampled["policy_kwargs"]}
    kwargs.update(sampled)
    model = ALGOS[manager.algo](env=env, seed=manager.seed + trial.number, verbose=0, device=manager.device, **kwargs)
    record_origin(model, manager.algo)  # a trial's best model says what made it
    eval_env = manager.create_envs(manager.n_eval_envs, eval_env=True)
    log_path = manager.optimization_log_path
    path = None if log_path is None else os.path.join(log_path, f"trial_{trial.number}")
    callback = METSTrialEvalCallback(
        eval_env,
        trial,
        n_agents=manager.n_uavs,
        metric=manager.optimize_metric,
        seed=manager.eval_seed,
        n_eval_episodes=manager.n_eval_episodes,
        eval_freq=max(int(manager.n_timesteps / manager.n_evaluations) // model.n_envs, 1),  # VecEnv steps
        deterministic=True,
        best_model_save_path=path,
        log_path=path,
        verbose=1 if manager.verbose >= 2 else 0,
    )
    try:
        model.learn(manager.n_timesteps, callback=callback)
    except (AssertionError, ValueError) as err:  # sampled values that do not fit together (or NaNs)
        print(f"trial {trial.number} pruned: {err}")
        raise optuna.TrialPruned() from err
    finally:
        env.close()
        eval_env.close()
    if callback.is_pruned:
        raise optuna.TrialPruned()
    return callback.last_metric


def write_study_report(study, prefix: str, metric: str) -> list[str]:
    """``prefix``.csv (one row per trial: number, state, value, params, times) and, when trials have finished,
    ``prefix``_history.png and ``prefix``_importances.png (Optuna's matplotlib plots)."""
    from sb3_mets.common.records.io import atomic_open, write_csv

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
