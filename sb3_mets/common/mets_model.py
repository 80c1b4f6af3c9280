"""What every sb3_mets learner shares about its env: the METS version and scenario behind it, and the team size."""

from __future__ import annotations

import os
import pathlib
from typing import Any

__all__ = ["mets_config_of", "METSModelMixin", "scenario_mismatch", "env_version_problem", "SHAPE_KEYS"]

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
    slots; ``env_id`` and ``env_config``, the env version and scenario saved with the model (loading checks
    them, ``enjoy`` reads the scenario)."""

    n_agents: int | None
    env_id: str | None
    env_config: dict[str, Any] | None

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
        version), and for an env of another METS scenario the error names the differing config keys."""
        problem = env_version_problem(_saved_data(path))
        if problem is not None:
            from sb3_mets.envs.registration import EnvVersionError

            where = f"{path}: " if isinstance(path, (str, os.PathLike)) else ""
            raise EnvVersionError(where + problem)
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
