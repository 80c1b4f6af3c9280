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

from typing import Any

__all__ = ["SAMPLERS", "CONVERTERS", "OPTIMIZE_METRICS"]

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


CONVERTERS = {
    "mappo": convert_mappo_params,
    "gcla_mappo": convert_mappo_params,
    "stee_mappo": convert_mappo_params,
    "ets_mappo": convert_mappo_params,
    "ets_mappo_conv": convert_mappo_params,
    "stee_mappo_masked": convert_mappo_params,
    "ets_mappo_masked": convert_mappo_params,
    "iql": convert_plain,
    "qmix": convert_plain,
    "maddpg": convert_maddpg_params,
    "matd3": convert_maddpg_params,
    "ippo": convert_plain,
    "ippo_lstm": convert_plain,
    "ippo_masked": convert_plain,
}
SAMPLERS = {
    "mappo": _sampler(lambda t: _mappo_space(t, stee=False), convert_mappo_params),
    "gcla_mappo": _sampler(lambda t: _mappo_space(t, stee=False), convert_mappo_params),
    "stee_mappo": _sampler(lambda t: _mappo_space(t, stee=True), convert_mappo_params),
    "ets_mappo": _sampler(lambda t: _mappo_space(t, stee=True), convert_mappo_params),
    "ets_mappo_conv": _sampler(lambda t: _mappo_space(t, stee=True), convert_mappo_params),
    "stee_mappo_masked": _sampler(lambda t: _mappo_space(t, stee=True), convert_mappo_params),
    "ets_mappo_masked": _sampler(lambda t: _mappo_space(t, stee=True), convert_mappo_params),
    "iql": _sampler(_q_space, convert_plain),
    "qmix": _sampler(_q_space, convert_plain),
    "maddpg": _sampler(_maddpg_space, convert_maddpg_params),
    "matd3": _sampler(_maddpg_space, convert_maddpg_params),
    "ippo": _sampler(_ppo_space, convert_plain),
    "ippo_lstm": _sampler(_ppo_space, convert_plain),
    "ippo_masked": _sampler(_ppo_space, convert_plain),
}
