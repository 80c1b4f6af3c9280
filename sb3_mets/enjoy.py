"""Fly a saved policy (or a planner) on METS-v1: episode metrics, and an animated GIF.

    python -m sb3_mets.enjoy --algo ets_mappo -f logs [--exp-id N] [--load-best] [--episodes 5] [--seed 0]
    python -m sb3_mets.enjoy --algo mappo --model path/to/model.zip --gif flight.gif
    python -m sb3_mets.enjoy --algo greedy_entropy --no-render --episodes 20

The scenario is the run's (from ``METS-v1/config.yml`` beside the model) updated by ``--env-kwargs``.
Episode i is seeded ``seed + i``. Loading a ``.zip`` unpickles code: load only models you trust.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

import numpy as np

from sb3_mets.common.cli import CLIError, StoreDict

__all__ = ["fly", "load_policy", "add_policy_arguments", "policy_from_arguments", "main"]


def load_policy(algo: str, model_path: str | None, env_kwargs: dict[str, Any], seed: int = 0):
    """(policy, env kwargs): a loaded model with its run's scenario, or a planner (``random`` seeded ``seed``)."""
    from sb3_mets.algos import ALGO_ENV_KWARGS, ALGOS, PLANNERS
    from sb3_mets.common.mets_model import scenario_mismatch
    from sb3_mets.common.run_files import read_run_config
    from sb3_mets.envs import METSConfig

    if algo in PLANNERS:
        config = METSConfig.from_kwargs(**env_kwargs)
        planner = PLANNERS[algo](config, seed=seed) if algo == "random" else PLANNERS[algo](config)
        return planner, env_kwargs
    if algo not in ALGOS:
        raise CLIError(f"--algo {algo!r} is unknown; allowed: {', '.join(sorted([*ALGOS, *PLANNERS]))}.")
    if model_path is None or not os.path.isfile(model_path):
        raise CLIError(f"No model file {model_path!r}; give --model PATH.zip or -f LOG_FOLDER.")
    run_kwargs = dict(read_run_config(model_path).get("env_kwargs") or {})
    METSConfig.from_kwargs(**{**run_kwargs, **env_kwargs})  # a clear error for a bad value before loading anything
    try:
        model = ALGOS[algo].load(model_path, device="cpu")
    except (ValueError, KeyError, RuntimeError, EOFError, OSError) as err:
        import zipfile

        from sb3_mets.envs.registration import EnvVersionError

        if isinstance(err, EnvVersionError):  # a model of a retired env version: the message names it
            raise CLIError(str(err)) from err
        if isinstance(err, (zipfile.BadZipFile, EOFError, KeyError, OSError)) or "zip" in str(err).lower():
            raise CLIError(f"{model_path} is not a readable {algo} model: {err}") from err
        raise
    # the scenario: the one saved in the model (else its run's), updated by the caller's values
    base = getattr(model, "env_config", None) or run_kwargs
    kwargs = {**base, **env_kwargs, **{k: v for k, v in ALGO_ENV_KWARGS[algo].items() if v is not None}}
    METSConfig.from_kwargs(**kwargs)
    message = scenario_mismatch(getattr(model, "env_config", None), kwargs)
    if message is not None:
        raise CLIError(f"{model_path}: {message}")
    return model, kwargs


def _batch(obs: dict, agents: list[str]):
    first = obs[agents[0]]
    if isinstance(first, dict):
        return {k: np.stack([obs[a][k] for a in agents]) for k in first}
    return np.stack([obs[a] for a in agents])


