"""What every sb3_mets learner shares about its env: the METS version and scenario behind it, and the team size."""

from __future__ import annotations

import os
import pathlib
from typing import Any

__all__ = [
    "mets_config_of",
    "METSModelMixin",
    "scenario_mismatch",
    "env_version_problem",
    "wrong_model_problem",
    "record_origin",
    "WrongModelError",
    "SHAPE_KEYS",
    "ALGO_RECORD",
]

#: scenario keys that set the size or meaning of the observation: a model acts only where they are its own
SHAPE_KEYS = ("grid_size", "n_uavs", "obstacle_radius", "gcla", "agent_id", "obs_type", "privileged_state")


def scenario_mismatch(model_config: dict[str, Any] | None, asked: dict[str, Any]) -> str | None:
    """None if a model made for ``model_config`` can act in the scenario ``asked`` (config values), else a
    message naming each differing key, e.g. "grid_size (20, 20) in the model vs (30, 30) asked"."""
    from sb3_mets.envs import METSConfig

    if not model_config:
        return None
    mine = METSConfig.from_kwargs(**model_config).to_dict()
    theirs = METSConfig.from_kwargs(**asked).to_dict()
    diffs = [f"{k} {_show(mine[k])} in the model vs {_show(theirs[k])} asked" for k in SHAPE_KEYS if mine[k] != theirs[k]]
    if not diffs:
        return None
    return (
        "the model was made for another scenario: " + "; ".join(diffs) + ". These keys set the observation, so the "
        "model cannot act there; allowed: the model's values for them (others, such as max_steps or n_targets, may change)."
    )


#: the model attribute (so the key of its saved ``data``) naming the sb3_mets algorithm that made it
ALGO_RECORD = "sb3_mets_algo"


class WrongModelError(ValueError):
    """A model loaded or flown as another sb3_mets algorithm than the one that made it."""


def wrong_model_problem(data: dict[str, Any], asked: str | None) -> str | None:
    """None if a model's saved data (the ``data`` of its .zip) may be loaded as the sb3_mets algorithm ``asked``,
    else a message naming the algorithm (and scenario) that made it and the one asked for. A model that records
    no algorithm (saved by another program) is not judged here."""
    made = data.get(ALGO_RECORD)
    if not made or asked is None or made == asked:
        return None
    where = f"{data.get('env_id', 'an unrecorded env')}{_scenario_words(data.get('env_config'))}"
    return f"this model was made by {made} on {where}, not by {asked}; {asked} cannot load it: load it as {made}."


def _scenario_words(env_config: dict[str, Any] | None) -> str:
    """The values of a saved scenario that are not the defaults, as " (scenario: gcla=True, obs_type='dict')"."""
    from sb3_mets.envs import METSConfig

    if not env_config:
        return ""
    try:
        mine, default = METSConfig.from_kwargs(**env_config).to_dict(), METSConfig().to_dict()
    except (TypeError, ValueError):
        return ""
    changed = [f"{k}={_show(v)}" for k, v in mine.items() if v != default.get(k)]
    return f" (scenario: {', '.join(changed) or 'the defaults'})"


def record_origin(model: Any, algo: str) -> Any:
    """Set on ``model`` what its ``.zip`` must say (SB3's ``save`` writes a model's attributes into its data): the
    sb3_mets algorithm ``algo`` that made it, and the env id and scenario of its METS env (``env_id``,
    ``env_config``). For any SB3 model (e.g. ``PPO`` of ``ippo``, which has no such attributes of its own);
    returns the model."""
    from sb3_mets.envs.registration import ENV_ID

    setattr(model, ALGO_RECORD, algo)
    config = mets_config_of(getattr(model, "env", None))
    if config is not None:
        model.env_id = ENV_ID
        model.env_config = config.to_dict()
    return model


