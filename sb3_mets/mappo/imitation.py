"""A warm start by imitating the greedy planner: DAgger (Ross, Gordon & Bagnell 2011) onto a MAPPO actor, before
its PPO training (``ego_mappo``'s ``imitation_timesteps``; docs/algorithms.md, "EGO-MAPPO").

Round k flies the VecEnv for ``timesteps / rounds`` agent-steps, each step taken by the planner with probability
β_k = 2^-k and by the actor (sampled, masked) otherwise; every visited observation is labelled with the planner's
move, added to the data of the rounds before, and the actor is fitted to all of it by cross-entropy (over the
allowed moves when the model masks). Round 0 is behaviour cloning; the later rounds add the states the actor's
own mistakes lead to, which cloning alone never shows it.

Why by hand: the ``imitation`` library builds on SB3, but its releases pin ``stable-baselines3~=2.2`` and
``gymnasium~=0.29``, below the versions the project runs on; and what is imitated here is a planner that reads
the cores' state while the actor reads the ego observation, which its experts (policies on the same
observation) do not model.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from torch.nn import functional as F

from sb3_mets.common.learners.policies import obs_part

__all__ = ["planner_actions", "dagger", "planned_moves", "smoothed_cross_entropy"]


def planner_actions(venv: Any) -> np.ndarray:
    """The greedy planner's move for every slot of a METS VecEnv (the native one, or the mixed one of scenario
    ranges), whatever ``obs_type`` it returns: each core's team plan (the planner's moves on the flat
    observation, :meth:`~sb3_mets.envs.core.METSCore.team_plan`)."""
    env = venv.unwrapped
    cores = getattr(env, "cores", None) or [env.core]
    return np.concatenate([core.team_plan().moves.reshape(-1) for core in cores])


def planned_moves(obs: th.Tensor, layout) -> th.Tensor:
    """The team plan's move of each row of ego observations ``obs`` (N, ``layout.size``), from its plan part's
    one-hot (``ego_plan``; docs/environment.md, "The team's plan")."""
    start, stop = layout.plan_move_window()
    return obs[:, start:stop].argmax(dim=1)


def _fit(
    model, obs: np.ndarray, moves: np.ndarray, masks: np.ndarray | None, epochs: int, batch_size: int, smoothing: float, rng
) -> dict:
    """``epochs`` passes of cross-entropy steps of the actor on (obs, planner move) in minibatches, the target
    the planner's move with 1 − ``smoothing`` and the allowed moves (all nine unmasked) sharing ``smoothing``."""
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
            loss = smoothed_cross_entropy(logits, y, m, smoothing)
            model._optimizer_step(policy.actor_optimizer, loss, policy.actor_parameters)
            losses.append(loss.item())
            hits.append((logits.argmax(1) == y).float().mean().item())
    policy.set_training_mode(False)
    last = slice(-max(1, len(losses) // epochs), None)  # the last pass's minibatches
    return {"cross_entropy": float(np.mean(losses[last])), "agreement": float(np.mean(hits[last]))}


def smoothed_cross_entropy(logits: th.Tensor, moves: th.Tensor, masks: th.Tensor | None, smoothing: float) -> th.Tensor:
    """Cross-entropy to the planner's ``moves`` smoothed over the allowed moves only. Why not torch's
    ``label_smoothing``: it spreads the share over all nine moves, and a masked move's logit (-1e8) would make the
    loss huge; a policy kept from certainty goes on sampling other moves for PPO to weigh."""
    if not smoothing:
        return F.cross_entropy(logits, moves)
    allowed = th.ones_like(logits) if masks is None else masks.float()
    target = smoothing * allowed / allowed.sum(dim=1, keepdim=True)
    target = target + (1.0 - smoothing) * F.one_hot(moves, logits.shape[1]).float()
    return -(target * F.log_softmax(logits, dim=1)).sum(dim=1).mean()


def dagger(
    model,
    venv: Any,
    timesteps: int,
    rounds: int = 4,
    epochs: int = 3,
    batch_size: int = 512,
    seed: int | None = None,
    smoothing: float = 0.0,
) -> list[dict[str, float]]:
    """Fit ``model``'s actor to the greedy planner by DAgger on ``venv`` (the model's VecEnv), ``timesteps``
    agent-steps in all over ``rounds`` rounds; returns each round's rows, cross-entropy and agreement (the share
    of the last pass's minibatch rows where the actor's likeliest move is the planner's). ``smoothing``: the
    target's share spread over the allowed moves (:func:`smoothed_cross_entropy`).

    The data are kept as float16 (the ego observation's values lie in [0, 1]): 4.4 kB a row.
    """
    if rounds < 1 or epochs < 1 or batch_size < 1 or timesteps < rounds * venv.num_envs or not 0 <= smoothing < 1:
        raise ValueError(
            f"imitation timesteps={timesteps}, rounds={rounds}, epochs={epochs}, batch_size={batch_size}, smoothing="
            f"{smoothing} are invalid; allowed: rounds, epochs, batch_size >= 1, timesteps >= rounds x {venv.num_envs} "
            "slots and 0 <= smoothing < 1."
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
        log.append({"round": k, "rows": len(data[1]), **_fit(model, *data, epochs, batch_size, smoothing, rng)})
        if model.verbose >= 1:
            done = log[-1]
            print(
                f"imitation round {k}: {done['rows']} rows, cross-entropy {done['cross_entropy']:.3f}, "
                f"agreement {done['agreement']:.3f}"
            )
    return log
