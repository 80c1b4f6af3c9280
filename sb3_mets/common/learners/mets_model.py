"""The base every sb3_mets learner shares: its registered name, the env values it reads, the METS version and
scenario its model records (:mod:`sb3_mets.common.records.provenance`), and the team size."""

from __future__ import annotations

import os
import pathlib
from typing import Any, ClassVar

from sb3_mets.common.records.io import atomic_open
from sb3_mets.common.records.provenance import (
    WrongModelError,
    check_model,
    mets_config_of,
    scenario_mismatch,
)
from sb3_mets.envs.registration import ENV_ID, RETIRED_ENV_IDS, EnvVersionError, env_id_problem
from sb3_mets.envs.vec_env import build_vec_env

__all__ = ["METSModelMixin", "WrongModelError"]


class METSModelMixin:
    """For SB3 algorithms on a parameter-shared METS VecEnv: ``n_agents`` UAVs per env copy, in consecutive
    slots; ``sb3_mets_algo``, ``env_id`` and ``env_config``, the algorithm's name, the env version and the
    scenario saved with the model (loading checks them, ``enjoy`` reads the scenario).

    A learner declares what the project needs of it as class attributes, read by the registry
    (``sb3_mets.algos.LEARNERS``) and everything built on it: :attr:`algo_name`, its name; :attr:`env_reads`,
    the env values it reads (the observation type and the GCLA rule); :attr:`label`, its name in tables and
    figures; :attr:`search_space`, its Optuna search space (``sb3_mets.hpo.SPACES``). A subclass inherits them."""

    #: the name this algorithm is registered under (``sb3_mets.algos.ALGOS``), saved in its models
    algo_name: ClassVar[str]
    #: the env values it reads (docs/environment.md, "Learners"): its VecEnv is built with them
    env_reads: ClassVar[dict[str, Any]]
    #: its name in tables and figures
    label: ClassVar[str]
    #: its Optuna search space, a key of ``sb3_mets.hpo.SPACES``
    search_space: ClassVar[str]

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
    def make_env(cls, n_copies: int = 1, env_id: str | None = None, **kwargs: Any):
        """The parameter-shared VecEnv this algorithm learns on: :func:`~sb3_mets.envs.build_vec_env` with the env
        values it reads (:attr:`env_reads`).

        :param n_copies: env copies (``n_copies * n_uavs`` slots)
        :param env_id: a METS env id (default: ``METS-v1``); a retired one raises :class:`~sb3_mets.envs.EnvVersionError`
        :param kwargs: :func:`~sb3_mets.envs.build_vec_env`'s other arguments (``seed``, scenario values, ...)
        """
        env_id = ENV_ID if env_id is None else env_id
        problem = env_id_problem(env_id)
        if problem is not None:
            raise (EnvVersionError if env_id in RETIRED_ENV_IDS else ValueError)(f"{cls.__name__}: env {problem}")
        return build_vec_env(n_copies, required=cls.env_reads, required_by=cls.__name__, **kwargs)

    def save(self, path, exclude=None, include=None) -> None:
        """SB3's ``save``, atomically for a file path: written to a temporary file, then renamed, so that a crash
        (or a full disk) mid-write leaves the previous model file intact."""
        if isinstance(path, (str, os.PathLike)):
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
        check_model(path, cls.algo_name, fix=f"sb3_mets.algos.ALGOS[{{made!r}}].load, not {cls.__name__}.load")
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
        #: the sb3_mets algorithm that made the model (saved in the .zip: loading as another one is refused)
        self.sb3_mets_algo = self.algo_name
        config = self._mets_config()
        self.n_agents = n_agents if n_agents is not None else getattr(config, "n_uavs", None)
        #: the METS env id and scenario the model was made for (saved in the .zip; None for another env)
        self.env_id = None if config is None else ENV_ID
        self.env_config = None if config is None else config.fixed().to_dict()
        #: the scenario ranges it trained over (docs/environment.md, "Scenario ranges"), or None
        self.scenario_ranges = None if config is None else config.to_dict()["scenario_ranges"]

    def _check_team_slots(self, what: str) -> None:
        n_envs = self.n_envs  # type: ignore[attr-defined]
        if self.n_agents is None or self.n_agents < 1 or n_envs % self.n_agents:
            raise ValueError(
                f"{type(self).__name__}: {what} needs n_agents (UAVs per env copy) dividing the {n_envs} VecEnv "
                f"slots, got n_agents={self.n_agents}; use a METS VecEnv (build_vec_env) or pass n_agents=."
            )