def env_version_problem(data: dict[str, Any]) -> str | None:
    """None if a model's saved data (the ``data`` of its .zip) is of the present env version, else why not.

    A METS model (one with ``env_config``) records the env id it was trained on in ``env_id``; a METS model
    without that record was trained on METS-v0, which had none."""
    from sb3_mets.envs.registration import ENV_IDS, RETIRED_ENV_IDS

    if not data.get("env_config"):
        return None  # not a METS model: no rules of ours to check
    env_id = data.get("env_id", "METS-v0")
    if env_id in ENV_IDS:
        return None
    if env_id in RETIRED_ENV_IDS:
        new = RETIRED_ENV_IDS[env_id]
        return (
            f"this model was trained on {env_id}, whose rules were retired; {new} has other rules, which its policy "
            f"did not learn: retrain it on {new}."
        )
    return f"this model was trained on {env_id!r}, which this sb3_mets does not know; allowed: {', '.join(sorted(ENV_IDS))}."


def _saved_data(path) -> dict[str, Any]:
    """The JSON ``data`` of an SB3 .zip (a path, as SB3's ``load`` finds it, or a file object), read without
    unpickling anything; {} where it cannot be read (SB3's ``load`` then says why)."""
    import json
    import zipfile

    try:
        if isinstance(path, (str, os.PathLike)):
            file = pathlib.Path(path)
            if not file.exists() and pathlib.Path(f"{file}.zip").exists():
                file = pathlib.Path(f"{file}.zip")
            with zipfile.ZipFile(file) as archive:
                text = archive.read("data")
        else:
            position = path.tell()
            try:
                with zipfile.ZipFile(path) as archive:
                    text = archive.read("data")
            finally:
                path.seek(position)
        data = json.loads(text)
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return {}
    return data if isinstance(data, dict) else {}


def _show(v: Any) -> str:
    return f"{tuple(v)[0]}×{tuple(v)[1]}" if isinstance(v, (list, tuple)) and len(v) == 2 else repr(v)


def mets_config_of(env: Any):
    """The :class:`~sb3_mets.envs.METSConfig` behind a VecEnv (None when there is none, or it is not METS)."""
    from sb3_mets.envs import METSConfig

    if env is None:
        return None
    try:
        config = env.get_attr("config")[0]
    except (AttributeError, IndexError):
        return None
    return config if isinstance(config, METSConfig) else None


