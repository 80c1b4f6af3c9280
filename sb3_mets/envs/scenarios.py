"""Scenario ranges (docs/environment.md, "Scenario ranges"): the team sizes, map sides, target counts and episode
lengths one training draws from, the paper's densities scaled to the map.

A map of side L holds round(10·L²/400) targets and round(15·L²/400) obstacles and lasts round(50·L/20) steps: the
paper's 20 × 20 map with 10 targets, 15 obstacles and 50 steps, at the same density and the same steps per cell
of side. ``target_factor`` and ``step_factor`` scale the targets and the steps around that (0.5–1.5 and 1–2 give
the 20 × 20 map 5–15 targets and 50–100 steps).

>>> ranges = ScenarioRanges.of({"n_uavs": [2, 8], "map_side": [15, 40]})
>>> scaled_scenario(30)
{'grid_size': (30, 30), 'n_targets': 22, 'n_obstacles': 34, 'max_steps': 75}
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["ScenarioRanges", "RANGE_KEYS", "scaled_scenario"]

#: the keys of ``scenario_ranges``, with their defaults (the ranges the ``ego_mappo`` config trains on)
RANGE_KEYS = {"n_uavs": (2, 8), "map_side": (15, 40), "target_factor": (0.5, 1.5), "step_factor": (1.0, 2.0)}
_INTEGER_KEYS = ("n_uavs", "map_side")


def scaled_scenario(side: int, target_factor: float = 1.0, step_factor: float = 1.0) -> dict[str, Any]:
    """The scenario values of a ``side × side`` map at the paper's densities (targets, obstacles, steps), the
    targets and steps scaled by the factors."""
    return {
        "grid_size": (side, side),
        "n_targets": max(int(round(10 * side * side / 400 * target_factor)), 1),
        "n_obstacles": int(round(15 * side * side / 400)),
        "max_steps": max(int(round(50 * side / 20 * step_factor)), 1),
    }


@dataclass(frozen=True)
class ScenarioRanges:
    """Closed ranges (low, high) of ``n_uavs``, ``map_side``, ``target_factor`` and ``step_factor``."""

    n_uavs: tuple[int, int]
    map_side: tuple[int, int]
    target_factor: tuple[float, float]
    step_factor: tuple[float, float]

    @classmethod
    def of(cls, value) -> ScenarioRanges:
        """From a mapping ``{key: [low, high]}`` (missing keys take :data:`RANGE_KEYS`' ranges), or the triples
        ``((key, low, high), ...)`` a config holds; ValueError naming a bad key or range."""
        if isinstance(value, ScenarioRanges):
            return value
        pairs = dict(value) if isinstance(value, dict) else {t[0]: tuple(t[1:]) for t in value}
        unknown = sorted(set(pairs) - set(RANGE_KEYS))
        if unknown:
            raise ValueError(f"scenario_ranges: unknown key(s) {unknown}; allowed: {', '.join(RANGE_KEYS)}.")
        ranges = {}
        for key, default in RANGE_KEYS.items():
            pair = tuple(pairs.get(key, default))
            integral = key in _INTEGER_KEYS
            kind = numbers.Integral if integral else numbers.Real
            if len(pair) != 2 or not all(isinstance(v, kind) and not isinstance(v, bool) for v in pair) or pair[0] > pair[1]:
                what = "integers" if integral else "numbers"
                raise ValueError(
                    f"scenario_ranges: {key}={list(pair)!r} is invalid; allowed: [low, high], {what}, low <= high."
                )
            ranges[key] = tuple(int(v) if integral else float(v) for v in pair)
        if (
            ranges["n_uavs"][0] < 1
            or ranges["map_side"][0] < 5
            or ranges["target_factor"][0] <= 0
            or ranges["step_factor"][0] <= 0
        ):
            allowed = "n_uavs >= 1, map_side >= 5, target_factor and step_factor > 0"
            raise ValueError(f"scenario_ranges: {ranges} is invalid; allowed: {allowed}.")
        return cls(**ranges)

    def as_triples(self) -> tuple[tuple[Any, ...], ...]:
        """``((key, low, high), ...)``: how a config holds them (hashable, and YAML as lists)."""
        return tuple((key, *getattr(self, key)) for key in RANGE_KEYS)

    def team_sizes(self, n_lanes: int) -> list[int]:
        """The team size of each of ``n_lanes`` env copies: the range's sizes in turn, so that every size flies as
        soon as there are as many copies."""
        low, high = self.n_uavs
        return [low + i % (high - low + 1) for i in range(n_lanes)]

    def draw(self, rng: np.random.Generator) -> dict[str, Any]:
        """One scenario's map, targets, obstacles and steps (the team size is the copy's), drawn from ``rng``."""
        side = int(rng.integers(self.map_side[0], self.map_side[1] + 1))
        target_factor = float(rng.uniform(*self.target_factor))
        step_factor = float(rng.uniform(*self.step_factor))
        return scaled_scenario(side, target_factor, step_factor)

    def problem(self, config) -> str | None:
        """None if the fixed scenario ``config`` lies in these ranges, else one line naming the key, the range and
        the value: its team size and (square) map side in theirs, its targets and steps within what the ranges
        give any map (so ``grid_size: [30, 30]`` alone, with 10 targets and 50 steps, is in)."""
        nx, ny = config.grid_size
        if not self.n_uavs[0] <= config.n_uavs <= self.n_uavs[1]:
            return f"n_uavs={config.n_uavs} is outside the model's range {self.n_uavs[0]}..{self.n_uavs[1]}"
        if nx != ny or not self.map_side[0] <= nx <= self.map_side[1]:
            low, high = self.map_side
            return f"grid_size={[nx, ny]} is outside the model's range: square maps of side {low}..{high}"
        smallest = scaled_scenario(self.map_side[0], self.target_factor[0], self.step_factor[0])
        largest = scaled_scenario(self.map_side[1], self.target_factor[1], self.step_factor[1])
        for key in ("n_targets", "max_steps"):
            value = getattr(config, key)
            if not smallest[key] <= value <= largest[key]:
                return f"{key}={value} is outside the model's range {smallest[key]}..{largest[key]}"
        return None