def fly(
    policy,
    env_kwargs: dict,
    episodes: int,
    seed: int,
    deterministic: bool = True,
    gif: str | None = None,
    fps: int = 5,
    picture: str | None = None,
) -> list[dict[str, Any]]:
    """Run ``episodes`` episodes with the PettingZoo env; frames of the first go to ``gif``, its last frame
    to ``picture`` (PNG)."""
    from sb3_mets.envs import mets_v1

    env = mets_v1.parallel_env(render_mode="rgb_array" if gif or picture else None, **env_kwargs)
    results, frames = [], []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        agents = list(env.possible_agents)
        if gif and ep == 0:
            frames.append(env.render())
        while env.agents:
            actions, _ = policy.predict(_batch(obs, agents), deterministic=deterministic)
            obs, _, _, _, infos = env.step(dict(zip(agents, np.asarray(actions).reshape(-1).tolist())))
            if gif and ep == 0:
                frames.append(env.render())
        if picture and ep == 0:
            import matplotlib.image

            os.makedirs(os.path.dirname(os.path.abspath(picture)), exist_ok=True)
            matplotlib.image.imsave(picture, frames[-1] if gif else env.render())
        results.append(infos[agents[0]])
    if gif:
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        os.makedirs(os.path.dirname(os.path.abspath(gif)), exist_ok=True)
        images[0].save(gif, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    env.close()
    return results


def add_policy_arguments(parser: argparse.ArgumentParser, episodes: int) -> None:
    """The flags that pick a model (or planner) and the episodes to fly, shared by ``enjoy`` and ``evaluate``."""
    parser.add_argument("--algo", default="ets_mappo", help="algorithm of the model, or a planner")
    parser.add_argument("--env", default="METS-v1", help="env id")
    parser.add_argument("-f", "--folder", default="logs", help="log folder of the runs")
    parser.add_argument("--exp-id", type=int, default=0, help="run number (0: the latest)")
    parser.add_argument("--load-best", action="store_true", help="load best_model.zip instead of the final model")
    parser.add_argument("--model", default=None, help="a model .zip (instead of -f/--exp-id)")
    parser.add_argument("--episodes", type=int, default=episodes, help="episodes to fly")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode (episode i: seed + i)")
    parser.add_argument("--stochastic", action="store_true", help="sample actions instead of the most likely")
    parser.add_argument("--env-kwargs", nargs="*", action=StoreDict, default={}, help="scenario values, key:value")


def policy_from_arguments(parser: argparse.ArgumentParser, args: argparse.Namespace):
    """(policy, env kwargs, model path or None) for parsed :func:`add_policy_arguments` flags; raises CLIError."""
    from sb3_mets.algos import ALGOS, PLANNERS
    from sb3_mets.common.run_files import find_model
    from sb3_mets.envs.registration import env_id_problem

    if args.algo not in ALGOS and args.algo not in PLANNERS:
        raise CLIError(f"--algo {args.algo!r} is unknown; allowed: {', '.join(sorted([*ALGOS, *PLANNERS]))}.")
    problem = env_id_problem(args.env)
    if problem is not None:
        parser.error(f"--env {problem}")
    if args.episodes < 1:
        parser.error(f"--episodes {args.episodes} is invalid; allowed: an integer >= 1.")
    model_path = args.model
    if args.algo not in PLANNERS and model_path is None:
        model_path = find_model(args.algo, args.folder, args.env, args.exp_id, args.load_best)
    policy, env_kwargs = load_policy(args.algo, model_path, args.env_kwargs, seed=args.seed)
    return policy, env_kwargs, model_path


def main(argv: list[str] | None = None) -> int:
    from sb3_mets.common.evaluation import report_lines

    parser = argparse.ArgumentParser(prog="python -m sb3_mets.enjoy", description=__doc__.split("\n")[0])
    add_policy_arguments(parser, episodes=5)
    parser.add_argument("--gif", default=None, help="write the first episode as an animated GIF here")
    parser.add_argument("--no-render", action="store_true", help="no pictures (the default unless --gif)")
    args = parser.parse_args(argv)
    try:
        policy, env_kwargs, model_path = policy_from_arguments(parser, args)
        gif = None if args.no_render else args.gif
        results = fly(policy, env_kwargs, args.episodes, args.seed, not args.stochastic, gif)
    except (CLIError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    source = model_path or "planner"
    print(f"{args.algo} ({source}) on METS-v1 {env_kwargs}, {args.episodes} episodes from seed {args.seed}:")
    print("\n".join(report_lines(results)))
    if gif:
        print(f"wrote {gif}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