class METSModelMixin:
    """For SB3 algorithms on a parameter-shared METS VecEnv: ``n_agents`` UAVs per env copy, in consecutive
    slots; ``sb3_mets_algo``, ``env_id`` and ``env_config``, the algorithm's name, the env version and the
    scenario saved with the model (loading checks them, ``enjoy`` reads the scenario)."""

    n_agents: int | None
    env_id: str | None
    env_config: dict[str, Any] | None

    def __init__(self, policy, env, *args, **kwargs) -> None:
        """SB3's constructor; ``env`` may also be an env id, as in SB3 (``ETSMAPPO("MAPPOPolicy", "METS-v1")``):
        it builds this algorithm's VecEnv, one env copy (:meth:`make_env`)."""
        if isinstance(env, str):
            env = type(self).make_env(1, env_id=env)
        super().__init__(policy, env, *args, **kwargs)  # type: ignore[call-arg]

    @classmethod
    def registered_name(cls) -> str:
        """The name this algorithm (or the nearest registered one it derives from) has in ``sb3_mets.algos.ALGOS``."""
        from sb3_mets.algos import ALGOS

        for klass in cls.__mro__:
            for name, registered in ALGOS.items():
                if registered is klass:
                    return name
        raise ValueError(
            f"{cls.__name__} is not an sb3_mets algorithm nor derived from one; allowed: {', '.join(sorted(ALGOS))}."
        )

    @classmethod
    def make_env(cls, n_copies: int = 1, env_id: str | None = None, **kwargs: Any):
        """The parameter-shared VecEnv this algorithm learns on: :func:`~sb3_mets.envs.make_vec_env` with the env
        values it needs (``sb3_mets.algos.ALGO_ENV_KWARGS`` under :meth:`registered_name`).

        :param n_copies: env copies (``n_copies * n_uavs`` slots)
        :param env_id: a METS env id (default: ``METS-v1``); a retired one raises :class:`~sb3_mets.envs.EnvVersionError`
        :param kwargs: :func:`~sb3_mets.envs.make_vec_env`'s other arguments (``seed``, scenario values, ...)
        """
        from sb3_mets.envs.registration import ENV_ID, RETIRED_ENV_IDS, EnvVersionError, env_id_problem
        from sb3_mets.envs.vec_env import make_vec_env

        env_id = ENV_ID if env_id is None else env_id
        problem = env_id_problem(env_id)
        if problem is not None:
            raise (EnvVersionError if env_id in RETIRED_ENV_IDS else ValueError)(f"{cls.__name__}: env {problem}")
        return make_vec_env(n_copies, algo=cls.registered_name(), **kwargs)

    def save(self, path, exclude=None, include=None) -> None:
        """SB3's ``save``, atomically for a file path: written to a temporary file, then renamed, so that a crash
        (or a full disk) mid-write leaves the previous model file intact."""
        if isinstance(path, (str, os.PathLike)):
            from sb3_mets.common.io import atomic_open

            path = pathlib.Path(path)
            if path.suffix == "":
                path = path.with_suffix(".zip")  # as SB3 names it
            with atomic_open(path, "wb") as f:
                super().save(f, exclude=exclude, include=include)  # type: ignore[misc]
        else:
            super().save(path, exclude=exclude, include=include)  # type: ignore[misc]

    @classmethod
    def load(cls, path, env=None, device="auto", custom_objects=None, print_system_info=False, force_reset=True, **kwargs):
        """SB3's ``load``; a model trained on a retired env version is refused (:class:`EnvVersionError` naming the
        version), so is one made by another sb3_mets algorithm (:class:`WrongModelError` naming both), and for an
        env of another METS scenario the error names the differing config keys."""
        from sb3_mets.algos import ALGOS

        data = _saved_data(path)
        where = f"{path}: " if isinstance(path, (str, os.PathLike)) else ""
        problem = env_version_problem(data)
        if problem is not None:
            from sb3_mets.envs.registration import EnvVersionError

            raise EnvVersionError(where + problem)
        problem = wrong_model_problem(data, cls.registered_name())
        if problem is not None:
            maker = ALGOS.get(data[ALGO_RECORD])
            how = f" ({maker.__name__}.load, not {cls.__name__}.load)" if maker is not None else ""
            raise WrongModelError(f"{where}{problem[:-1]}{how}.")
        try:
            return super().load(  # type: ignore[misc]
                path,
                env=env,
                device=device,
                custom_objects=custom_objects,
                print_system_info=print_system_info,
                force_reset=force_reset,
                **kwargs,
            )
        except ValueError as err:
            config = mets_config_of(env)
            if config is None or "do not match" not in str(err):
                raise
            from stable_baselines3.common.save_util import load_from_zip_file

            data, _, _ = load_from_zip_file(path, device="cpu", print_system_info=False)
            message = scenario_mismatch((data or {}).get("env_config"), config.to_dict())
            if message is None:
                raise
            raise ValueError(f"{path}: {message}") from err

    def _mets_config(self):
        return mets_config_of(getattr(self, "env", None))

    def _bind_mets_env(self, n_agents: int | None) -> None:
        from sb3_mets.envs.registration import ENV_ID

        #: the sb3_mets algorithm that made the model (saved in the .zip: loading as another one is refused)
        self.sb3_mets_algo = type(self).registered_name()
        config = self._mets_config()
        self.n_agents = n_agents if n_agents is not None else getattr(config, "n_uavs", None)
        #: the METS env id and scenario the model was made for (saved in the .zip; None for another env)
        self.env_id = None if config is None else ENV_ID
        self.env_config = None if config is None else config.to_dict()

    def _check_team_slots(self, what: str) -> None:
        n_envs = self.n_envs  # type: ignore[attr-defined]
        if self.n_agents is None or self.n_agents < 1 or n_envs % self.n_agents:
            raise ValueError(
                f"{type(self).__name__}: {what} needs n_agents (UAVs per env copy) dividing the {n_envs} VecEnv "
                f"slots, got n_agents={self.n_agents}; use a METS VecEnv (make_vec_env) or pass n_agents=."
            )
