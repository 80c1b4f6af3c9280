"""What every sb3_mets learner shares about its env: the METS scenario behind it and the team size."""

from __future__ import annotations

from typing import Any

__all__ = ["mets_config_of", "METSModelMixin"]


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
    slots, and ``env_config``, the scenario saved with the model (loading checks and ``enjoy`` read it)."""

    n_agents: int | None
    env_config: dict[str, Any] | None

    def _mets_config(self):
        return mets_config_of(getattr(self, "env", None))

    def _bind_mets_env(self, n_agents: int | None) -> None:
        config = self._mets_config()
        self.n_agents = n_agents if n_agents is not None else getattr(config, "n_uavs", None)
        #: the METS scenario the model was made for (saved in the .zip; None for another env)
        self.env_config = None if config is None else config.to_dict()

    def _check_team_slots(self, what: str) -> None:
        n_envs = self.n_envs  # type: ignore[attr-defined]
        if self.n_agents is None or self.n_agents < 1 or n_envs % self.n_agents:
            raise ValueError(
                f"{type(self).__name__}: {what} needs n_agents (UAVs per env copy) dividing the {n_envs} VecEnv "
                f"slots, got n_agents={self.n_agents}; use a METS VecEnv (make_vec_env) or pass n_agents=."
            )
