"""What a training checks before it starts: the hyperparameter keys a config entry may hold, the env values
(the config's, the command line's and what the learner reads, one over the other), and whether the budget is a
whole number of collections. Each problem is a :class:`~sb3_mets.runs.errors.RunError` (or a printed line, for
the budget) before any folder exists."""

from __future__ import annotations

import inspect
from typing import Any

from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.type_aliases import TrainFrequencyUnit

from sb3_mets.runs.errors import RunError
from sb3_mets.runs.folders.values import parse_policy_kwargs

__all__ = [
    "ZOO_KEYS",
    "UNSUPPORTED_ZOO_KEYS",
    "accepted_parameters",
    "check_hyperparameter_keys",
    "drop_unsupported_zoo_keys",
    "merged_env_kwargs",
    "budget_overshoot",
]

#: keys of a Zoo config entry that are the Zoo's (or ours), not the algorithm's
ZOO_KEYS = frozenset(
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


#: keys of the RL Zoo that no sb3_mets learner takes, with why: refused unless off (false, null, 0)
UNSUPPORTED_ZOO_KEYS = {
    "normalize": "the observations are already in [0, 1] (beliefs, entropies, scaled cells) and are read by position "
    "(the team critic's planes, the planners' belief map), and MAPPO normalizes its values itself (use_value_norm)",
    "normalize_kwargs": "it configures normalize, which sb3_mets learners do not take",
    "frame_stack": "the learners read the observation's parts by position; the STEE critic and ippo_lstm carry "
    "memory themselves",
    "env_wrapper": "the VecEnv is built from the PettingZoo env, with no gymnasium env per slot for a wrapper to wrap",
    "vec_env_wrapper": "evaluation, the planners and ONNX export fly the bare METS VecEnv, so a trained model would be "
    "flown without it",
}


def drop_unsupported_zoo_keys(hyperparams: dict[str, Any], source: str) -> dict[str, Any]:
    """``hyperparams`` without the :data:`UNSUPPORTED_ZOO_KEYS` that are off; a RunError naming the first that is on,
    why it is refused and the keys allowed (rl_zoo3 would apply some of them to no effect, or crash after training)."""
    for key, why in UNSUPPORTED_ZOO_KEYS.items():
        if hyperparams.get(key):
            allowed = ", ".join(sorted(ZOO_KEYS - set(UNSUPPORTED_ZOO_KEYS)))
            raise RunError(
                f"{key}: {hyperparams[key]!r} (from {source} or -params) is not supported: {why}; allowed Zoo keys: "
                f"{allowed} ({key} only as false)."
            )
    return {k: v for k, v in hyperparams.items() if k not in UNSUPPORTED_ZOO_KEYS}


def accepted_parameters(cls: type) -> set[str]:
    """Keyword parameters of an algorithm class's constructor, following ``**kwargs`` up its bases."""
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


def check_hyperparameter_keys(cls: type, algo: str, hyperparams: dict[str, Any], source: str) -> None:
    """A RunError naming each key of a config (or ``-params``) that the algorithm does not take, and what it takes
    (its constructor would fail with a traceback)."""
    allowed = accepted_parameters(cls)
    unknown = sorted(k for k in hyperparams if k not in allowed and k not in ZOO_KEYS)
    if unknown:
        names = ", ".join(repr(k) for k in unknown)
        listed = ", ".join(sorted(allowed | ZOO_KEYS - {"env", "policy_kwargs"}))
        raise RunError(
            f"{names}: not {'a hyperparameter' if len(unknown) == 1 else 'hyperparameters'} of {algo} "
            f"(from {source} or -params); allowed: {listed}, policy_kwargs."
        )


def merged_env_kwargs(algo: str, given: tuple[dict | str, ...], eval_given: dict | None) -> tuple[dict, dict, int]:
    """(training env kwargs, evaluation env kwargs, UAVs per copy): ``given`` one over the other (a config's, then
    ``-params env_kwargs:...``, a string or a mapping, then ``--env-kwargs``), ``eval_given``
    (``--eval-env-kwargs``) over them for evaluation, and what the algorithm reads over both. Each is checked by
    ``METSConfig`` (a ValueError naming a bad key or value) before any folder exists."""
    from sb3_mets.algos import env_needs
    from sb3_mets.envs import METSConfig
    from sb3_mets.envs.config import with_required

    layers = []
    for kwargs in given:
        if isinstance(kwargs, str):
            kwargs = parse_policy_kwargs(kwargs, name="env_kwargs")
        if not isinstance(kwargs, dict):
            raise RunError(f"-params env_kwargs must be a mapping, e.g. env_kwargs:dict(ascent_steps=4); got {kwargs!r}.")
        layers.append(kwargs)
    needs = env_needs(algo)
    try:
        merged = with_required({k: v for kwargs in layers for k, v in kwargs.items()}, needs, f"--algo {algo}")
    except ValueError as err:
        raise RunError(str(err)) from err
    # the evaluation flies one scenario: the ranges' base values, or --eval-env-kwargs
    eval_kwargs = {**{k: v for k, v in merged.items() if k != "scenario_ranges"}, **(eval_given or {}), **needs}
    for kwargs in (merged, eval_kwargs):
        try:
            config = METSConfig.from_kwargs(**kwargs)
        except ValueError as err:  # the user's scenario values
            raise RunError(str(err)) from err
    return merged, eval_kwargs, config.n_uavs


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
