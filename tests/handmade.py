"""Hand-set draws and crafted scenarios, for the tests of the env's rules (``from handmade import crafted``)."""

from __future__ import annotations

import numpy as np

from sb3_mets.envs import mets_v1


class FixedDraws:
    """A stand-in for a copy's generator: every step's draws are ``value`` except where ``set`` says."""

    def __init__(self, value: float = 0.999) -> None:
        self.value = value
        self.queue: list[dict[int, float]] = []

    def push(self, overrides: dict[int, float] | None = None) -> None:
        self.queue.append(overrides or {})

    def random(self, out: np.ndarray) -> np.ndarray:
        out[:] = self.value
        for k, v in (self.queue.pop(0) if self.queue else {}).items():
            out[k] = v
        return out


def crafted(uavs, targets=(), obstacles=(), **config):
    """A one-copy env laid out by hand, with :class:`FixedDraws` as its generator.

    Draw layout per step: ``n_uavs * disc_size`` scan draws (UAV-major, disc order), then ``n_targets``
    escape-move draws, then ``n_targets`` direction draws. 0.999 means: every scan reports "no target"
    (over an empty cell and, with p < 0.999, over a target too) and no target flees (with P_c < 0.999).
    """
    config.setdefault("n_uavs", len(uavs))
    config.setdefault("n_targets", len(targets))
    config.setdefault("n_obstacles", len(obstacles))
    env = mets_v1.parallel_env(**config)
    env.reset(seed=0)
    draws = FixedDraws()
    env.core.draws.generators = [draws]
    env.core.place(0, obstacles=list(obstacles), targets=list(targets), uavs=list(uavs))
    return env, draws


def disc_index(env, u: int, cell_xy, at_xy) -> int:
    """Index in the step's draws of the scan by UAV ``u`` (standing at ``at_xy``) of cell ``cell_xy``."""
    core = env.core
    ny = core.ny
    cells = core.geometry.scan_disc[at_xy[0] * ny + at_xy[1]]
    k = int(np.flatnonzero(cells == cell_xy[0] * ny + cell_xy[1])[0])
    return u * core.disc_size + k


def act(env, *moves):
    """Step with one move per UAV, in agent order."""
    return env.step({a: m for a, m in zip(env.agents, moves)})
