"""PettingZoo's own conformance tests (``pettingzoo.test``) on METS-v1: the parallel env and its AEC form
(``mets_v1.env()``: PettingZoo's AEC conversion with its checks), for the default scenario, for GCLA with Dict
observations and for the ego observation on another team and map. PettingZoo reports some breaches only as
warnings (a live agent given no observation, ...): here they fail the test.

Not run, of ``pettingzoo.test``:

- ``performance_benchmark``: a benchmark, not a test (it prints steps per second and asserts nothing);
  ``python -m sb3_mets.benchmark env`` measures the env.
- ``test_save_obs``: for image observations only (a Box of 0..255, H × W [× 1 or 3]); ours are a flat Box in
  [-1, 1] or a Dict of such a Box and C × H × W planes in [0, 1], on which it only prints "did not save".
- ``manual_control_test``: for envs with a keyboard-driven ``manual_control()``; METS has none.
"""

from __future__ import annotations

import types

import pytest
from pettingzoo.test import (
    api_test,
    bombardment_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
    seed_test,
    state_test,
)

from sb3_mets.envs import mets_v1

pytestmark = pytest.mark.filterwarnings("error::UserWarning")

CONFIGS = [
    {},
    {"gcla": True, "obs_type": "dict"},
    {"obs_type": "ego", "n_uavs": 4, "grid_size": (30, 30), "ego_plan": True, "reward_split": "own"},
]


PARALLEL_CONFIGS = [
    *CONFIGS,
    {"gcla": True},
    {"obs_type": "dict"},
    {"n_uavs": 1, "grid_size": (8, 6)},
    {"obs_type": "ego_dict"},
]


@pytest.mark.parametrize("kwargs", PARALLEL_CONFIGS)
def test_parallel_api(kwargs):
    parallel_api_test(mets_v1.parallel_env(**kwargs), num_cycles=120)  # two episodes of 50 steps (or more)


@pytest.mark.parametrize("kwargs", CONFIGS)
def test_parallel_seed(kwargs):
    parallel_seed_test(lambda: mets_v1.parallel_env(**kwargs), num_cycles=120)


@pytest.mark.parametrize("kwargs", CONFIGS)
def test_aec_api(kwargs):
    api_test(mets_v1.env(**kwargs), num_cycles=60)


@pytest.mark.parametrize("kwargs", CONFIGS)
def test_aec_seed(kwargs):
    seed_test(lambda: mets_v1.env(**kwargs), num_cycles=60)


@pytest.mark.parametrize("kwargs", CONFIGS)
def test_render(kwargs, monkeypatch):
    import matplotlib.pyplot as plt

    monkeypatch.setattr(plt, "pause", lambda *_: None)  # "human" draws into a window (none under Agg)
    # every render mode of the metadata: "rgb_array" gives an H × W × 3 uint8 picture, "human" None
    render_test(lambda render_mode=None: mets_v1.env(render_mode=render_mode, **kwargs))


@pytest.mark.parametrize("kwargs", CONFIGS)
def test_max_cycles(kwargs):
    # max_cycles_test wants a module whose parallel_env and env take max_cycles, the episode length in steps;
    # METS calls it max_steps, so this module passes it on under that name
    module = types.SimpleNamespace(
        parallel_env=lambda max_cycles: mets_v1.parallel_env(max_steps=max_cycles, **kwargs),
        env=lambda max_cycles: mets_v1.env(max_steps=max_cycles, **kwargs),
    )
    max_cycles_test(module)


@pytest.mark.parametrize("kwargs", CONFIGS)
def test_state(kwargs):
    state_test(mets_v1.env(**kwargs), mets_v1.parallel_env(**kwargs), num_cycles=60)


@pytest.mark.parametrize("kwargs", CONFIGS)
def test_bombardment(kwargs):
    bombardment_test(mets_v1.env(**kwargs), cycles=20)
