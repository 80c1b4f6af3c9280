"""Run an exported actor on a UAV: ONNX Runtime and NumPy only — no pickle, no torch, no SB3.

    from sb3_mets.deploy import OnnxActor

    actor = OnnxActor("actor.onnx")            # reads actor.json beside it (written by sb3_mets.export)
    action = actor.act(observation)             # one UAV's flat observation (obs_size,) -> a move 0..8
    actions, _ = actor.predict(batch)           # SB3's signature, (n, obs_size) -> (n,)
    action = actor.act(observation, action_mask=mask)  # an actor trained with the masks: the moves allowed
    env = actor.make_env(64, seed=1000)         # the simulated env the actor reads (actor.json's scenario)

The ``.onnx`` file holds only the network's graph and weights; unlike an SB3 ``.zip`` it runs no code
when loaded. The layout JSON says how the observation is built (docs/environment.md, "Observation and state")
and what the moves mean.
"""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np

__all__ = ["OnnxActor", "LAYOUT_FORMAT"]

LAYOUT_FORMAT = "sb3_mets.onnx_actor/1"


class OnnxActor:
    """An exported sb3_mets actor: flat observation -> the most likely (or highest-valued) move.

    :param path: the ``.onnx`` file
    :param layout: its layout JSON (default: the same path with ``.json``)
    :param threads: ONNX Runtime intra-op threads (1: the lowest latency for one UAV's decision)
    """

    def __init__(self, path: str, layout: str | None = None, threads: int = 1) -> None:
        import onnxruntime as ort

        layout = layout or os.path.splitext(path)[0] + ".json"
        if not os.path.isfile(path):
            raise FileNotFoundError(f"No ONNX actor {path!r}; write one with python -m sb3_mets.export.")
        if not os.path.isfile(layout):
            raise FileNotFoundError(f"No layout file {layout!r} beside {path!r} (python -m sb3_mets.export writes both).")
        with open(layout) as f:
            self.layout: dict[str, Any] = json.load(f)
        if self.layout.get("format") != LAYOUT_FORMAT:
            raise ValueError(f"{layout} is not an sb3_mets actor layout (format {self.layout.get('format')!r}).")
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        self.session = ort.InferenceSession(path, sess_options=options, providers=["CPUExecutionProvider"])
        self.input_name = self.session.get_inputs()[0].name
        self.obs_size = int(self.layout["input"]["shape"][1])
        self.n_actions = int(self.layout["output"]["n_actions"])
        self.output_kind = self.layout["output"]["kind"]
        #: trained with the known-obstacle action masks (``ippo_masked``, ``mask_known_obstacles``): its decisions
        #: are to be taken over the allowed moves, given as ``action_masks`` (the env's ``action_masks()``)
        self.trained_with_action_masks = bool(self.layout.get("trained_with_action_masks", False))
        self._rng = np.random.default_rng(0)

    def scores(self, obs: np.ndarray) -> np.ndarray:
        """The network's outputs (logits or Q-values), (n, n_actions), for a batch (n, obs_size)."""
        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim != 2 or obs.shape[1] != self.obs_size:
            raise ValueError(f"observation of shape {obs.shape} is invalid; allowed: (n, {self.obs_size}) float32.")
        if not np.all(np.isfinite(obs)):
            raise ValueError("observation holds NaN or infinite values; allowed: finite values in [-1, 1].")
        return self.session.run(None, {self.input_name: obs})[0]

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True, action_masks=None):
        """SB3's ``predict``: one UAV's observation (obs_size,) or a batch (n, obs_size), or a Dict observation
        with ``"obs"``. Deterministic: the best move; otherwise (logits only) a sample from the softmax.
        ``action_masks`` (n_actions,) or (n, n_actions), True where a move is allowed: the choice is among those
        (as sb3-contrib's ``MaskablePPO.predict``)."""
        obs = observation["obs"] if isinstance(observation, dict) else observation
        obs = np.asarray(obs, dtype=np.float32)
        single = obs.ndim == 1
        scores = self.scores(obs[None] if single else obs)
        if action_masks is not None:
            allowed = np.asarray(action_masks, dtype=bool).reshape(scores.shape)
            scores = np.where(allowed, scores, -np.inf)
        if deterministic or self.output_kind != "logits":
            actions = scores.argmax(axis=-1)
        else:
            p = np.exp(scores - scores.max(axis=-1, keepdims=True))
            p /= p.sum(axis=-1, keepdims=True)
            actions = (p.cumsum(axis=-1) > self._rng.random((len(p), 1))).argmax(axis=-1)
        actions = actions.astype(np.int64)
        return (actions[0] if single else actions), state

    def make_env(self, n_copies: int = 1, seed: int | None = None, render_mode: str | None = None, **changes: Any):
        """The env this actor reads, as a torch-free vector env (:class:`~sb3_mets.envs.METSBatchEnv`,
        ``n_copies * n_uavs`` slots): the layout's ``env_id`` and scenario (``env_config``, flat observations).

        :param n_copies: env copies
        :param seed: seed of the first reset (copy i gets ``seed + i``)
        :param render_mode: None or ``"rgb_array"``
        :param changes: scenario values to change (``max_steps``, ``n_targets``, ...); the keys that set the
            observation (:data:`~sb3_mets.common.records.provenance.SHAPE_KEYS`) must keep the actor's values
        """
        from sb3_mets.common.records.provenance import scenario_mismatch
        from sb3_mets.envs import METSBatchEnv, METSConfig
        from sb3_mets.envs.registration import env_id_problem

        env_id = self.layout.get("env_id", "METS-v0")  # a layout without one was written for METS-v0
        problem = env_id_problem(env_id)
        if problem is not None:
            raise ValueError(f"this actor was exported for env {problem}")
        kwargs = {**self.layout["env_config"], **changes}
        message = scenario_mismatch(self.layout["env_config"], kwargs)
        if message is not None:
            raise ValueError(message.replace("the model", "the actor"))
        config = METSConfig.from_kwargs(**kwargs)
        if self.layout.get("scenario_ranges"):  # an ego actor: the scenarios it was trained on
            from sb3_mets.envs.scenarios import ScenarioRanges

            problem = ScenarioRanges.of(self.layout["scenario_ranges"]).problem(config)
            if problem is not None:
                raise ValueError(f"{problem} (the scenarios the actor was trained on).")
        return METSBatchEnv(n_copies, seed=seed, render_mode=render_mode, config=config)

    def act(self, observation, action_mask=None) -> int:
        """One UAV's move (0..8) from its flat observation; ``action_mask`` (9,): the moves allowed (an actor
        trained with the masks: the moves that do not end within ``d_safe`` of an obstacle the UAV knows)."""
        return int(self.predict(np.asarray(observation).reshape(-1), action_masks=action_mask)[0])

    def seed(self, seed: int) -> None:
        """Seed the sampling of stochastic predictions."""
        self._rng = np.random.default_rng(seed)
