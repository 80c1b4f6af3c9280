"""Each CLI's ``--help`` lists the flags and choices it really takes (the algorithms from the registry, the VecEnv
kinds), and not the flags that mean nothing to it."""

from __future__ import annotations

import re

import pytest

from sb3_mets import benchmark, demo, enjoy, evaluate, export, train
from sb3_mets.algos import ALGOS, PLANNERS
from sb3_mets.envs import VEC_ENV_KINDS
from sb3_mets.experiments import __main__ as experiments
from sb3_mets.hpo import OPTIMIZE_METRICS


def help_text(main, argv=()) -> str:
    """What ``python -m ... [argv] --help`` prints (argparse exits 0 after it)."""
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as exit_info:
        main([*argv, "--help"])
    assert exit_info.value.code == 0
    return re.sub(r"\s+", " ", out.getvalue())  # argparse wraps lines: compare with single spaces


def option_help(text: str, flag: str) -> str:
    """The help of one option in a flattened ``--help``: from the flag to the next option."""
    return re.search(rf" {flag} [A-Z_]+ (.*?)(?= --?[a-z]|$)", text.split("options:", 1)[1]).group(1)


def flags(text: str) -> set[str]:
    return set(re.findall(r"(?<![\w-])(--?[a-zA-Z][\w-]*)", text))


def test_train_help():
    text = help_text(train.main)
    for flag in ("--algo", "-n", "--eval-freq", "--vec-env", "--resume", "--final-eval", "--optimize-metric", "-params"):
        assert flag in flags(text)
    assert all(name in text for name in ALGOS)  # every registered learner, read from sb3_mets.algos
    assert all(kind in text for kind in VEC_ENV_KINDS) and all(m in text for m in OPTIMIZE_METRICS)
    for absent in ("dummy", "subproc", "a2c", "sac", "--truncate-last-trajectory", "--wandb-project-name"):
        assert absent not in text
    algo = option_help(text, "--algo")
    assert all(name in algo for name in ALGOS) and not any(name in algo for name in PLANNERS)  # train flies no planner


@pytest.mark.parametrize("module", [enjoy, evaluate])
def test_fly_help_offers_models_planners_and_episodes(module):
    text = help_text(module.main)
    assert {"--algo", "--model", "-f", "--exp-id", "--load-best", "--episodes", "--seed", "--stochastic"} <= flags(text)
    assert all(name in text for name in [*ALGOS, *PLANNERS])
    assert ("--gif" in flags(text)) == (module is enjoy) and ("--out" in flags(text)) == (module is evaluate)


def test_export_help_offers_no_flight_flags():
    text = help_text(export.main)
    assert {"--algo", "--model", "-f", "--exp-id", "--load-best", "--out", "--check", "--env-kwargs"} <= flags(text)
    assert not {"--episodes", "--seed", "--stochastic", "--gif"} & flags(text)
    assert all(name in text for name in ALGOS)
    assert not any(name in text for name in PLANNERS)  # a planner has no network to export


def test_experiments_benchmark_and_demo_help():
    text = help_text(experiments.main, ["paper"])
    assert {"--budget", "--seeds", "--algos", "--planners", "--ray-address", "-params"} <= flags(text)
    assert all(name in text for name in [*ALGOS, *PLANNERS])
    text = help_text(benchmark.main)
    assert {"--algo", "--repeats", "--json", "--episodes"} <= flags(text)
    assert all(name in text for name in [*ALGOS, "env", "train", "latency", "soak", "grid"])
    text = help_text(demo.main)
    assert {"--policy", "--episodes", "--seed", "--out"} <= flags(text) and "--algo" not in flags(text)
    assert all(name in text for name in PLANNERS)


def test_export_refuses_the_flags_it_does_not_offer(capsys):
    with pytest.raises(SystemExit) as exit_info:
        export.build_parser().parse_args(["--algo", "mappo", "--seed", "3"])
    assert exit_info.value.code == 2 and "unrecognized arguments: --seed 3" in capsys.readouterr().err
