"""The METS-v1 scenario configuration: defaults and validation (docs/environment.md, "The scenario")."""

from __future__ import annotations

import dataclasses
import numbers
from dataclasses import dataclass
from typing import Any

from sb3_mets.envs.escape_cue import CUE_STEPS
from sb3_mets.envs.layout import ObservationLayout, StateLayout

__all__ = ["METSConfig", "OBS_TYPES", "REWARD_SPLITS", "with_required"]

#: "flat": Eq. 9's vector; "dict": it beside the agent-specific state image (the critics' input); "ego": the
#: ego observation, the same shape for every team and map (docs/environment.md, "The ego observation");
#: "ego_dict": it beside the team's pooled ego observations
OBS_TYPES = ("flat", "dict", "ego", "ego_dict")
#: "shared": every UAV gets the team's reward R (Eq. 10); "own": each UAV gets its share of R
#: (docs/environment.md, "Reward and metrics")
REWARD_SPLITS = ("shared", "own")


def _is_int(value: Any) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


@dataclass(frozen=True)
class METSConfig:
    """Every value of a METS scenario. Defaults: the paper's (§4.1, Table 1), else ours (docs/environment.md, "The scenario").

    Distances are in cells (``cell_size_m`` metres each). Build one with ``METSConfig(**kwargs)`` or
    :meth:`from_kwargs`; an impossible value raises ``ValueError`` naming the key, the value and what
    is allowed.
    """

    grid_size: tuple[int, int] = (20, 20)
    n_uavs: int = 3
    base: tuple[int, int] = (0, 0)
    n_targets: int = 10
    n_obstacles: int = 15
    max_steps: int = 50
    cell_size_m: float = 100.0
    detect_radius: float = 2.0
    obstacle_radius: int = 4
    target_alert_radius: float = 2.0
    escape_cells: int = 4
    escape_attempts: int = 1
    escape_move_prob: float = 0.8
    escape_detect_prob: float = 0.5
    sensor_p: float = 0.90
    sensor_noise: bool = False
    prior: float = 0.5
    p_max: float = 0.5
    belief_clip: tuple[float, float] = (0.01, 0.99)
    confirm_threshold: float = 0.85
    d_safe: float = 1.0
    reward_weights: tuple[float, float, float] = (1.0, 0.2, 1.0)
    r_first: float = 5.0
    r_again: float = 5.0
    r_collision: float = -1.0
    reward_split: str = "shared"
    team_share: float = 0.0
    gcla: bool = False
    ascent_rate: float = 0.5
    ascent_steps: int = 10
    obs_type: str = "flat"
    privileged_state: bool = False
    agent_id: bool = False
    ego_canvas: int = 11
    ego_scales: tuple[int, ...] = (1, 3, 9)
    ego_plan: bool = False
    ego_agent_state: bool = False
    ego_escape_cue: bool = False
    plan_sighting_bonus: float = 0.0
    plan_escape_bonus: float = 0.0
    escape_cue_follow: int = CUE_STEPS
    scenario_ranges: tuple[tuple[Any, ...], ...] | None = None

    def __post_init__(self) -> None:
        # Normalise sequences (YAML gives lists) to tuples so configs compare and hash alike.
        for name in ("grid_size", "base", "belief_clip", "reward_weights", "ego_scales"):
            value = getattr(self, name)
            if isinstance(value, (list, tuple)):
                object.__setattr__(self, name, tuple(value))
        if self.scenario_ranges is not None:  # a mapping (YAML) or triples, held as triples
            from sb3_mets.envs.scenarios import ScenarioRanges

            try:
                ranges = ScenarioRanges.of(self.scenario_ranges)
            except (TypeError, ValueError) as err:
                raise ValueError(f"METS config: {err}") from err
            object.__setattr__(self, "scenario_ranges", ranges.as_triples())
        self._validate()

    # ------------------------------------------------------------------ construction
    @classmethod
    def keys(cls) -> list[str]:
        """The names a config takes."""
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> METSConfig:
        """Build a config, rejecting unknown keys with the list of known ones."""
        unknown = sorted(set(kwargs) - set(cls.keys()))
        if unknown:
            raise ValueError(f"Unknown METS config key(s) {unknown}. Allowed keys: {', '.join(cls.keys())}.")
        return cls(**kwargs)

    def replace(self, **changes: Any) -> METSConfig:
        """A copy with some values changed (validated again)."""
        return METSConfig.from_kwargs(**{**self.to_dict(), **changes})

    def to_dict(self) -> dict[str, Any]:
        """Plain values, suitable for YAML / JSON (tuples become lists; ``scenario_ranges`` a mapping)."""
        out = {}
        for name in self.keys():
            value = getattr(self, name)
            out[name] = list(value) if isinstance(value, tuple) else value
        if self.scenario_ranges is not None:
            out["scenario_ranges"] = {key: [low, high] for key, low, high in self.scenario_ranges}
        return out

    def fixed(self) -> METSConfig:
        """This scenario without its ``scenario_ranges`` (the one scenario an env of it flies)."""
        return self.replace(scenario_ranges=None) if self.scenario_ranges is not None else self

    # ------------------------------------------------------------------ derived values
    @property
    def n_cells(self) -> int:
        return self.grid_size[0] * self.grid_size[1]

    @property
    def lsfv_size(self) -> int:
        """Side of the local state field of view window, (2 n_o + 1)."""
        return 2 * self.obstacle_radius + 1

    @property
    def obs_size(self) -> int:
        """Length of the flat observation (Eq. 9, Eq. 16 with GCLA; its parts: :class:`ObservationLayout`)."""
        return ObservationLayout.of(self).size

    @property
    def ego_size(self) -> int:
        """Length of the ego observation (its parts: :class:`~sb3_mets.envs.ego.EgoLayout`)."""
        from sb3_mets.envs.ego import EgoLayout

        return EgoLayout.of(self).size

    @property
    def state_channels(self) -> int:
        """Planes of the agent-specific global state image (docs/environment.md, "Observation and state"; their
        names: :class:`StateLayout`)."""
        return StateLayout.of(self).n_planes

    # ------------------------------------------------------------------ validation
    def _fail(self, key: str, allowed: str) -> None:
        raise ValueError(f"METS config: {key}={getattr(self, key)!r} is invalid; allowed: {allowed}.")

    def _validate(self) -> None:  # noqa: C901 - one flat list of checks reads best
        gs = self.grid_size
        if not (isinstance(gs, tuple) and len(gs) == 2 and all(_is_int(v) for v in gs) and min(gs) >= 3):
            self._fail("grid_size", "a pair of integers (N_x, N_y), each >= 3")
        for key in ("n_uavs", "max_steps"):
            if not _is_int(getattr(self, key)) or getattr(self, key) < 1:
                self._fail(key, "an integer >= 1")
        b = self.base
        if not (isinstance(b, tuple) and len(b) == 2 and all(_is_int(v) for v in b)):
            self._fail("base", "a pair of integer cell coordinates (x, y)")
        if not (0 <= b[0] < gs[0] and 0 <= b[1] < gs[1]):
            self._fail("base", f"a cell inside the grid, 0 <= x < {gs[0]} and 0 <= y < {gs[1]}")
        for key in ("n_targets", "n_obstacles", "obstacle_radius", "escape_cells", "escape_attempts", "ascent_steps"):
            if not _is_int(getattr(self, key)) or getattr(self, key) < 0:
                self._fail(key, "an integer >= 0")
        free = self.n_cells - self._base_neighbourhood_size()
        if self.n_targets + self.n_obstacles > free:
            raise ValueError(
                f"METS config: n_targets + n_obstacles = {self.n_targets} + {self.n_obstacles} is invalid; "
                f"allowed: at most {free}, the cells of the {gs[0]}x{gs[1]} grid outside the base's 3x3 neighbourhood."
            )
        for key in ("cell_size_m",):
            if not _is_real(getattr(self, key)) or getattr(self, key) <= 0:
                self._fail(key, "a number > 0")
        for key in ("detect_radius", "target_alert_radius", "d_safe", "ascent_rate"):
            if not _is_real(getattr(self, key)) or getattr(self, key) < 0:
                self._fail(key, "a number >= 0")
        for key in ("escape_move_prob", "escape_detect_prob", "sensor_p", "p_max", "confirm_threshold", "prior"):
            v = getattr(self, key)
            if not _is_real(v) or not 0.0 <= v <= 1.0:
                self._fail(key, "a probability in [0, 1]")
        c = self.belief_clip
        if not (isinstance(c, tuple) and len(c) == 2 and all(_is_real(v) for v in c) and 0.0 <= c[0] < c[1] <= 1.0):
            self._fail("belief_clip", "a pair (low, high) with 0 <= low < high <= 1")
        if not c[0] <= self.prior <= c[1]:
            self._fail("prior", f"a probability inside belief_clip [{c[0]}, {c[1]}]")
        w = self.reward_weights
        if not (isinstance(w, tuple) and len(w) == 3 and all(_is_real(v) for v in w)):
            self._fail("reward_weights", "three numbers (w1, w2, w3) of Eq. 10")
        for key in ("r_first", "r_again", "r_collision"):
            if not _is_real(getattr(self, key)):
                self._fail(key, "a number")
        for key in ("gcla", "privileged_state", "agent_id", "sensor_noise", "ego_plan", "ego_agent_state", "ego_escape_cue"):
            if not isinstance(getattr(self, key), bool):
                self._fail(key, "True or False")
        if self.obs_type not in OBS_TYPES:
            self._fail("obs_type", " or ".join(repr(t) for t in OBS_TYPES))
        if self.reward_split not in REWARD_SPLITS:
            self._fail("reward_split", " or ".join(repr(t) for t in REWARD_SPLITS))
        if not (_is_real(self.team_share) and 0.0 <= self.team_share <= 1.0):
            self._fail("team_share", "a number in [0, 1] (the share of R/N in each UAV's reward)")
        if self.team_share and self.reward_split != "own":
            raise ValueError(
                f"METS config: team_share={self.team_share!r} blends each UAV's own share with the team's mean "
                f"reward; it is invalid with reward_split={self.reward_split!r}; allowed: team_share=0, or "
                "reward_split='own'."
            )
        if not (_is_real(self.plan_sighting_bonus) and self.plan_sighting_bonus >= 0.0):
            self._fail("plan_sighting_bonus", "a number >= 0 (bits the team plan adds to a sighted cell)")
        if not (_is_real(self.plan_escape_bonus) and self.plan_escape_bonus >= 0.0):
            self._fail("plan_escape_bonus", "a number >= 0 (bits the team plan adds to an escape cue's candidate cell)")
        if not (_is_int(self.escape_cue_follow) and self.escape_cue_follow >= 0):
            self._fail(
                "escape_cue_follow",
                "an integer >= 0 (the escape cue follows a vanish for this many times escape_cells steps; 0: to the "
                "episode's end)",
            )
        if self.scenario_ranges is not None and self.obs_type not in ("ego", "ego_dict"):
            raise ValueError(
                f"METS config: scenario_ranges needs an observation of one shape for every scenario; obs_type="
                f"{self.obs_type!r} is invalid with it; allowed: 'ego', 'ego_dict'."
            )
        if self.ego_escape_cue and self.obs_type not in ("ego", "ego_dict"):
            raise ValueError(
                f"METS config: ego_escape_cue is a part of the ego observation; obs_type={self.obs_type!r} is invalid "
                "with it; allowed: 'ego', 'ego_dict'."
            )
        if not (_is_int(self.ego_canvas) and self.ego_canvas >= 3 and self.ego_canvas % 2 == 1):
            self._fail("ego_canvas", "an odd integer >= 3 (blocks per side, the UAV in the centre one)")
        sc = self.ego_scales
        if not (
            isinstance(sc, tuple)
            and sc
            and all(_is_int(v) and v >= 1 and v % 2 == 1 for v in sc)
            and list(sc) == sorted(set(sc))
        ):
            self._fail("ego_scales", "increasing odd integers >= 1 (cells per block side), e.g. (1, 3, 9)")

    def _base_neighbourhood_size(self) -> int:
        bx, by = self.base
        nx, ny = self.grid_size
        return (min(bx + 1, nx - 1) - max(bx - 1, 0) + 1) * (min(by + 1, ny - 1) - max(by - 1, 0) + 1)


def with_required(given: dict[str, Any], required: dict[str, Any] | None, required_by: str) -> dict[str, Any]:
    """``given`` (scenario values) with the ``required`` ones a learner reads set; ValueError for a given value
    that contradicts one, naming ``required_by`` (e.g. "algo='ets_mappo'")."""
    for key, value in (required or {}).items():
        if key in given and given[key] != value:
            raise ValueError(
                f"{required_by} runs with {key}={value!r}, but {key}={given[key]!r} was given; allowed: {value!r}."
            )
    return {**given, **(required or {})}
