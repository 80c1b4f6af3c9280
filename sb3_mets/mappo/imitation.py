"""A warm start by imitating the greedy planner: DAgger (Ross, Gordon & Bagnell 2011) onto a MAPPO actor, before
its PPO training (``ego_mappo``'s ``imitation_timesteps``; docs/algorithms.md, "EGO-MAPPO").

Round k flies the VecEnv for ``timesteps / rounds`` agent-steps, each step taken by the planner with probability
β_k = 2^-k and by the actor (sampled, masked) otherwise; every visited observation is labelled with the planner's
move, added to the data of the rounds before, and the actor is fitted to all of it by cross-entropy (over the
allowed moves when the model masks). Round 0 is behaviour cloning; the later rounds add the states the actor's
own mistakes lead to, which cloning alone never shows it.

Why by hand: the ``imitation`` library builds on SB3, but its releases pin ``stable-baselines3~=2.2`` and
``gymnasium~=0.29``, below the versions the project runs on; and what is imitated here is a planner that reads
the cores' flat observations while the actor reads the ego ones, which its experts (policies on the same
observation) do not model.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from torch.nn import functional as F

from sb3_mets.common.policies import obs_part
from sb3_mets.heuristics.greedy_entropy import GreedyEntropy

__all__ = ["planner_actions", "dagger"]


def planner_actions(venv: Any) -> np.ndarray:
    """The greedy planner's move for every slot of a METS VecEnv (the native one, or the mixed one of scenario
    ranges), read from each core's flat observation whatever ``obs_type`` the VecEnv returns."""
    env = venv.unwrapped
    cores = getattr(env, "cores", None) or [env.core]
    moves = []
    for core in cores:
        planner = getattr(core, "_greedy_planner", None)
        if planner is None:  # one per core: a mixed VecEnv makes a new core (a new scenario) at every episode
            planner = core._greedy_planner = GreedyEntropy(core.config)
        flat = core.observations()
        moves.append(planner.predict(flat.reshape(-1, flat.shape[-1]))[0])
    return np.concatenate(moves)


def _fit(model, obs: np.ndarray, moves: np.ndarray, masks: np.ndarray | None, epochs: int, batch_size: int, rng) -> dict:
    """``epochs`` passes of cross-entropy steps of the actor on (obs, planner move) in minibatches."""
    policy = model.policy
    policy.set_training_mode(True)
    n = len(moves)
    losses, hits = [], []
    for _ in range(epochs):
        order = rng.permutation(n)
        for start in range(0, n, batch_size):
            rows = order[start : start + batch_size]
            x = th.as_tensor(obs[rows], dtype=th.float32, device=model.device)
            m = None if masks is None else th.as_tensor(masks[rows], device=model.device)
            y = th.as_tensor(moves[rows], device=model.device)
            logits = policy.action_logits(x, m)
            loss = F.cross_entropy(logits, y)
            model._optimizer_step(policy.actor_optimizer, loss, policy.actor_parameters)
            losses.append(loss.item())
            hits.append((logits.argmax(1) == y).float().mean().item())
    policy.set_training_mode(False)
    last = slice(-max(1, len(losses) // epochs), None)  # the last pass's minibatches
    return {"cross_entropy": float(np.mean(losses[last])), "agreement": float(np.mean(hits[last]))}


def dagger(
    model,
    venv: Any,
    timesteps: int,
    rounds: int = 4,
    epochs: int = 3,
    batch_size: int = 512,
    seed: int | None = None,
) -> list[dict[str, float]]:
    """Fit ``model``'s actor to the greedy planner by DAgger on ``venv`` (the model's VecEnv), ``timesteps``
    agent-steps in all over ``rounds`` rounds; returns each round's rows, cross-entropy and agreement (the share
    of the last pass's minibatch rows where the actor's likeliest move is the planner's).

    The data are kept as float16 (the ego observation's values lie in [0, 1]): 4.4 kB a row.
    """
    if rounds < 1 or epochs < 1 or batch_size < 1 or timesteps < rounds * venv.num_envs:
        raise ValueError(
            f"imitation timesteps={timesteps}, rounds={rounds}, epochs={epochs}, batch_size={batch_size} are invalid; "
            f"allowed: rounds, epochs, batch_size >= 1 and timesteps >= rounds x {venv.num_envs} slots."
        )
    rng = np.random.default_rng(seed)
    masked = bool(model.mask_known_obstacles)  # then every step's masks are kept, for the fit
    steps_per_round = timesteps // rounds // venv.num_envs
    obs_rows, move_rows, mask_rows, log = [], [], [], []
    venv = venv.unwrapped  # past the monitor: these episodes are the planner's, not the learner's
    obs = venv.reset()
    for k in range(rounds):
        beta = 0.5**k
        for _ in range(steps_per_round):
            actor_obs = obs_part(obs)
            masks = model._action_masks(venv)  # None unless the model masks
            moves = planner_actions(venv)
            kept = slice(None) if masks is None else masks[np.arange(len(moves)), moves]  # a move it may take
            obs_rows.append(actor_obs[kept].astype(np.float16))
            move_rows.append(moves[kept])
            if masked:
                mask_rows.append(masks[kept])
            if rng.random() < beta:
                actions = moves
            else:
                actions, _ = model.predict(obs, deterministic=False, action_masks=masks)
            obs, _, _, _ = venv.step(actions)
        data = np.concatenate(obs_rows), np.concatenate(move_rows), np.concatenate(mask_rows) if masked else None
        log.append({"round": k, "rows": len(data[1]), **_fit(model, *data, epochs, batch_size, rng)})
        if model.verbose >= 1:
            done = log[-1]
            print(
                f"imitation round {k}: {done['rows']} rows, cross-entropy {done['cross_entropy']:.3f}, "
                f"agreement {done['agreement']:.3f}"
            )
    return log
