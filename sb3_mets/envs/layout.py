"""The observation and global-state layouts (docs/environment.md, "Observation and state"), written once.

Every reader of an observation or a state image takes its parts from here: the env that writes them,
the planners that read the belief map and the LSFV, export's ``actor.json``, and the learners' critics
and mixers that read the state planes.

>>> layout = ObservationLayout.of(METSConfig(gcla=True))
>>> layout.size, layout["lsfv"]
(496, slice(400, 481, None))
>>> StateLayout.of(METSConfig()).index("known_obstacles")
2
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ObservationLayout", "StateLayout", "STATE_PLANES", "TEAM_PLANES"]

#: the agent-specific state image's planes, in order (docs/environment.md, "Observation and state");
#: ``true_targets`` only with ``privileged_state``
STATE_PLANES = ("belief", "entropy", "known_obstacles", "this_uav", "other_uavs", "scanned", "time_left", "true_targets")
#: the team's state (the same for every UAV of a team): "this UAV" and "the other UAVs" as one ``uavs`` plane
TEAM_PLANES = ("belief", "entropy", "known_obstacles", "uavs", "scanned", "time_left", "true_targets")


@dataclass(frozen=True)
class ObservationLayout:
    """The parts of a UAV's flat observation (Eq. 9; Eq. 16 with GCLA), in order, with their sizes.

    Parts: ``belief`` (P'_t, the TEPM, x-major), ``lsfv`` (D_t, the (2 n_o + 1)² window, dx-major: H(b), −1
    for known obstacles and off the map), ``zones`` (C_t, the 9 zone entropies in action order; with
    ``gcla`` only), ``own_cell`` (x, y scaled to [0, 1]), ``other_cells`` (the other UAVs', in agent order),
    ``agent_id`` (one-hot UAV index; with ``agent_id`` only).
    """

    sizes: tuple[tuple[str, int], ...]

    @classmethod
    def of(cls, config) -> ObservationLayout:
        parts = [("belief", config.n_cells), ("lsfv", config.lsfv_size**2)]
        if config.gcla:
            parts.append(("zones", 9))
        parts += [("own_cell", 2), ("other_cells", 2 * (config.n_uavs - 1))]
        if config.agent_id:
            parts.append(("agent_id", config.n_uavs))
        return cls(tuple(parts))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.sizes)

    @property
    def size(self) -> int:
        return sum(n for _, n in self.sizes)

    def slices(self) -> dict[str, slice]:
        """Each part's slice of the flat observation."""
        out, pos = {}, 0
        for name, n in self.sizes:
            out[name] = slice(pos, pos + n)
            pos += n
        return out

    def as_dict(self) -> dict[str, list[int]]:
        """Each part's [start, stop) in the flat observation (what export writes into ``actor.json``)."""
        return {name: [part.start, part.stop] for name, part in self.slices().items()}

    def __getitem__(self, name: str) -> slice:
        slices = self.slices()
        if name not in slices:
            raise KeyError(f"the observation has no part {name!r}; its parts: {', '.join(slices)}.")
        return slices[name]

    def __contains__(self, name: str) -> bool:
        return name in self.names


@dataclass(frozen=True)
class StateLayout:
    """The planes of a state image (N_x × N_y each), in order: the agent-specific image (:data:`STATE_PLANES`)
    or the team's (:data:`TEAM_PLANES`, see :func:`sb3_mets.common.nets.team_state.team_state`) of
    docs/environment.md, "Observation and state". Every plane lies in [0, 1]."""

    planes: tuple[str, ...]

    @classmethod
    def of(cls, config, team: bool = False) -> StateLayout:
        names = TEAM_PLANES if team else STATE_PLANES
        return cls(tuple(p for p in names if p != "true_targets" or config.privileged_state))

    @property
    def n_planes(self) -> int:
        return len(self.planes)

    def index(self, name: str) -> int:
        if name not in self.planes:
            raise KeyError(f"the state image has no plane {name!r}; its planes: {', '.join(self.planes)}.")
        return self.planes.index(name)
